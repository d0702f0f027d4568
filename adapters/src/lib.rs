//! GUARD's adapters to real things: PX4 over MAVLink 2, cameras, the dock
//! controller, the ONNX Runtime detector. Adapters own the event loop (read
//! the clock, sleep until the core's next timeout, execute its commands);
//! protocol translation stays sans-IO so it is testable with bytes.
//!
//! Not built yet (issues "Deer detection" and "Flying a real drone"). Heavy
//! dependencies will sit behind cargo features; decisions never live here,
//! they belong to `guard-core`.
