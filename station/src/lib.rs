//! GUARD's ground station: one web page, served over HTTP with live
//! updates over a WebSocket, that shows a drone's mission (a twin night or
//! a real flight) and takes an operator's commands.
//!
//! The station is a thin skin. Whatever drives the mission (the twin's
//! paced world, or the real-time driver of `guard fly`) publishes into a
//! [`Hub`]: the farm once, then snapshots, event-log lines, camera frames
//! and reports. Every client reads the hub; nothing a client does changes
//! what the driver does, except an operator's [`Order`], which reaches the
//! driver through a channel and is then checked by the core like any other
//! input.
//!
//! It must never decide anything about the mission, and it never serves
//! a byte it does not carry itself: the page, its script, its style and
//! the map library (Leaflet, BSD-2-Clause, in `web/vendor/`) are compiled
//! into the binary, so the page works with no internet.
//!
//! Commands need a token (given, or generated and printed once); each
//! carries a fresh nonce, so a replayed request is refused; bodies over
//! [`server::MAX_BODY_BYTES`] are refused; every command, accepted or
//! not, is logged with who sent it.

pub mod auth;
pub mod hub;
pub mod server;

pub use auth::{NonceGuard, Token};
pub use hub::Hub;
pub use server::{Order, Request, Station, StationConfig, StationError};
