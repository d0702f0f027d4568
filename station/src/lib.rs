//! GUARD's ground station: one web page, served over HTTP (HTTPS beyond
//! this machine) with live updates over a WebSocket, that shows a drone's
//! mission (a twin night or a real flight) and takes an operator's
//! commands.
//!
//! The station is a thin skin. Whatever drives the mission (the twin's
//! paced world, or the real-time driver of `guard fly`) publishes into a
//! [`Hub`]: the farm once, then snapshots, event-log lines, camera frames
//! and reports. Every client reads the hub; nothing a client does changes
//! what the driver does, except an operator's [`Order`], which reaches the
//! driver through a bounded channel and is then checked by the core like
//! any other input.
//!
//! It must never decide anything about the mission, and it never serves
//! a byte it does not carry itself: the page, its script, its style and
//! the map library (Leaflet, BSD-2-Clause, in `web/vendor/`) are compiled
//! into the binary, so the page works with no internet.
//!
//! It is built to stand on a farm's network, where anyone may connect:
//! every buffer, queue and count has a limit ([`server::Limits`]), a
//! client without a token can neither fill the memory nor lock the
//! operator out, commands need a named operator's token and a fresh
//! nonce, and the listener speaks TLS ([`tls`]) beyond loopback.

pub mod auth;
pub mod command;
pub mod hub;
pub mod limits;
pub mod live;
pub mod policy;
pub mod routes;
pub mod server;
pub mod tls;

pub use auth::{NonceGuard, Token, Tokens};
pub use command::{MAX_BODY_BYTES, Order, Request};
pub use hub::Hub;
pub use server::{Limits, Station, StationConfig, StationError};
pub use tls::{TlsIdentity, TlsSource};
