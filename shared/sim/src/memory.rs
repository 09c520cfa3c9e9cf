//! Resident memory of a run's processes, sampled about once a second of wall time (never in
//! the maths): the peak over the first simulated hour, the peak after it and the last reading,
//! per process, for `metrics.json`'s wall-clock part. A run whose memory does not grow has a
//! later peak no higher than its first hour's (the soak test's bound).

use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// One process's resident memory over a run (KiB, from `/proc/PID/status` VmRSS).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessMemory {
    pub process: String,
    pub pid: u32,
    /// Peak over the first simulated hour.
    pub first_hour_peak_kib: u64,
    /// Peak after the first simulated hour (None: the run was shorter, or no sample fell there).
    pub later_peak_kib: Option<u64>,
    pub last_kib: u64,
    pub samples: u64,
}

/// The resident memory of process `pid` (KiB), if it is alive and readable.
pub fn resident_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Samples the processes of a run.
#[derive(Debug, Clone)]
pub struct MemoryWatch {
    hour_ticks: u64,
    period: Duration,
    next: Option<Instant>,
    procs: Vec<ProcessMemory>,
}

impl MemoryWatch {
    /// A watch for a run of `control_hz` ticks per simulated second.
    pub fn new(control_hz: f64) -> Self {
        Self {
            hour_ticks: (3600.0 * control_hz).round() as u64,
            period: Duration::from_secs(1),
            next: None,
            procs: Vec::new(),
        }
    }

    /// A sample is due: the first, or a second of wall time after the last.
    pub fn due(&self) -> bool {
        self.next.is_none_or(|n| Instant::now() >= n)
    }

    /// Samples every process of `procs` (name, pid) at simulated tick `tick` when due.
    pub fn sample(&mut self, tick: u64, procs: &[(&str, u32)]) {
        if self.due() {
            self.next = Some(Instant::now() + self.period);
            self.sample_now(tick, procs);
        }
    }

    /// Samples now, whatever the time since the last.
    pub fn sample_now(&mut self, tick: u64, procs: &[(&str, u32)]) {
        let first_hour = tick < self.hour_ticks;
        for &(name, pid) in procs {
            let Some(kib) = resident_kib(pid) else { continue };
            let i = match self.procs.iter().position(|p| p.pid == pid) {
                Some(i) => i,
                None => {
                    self.procs.push(ProcessMemory {
                        process: name.to_string(),
                        pid,
                        first_hour_peak_kib: 0,
                        later_peak_kib: None,
                        last_kib: 0,
                        samples: 0,
                    });
                    self.procs.len() - 1
                }
            };
            let p = &mut self.procs[i];
            if first_hour {
                p.first_hour_peak_kib = p.first_hour_peak_kib.max(kib);
            } else {
                p.later_peak_kib = Some(p.later_peak_kib.unwrap_or(0).max(kib));
            }
            p.last_kib = kib;
            p.samples += 1;
        }
    }

    pub fn finish(self) -> Vec<ProcessMemory> {
        self.procs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_has_a_resident_size_and_the_hours_are_kept_apart() {
        let me = std::process::id();
        assert!(resident_kib(me).is_some_and(|k| k > 100));
        assert_eq!(resident_kib(u32::MAX), None);
        let mut w = MemoryWatch::new(10.0);
        w.sample_now(0, &[("test", me)]);
        w.sample_now(35_999, &[("test", me)]);
        let first = w.procs[0].clone();
        assert_eq!((first.samples, first.later_peak_kib), (2, None));
        w.sample_now(36_000, &[("test", me)]);
        let p = &w.finish()[0];
        assert!(p.later_peak_kib.is_some());
        assert_eq!(p.samples, 3);
    }
}
