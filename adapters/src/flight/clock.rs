//! The driver's clock: the core's `Timestamp` from the wall clock, sped up
//! for a simulator (`time_scale`), and the wall time to wait for a stretch
//! of mission time. The only place the driver reads the time.

use guard_core::time::{Duration, Timestamp};
use std::time::Instant;

/// The wall clock's Unix time as the core's `Timestamp`.
pub fn wall_now() -> Timestamp {
    Timestamp(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as i64)
            .unwrap_or(0),
    )
}

/// Mission time from the wall clock.
pub struct Clock {
    /// Mission time at start (the Unix time then).
    pub t0: Timestamp,
    i0: Instant,
    scale: f64,
}

impl Clock {
    /// Starts now, at `scale` mission seconds per wall second.
    pub fn start(scale: f64) -> Clock {
        Clock {
            t0: wall_now(),
            i0: Instant::now(),
            scale,
        }
    }

    /// Starts now at mission time `t0` (a simulator's calendar that a
    /// service carries over restarts), at `scale`.
    pub fn start_at(t0: Timestamp, scale: f64) -> Clock {
        Clock {
            t0,
            i0: Instant::now(),
            scale,
        }
    }

    /// Mission time now.
    pub fn now(&self) -> Timestamp {
        self.t0 + Duration::from_secs_f64(self.i0.elapsed().as_secs_f64() * self.scale)
    }

    /// The wall time to wait for `d` of mission time, at most 50 ms (the
    /// loop looks at its links that often).
    pub fn wall(&self, d: Duration) -> std::time::Duration {
        std::time::Duration::from_secs_f64((d.as_secs_f64() / self.scale).clamp(0.0, 0.05))
    }

    /// Seconds of mission time since the start.
    pub fn since_start_s(&self, t: Timestamp) -> f64 {
        t.since(self.t0).as_secs_f64()
    }

    /// Mission seconds per wall second.
    pub fn scale(&self) -> f64 {
        self.scale
    }
}
