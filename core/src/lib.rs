//! GUARD's pure mission core.
//!
//! Everything that decides what the drone does lives here: the farm map,
//! the coverage planner and its energy model (and, in later pieces, the
//! supervisor, tracker, charge manager and landing controller).
//!
//! This crate must never do I/O, read a clock, use ambient randomness or
//! spawn threads: inputs come in as values, randomness from explicit seeds
//! (`rand_chacha`), so the twin and the real adapters drive the very same
//! code and the same seed always gives the same bytes out.

pub mod camera;
pub mod farm;
pub mod geo;
pub mod geometry;
pub mod landing;
pub mod mission;
pub mod plan;
pub mod rng;
pub mod schedule;
pub mod sun;
pub mod time;
pub mod vision;
