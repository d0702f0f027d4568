//! What GUARD needs to run unattended on the drone's computer, night after
//! night: a watchdog fed from the control loop (systemd's, through
//! `sd_notify`, or the loop's own where systemd is not running) and the
//! records folder kept within a disk budget. The service's decisions
//! (which night, when to wake, what to do with the vehicle as found) are
//! the core's (`guard_core::schedule`, `guard_core::mission::startup`);
//! this module never decides when to fly.

pub mod records;
pub mod watchdog;
