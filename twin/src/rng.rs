//! The twin's random streams, one per subsystem, over the core's seeded
//! [`Rand`].
//!
//! A stream is a ChaCha8 generator keyed by the run's seed and numbered by
//! subsystem, so adding a deer never changes the GPS noise.

pub use guard_core::rng::Rand;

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
    /// Where the field's clutter stands.
    Clutter = 9,
}

impl Stream {
    /// The stream number of subsystem `self` for drone `k` (drone `k` gets
    /// its own copy of per-drone streams).
    pub fn id(self, k: u64) -> u64 {
        ((self as u64) << 32) | k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subsystems_and_drones_get_their_own_streams() {
        let mut x = Rand::new(7, Stream::Gps.id(0));
        let mut y = Rand::new(7, Stream::Sensing.id(0));
        let mut z = Rand::new(7, Stream::Gps.id(1));
        let (a, b, c) = (x.uniform(), y.uniform(), z.uniform());
        assert!(a != b && a != c && b != c);
    }
}
