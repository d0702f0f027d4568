//! PX4 over MAVLink 2: the codec ([`codec`]), PX4's events ([`events`]),
//! the parameters GUARD's rules rely on ([`params`]) and a look at PX4
//! before a night ([`survey`]),
//! the translation between the mission core's types and MAVLink
//! ([`vehicle`]), all sans-IO, and the transports ([`link`]: UDP, TCP,
//! serial).
//!
//! Frames. The farm's local frame is ENU metres around the map's origin
//! (x east, y north, z up). PX4's local frame is NED metres around its EKF
//! origin, which is where it was armed: on the dock. So a farm point `p` at
//! altitude `h` is PX4 local `(north, east, down) = (p.y - s.y, p.x - s.x,
//! -h)` for the drone's station `s`, and WGS84 at the edges goes through the
//! farm's `LocalFrame`. At start-up the adapter compares PX4's home
//! position (GLOBAL_POSITION_INT before take-off) with the station's WGS84
//! position and refuses to fly when they are farther apart than a set
//! distance.

pub mod codec;
pub mod events;
pub mod link;
pub mod params;
pub mod survey;
pub mod vehicle;
