//! The paced release grid of the stage that leads the tick chain (the plant). Tick k is
//! released at `anchor + (k − anchor_tick) · control_dt / speed` on CLOCK_MONOTONIC: an absolute
//! grid, so there is no drift and a late tick does not shift the later ones. A release more
//! than one wall-clock period after its due time counts as an overrun. A paced run also ends on
//! the grid: at the due time of tick N, when the last tick's simulated interval has elapsed.

use std::time::Duration;

/// Highest speed factor accepted (simulated seconds per wall-clock second).
pub const MAX_SPEED: f64 = 10_000.0;
/// Overruns reported one by one on stderr before only the count goes on.
const OVERRUN_LINES: u64 = 10;

/// Checks a speed factor: a number in (0, [`MAX_SPEED`]].
pub fn check_speed(what: &str, speed: f64) -> Result<(), SpeedError> {
    if speed.is_finite() && speed > 0.0 && speed <= MAX_SPEED {
        Ok(())
    } else {
        Err(SpeedError {
            what: what.to_string(),
            speed,
        })
    }
}

/// A speed factor out of (0, [`MAX_SPEED`]]: the option or command that gave it, and it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what} must be a number in (0, {MAX_SPEED}] (got {speed})")]
pub struct SpeedError {
    pub what: String,
    pub speed: f64,
}

/// The paced release grid.
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    pub speed: f64,
    /// Simulated ns per tick.
    pub tick_ns: f64,
    pub anchor_tick: u64,
    pub anchor_ns: u64,
    pub paused: bool,
    /// Releases later than one period after their due time.
    pub overruns: u64,
}

/// What the grid says of the next release.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// Release now.
    Now,
    /// Not yet: due in this long.
    In(Duration),
    /// Paused: nothing is released until Resume.
    Held,
}

impl Pacer {
    /// A grid of `tick_ns` simulated ns per tick at `speed`, tick 0 due at `now`.
    pub fn new(speed: f64, tick_ns: f64, now: u64) -> Self {
        Self {
            speed,
            tick_ns,
            anchor_tick: 0,
            anchor_ns: now,
            paused: false,
            overruns: 0,
        }
    }

    pub fn wall_period_ns(&self) -> f64 {
        self.tick_ns / self.speed
    }

    /// Due time of tick `k` (k ≥ anchor_tick).
    pub fn due(&self, k: u64) -> u64 {
        self.anchor_ns + ((k.saturating_sub(self.anchor_tick)) as f64 * self.wall_period_ns()).round() as u64
    }

    /// Whether tick `k` is released at `now`; a late release counts an overrun (the first
    /// [`OVERRUN_LINES`] are reported on stderr by `who`).
    pub fn release(&mut self, k: u64, now: u64, who: &str) -> Release {
        if self.paused {
            return Release::Held;
        }
        let due = self.due(k);
        if now < due {
            return Release::In(Duration::from_nanos(due - now));
        }
        let late = now - due;
        if late as f64 > self.wall_period_ns() {
            self.overruns += 1;
            if self.overruns <= OVERRUN_LINES {
                eprintln!(
                    "{who}: overrun {}: tick {k} released {:.1} ms late (period {:.1} ms)",
                    self.overruns,
                    late as f64 / 1e6,
                    self.wall_period_ns() / 1e6
                );
            }
        }
        Release::Now
    }

    /// New speed from the next release on: the next tick is due one new period after the last
    /// release's due time, or now if that has passed (no false overrun after a speed-up).
    pub fn set_speed(&mut self, speed: f64, next: u64, now: u64) {
        let last_due = if next > 0 { self.due(next - 1) } else { self.anchor_ns };
        self.speed = speed;
        self.anchor_tick = next;
        self.anchor_ns = (last_due + self.wall_period_ns().round() as u64).max(now);
    }

    pub fn resume(&mut self, next: u64, now: u64) {
        self.paused = false;
        self.anchor_tick = next;
        self.anchor_ns = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_absolute_and_speed_changes_reanchor() {
        let mut p = Pacer::new(10.0, 100e6, 1_000);
        assert_eq!(p.due(0), 1_000);
        assert_eq!(p.due(600), 1_000 + 6_000_000_000);
        // Speed 1 from tick 10, asked 5 ms after tick 9 was due: one new period after tick 9.
        let d9 = p.due(9);
        p.set_speed(1.0, 10, d9 + 5_000_000);
        assert_eq!(p.due(10), d9 + 100_000_000);
        assert_eq!(p.due(12) - p.due(10), 200_000_000);
        // Speed-up asked late in a long period: the next release is now, not in the past.
        let d11 = p.due(11);
        p.set_speed(100.0, 12, d11 + 50_000_000);
        assert_eq!(p.due(12), d11 + 50_000_000);
        p.paused = true;
        assert_eq!(p.release(12, p.due(12), "test"), Release::Held);
        p.resume(20, 7_000_000_000);
        assert!(!p.paused);
        assert_eq!(p.due(20), 7_000_000_000);
    }

    #[test]
    fn a_release_later_than_one_period_is_an_overrun() {
        let mut p = Pacer::new(1.0, 100e6, 0);
        assert_eq!(p.release(1, 50_000_000, "test"), Release::In(Duration::from_millis(50)));
        assert_eq!(p.release(1, 150_000_000, "test"), Release::Now);
        assert_eq!(p.overruns, 0, "50 ms late is within one period");
        assert_eq!(p.release(2, 350_000_000, "test"), Release::Now);
        assert_eq!(p.overruns, 1, "150 ms late is more than one period");
    }

    #[test]
    fn speeds_outside_the_range_are_refused_with_the_bound() {
        assert!(check_speed("--speed", 10.0).is_ok());
        assert!(check_speed("--speed", MAX_SPEED).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, MAX_SPEED * 1.01] {
            let e = check_speed("--speed", bad).unwrap_err().to_string();
            assert!(e.contains("(0, 10000]"), "{e}");
        }
    }
}
