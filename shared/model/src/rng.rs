//! Seeded random streams: one independent ChaCha8 stream per purpose, derived from the
//! scenario seed, so each process draws only its own numbers in tick order and the same seed
//! gives the same bytes in every runner.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The purposes that draw random numbers. The discriminant is the ChaCha stream id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Wave component frequencies and phases (plant, at start-up).
    Waves = 1,
    /// Slowly varying wind speed and direction (plant, every step).
    WindVariation = 2,
    /// Gust component frequencies and phases (plant, at start-up).
    Gusts = 3,
    /// Position and tension measurement noise (sensors, every tick).
    Sensors = 10,
    /// Wind sensor noise, speed and direction (sensors, every tick).
    WindSensor = 11,
}

/// The random stream for `purpose` under `seed`.
pub fn stream(seed: u64, purpose: Stream) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(purpose as u64);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn streams_are_reproducible_and_independent() {
        let a: f64 = stream(7, Stream::Waves).random();
        let b: f64 = stream(7, Stream::Waves).random();
        let c: f64 = stream(7, Stream::Sensors).random();
        let d: f64 = stream(8, Stream::Waves).random();
        assert_eq!(a.to_bits(), b.to_bits());
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
