//! GUARD's adapters to real things: PX4 over MAVLink 2 (feature `px4`) and
//! the dock controller; the camera and the ONNX Runtime detector come with
//! the vision issue. Adapters own the event loop (read the clock, sleep
//! until the core's next timeout, execute its commands); protocol
//! translation stays sans-IO so it is testable with bytes. Decisions never
//! live here: they belong to `guard-core`.

pub mod dock;
#[cfg(feature = "onnx")]
pub mod onnx;
#[cfg(feature = "px4")]
pub mod px4;
