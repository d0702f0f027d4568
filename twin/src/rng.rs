//! Seeded random streams, one per subsystem, and the few distributions the
//! models need (written out so their definitions are fixed and visible).
//!
//! A stream is a ChaCha8 generator keyed by the run's seed and numbered by
//! subsystem, so adding a deer never changes the GPS noise.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// The subsystems that draw random numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stream {
    /// When, where and how deer visit.
    DeerVisits = 1,
    /// Deer reactions to the drone.
    DeerBehaviour = 2,
    /// Detection draws.
    Sensing = 3,
    /// GPS noise.
    Gps = 4,
    /// Wind and rain.
    Weather = 5,
    /// Touchdown error and contact resistance.
    Dock = 6,
    /// Cell-to-cell spread of the pack.
    Battery = 7,
    /// Randomly drawn faults.
    Faults = 8,
}

/// A seeded stream.
#[derive(Debug, Clone)]
pub struct Rand(ChaCha8Rng);

impl Rand {
    /// Stream `s` of run `seed` (drone `k` gets its own copy of per-drone
    /// streams).
    pub fn new(seed: u64, s: Stream, k: u64) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(((s as u64) << 32) | k);
        Rand(r)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Uniform integer in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }

    /// True with probability p.
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Exponential with the given mean.
    pub fn exponential(&mut self, mean: f64) -> f64 {
        -mean * (1.0 - self.uniform()).ln()
    }

    /// Poisson with the given mean (Knuth; means here are small).
    pub fn poisson(&mut self, mean: f64) -> u32 {
        if mean.is_nan() || mean <= 0.0 {
            return 0;
        }
        let l = (-mean.min(50.0)).exp();
        let mut k = 0;
        let mut p = 1.0;
        loop {
            p *= self.uniform();
            if p <= l || k >= 1000 {
                return k;
            }
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_independent_and_repeatable() {
        let a: Vec<f64> = (0..5)
            .map(|_| Rand::new(7, Stream::Gps, 0).uniform())
            .collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut x = Rand::new(7, Stream::Gps, 0);
        let mut y = Rand::new(7, Stream::Sensing, 0);
        assert_ne!(x.uniform(), y.uniform());
        let mut r = Rand::new(1, Stream::DeerVisits, 0);
        let n = 20_000;
        let mean = (0..n).map(|_| f64::from(r.poisson(2.5))).sum::<f64>() / n as f64;
        assert!((mean - 2.5).abs() < 0.05, "{mean}");
        let m = (0..n).map(|_| r.normal()).sum::<f64>() / n as f64;
        assert!(m.abs() < 0.03);
    }
}
