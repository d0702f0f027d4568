//! GUARD's adapters to real things: PX4 over MAVLink 2 (feature `px4`), the
//! dock controller, the ONNX Runtime detector with its camera frame
//! source (feature `onnx`), and the real-time driver that runs the mission
//! against them (feature `flight`), and what the service needs to run it
//! unattended (`service`: the watchdog, the records folder). Adapters own the event loop (read the clock, sleep
//! until the core's next timeout, execute its commands); protocol
//! translation stays sans-IO so it is testable with bytes. Decisions never
//! live here: they belong to `guard-core`.

#[cfg(feature = "onnx")]
pub mod camera;
pub mod dock;
#[cfg(feature = "flight")]
pub mod flight;
#[cfg(feature = "onnx")]
pub mod onnx;
#[cfg(feature = "px4")]
pub mod px4;
#[cfg(feature = "mcap")]
pub mod record;
#[cfg(unix)]
pub mod service;
