//! GUARD's digital twin: a deterministic discrete-event simulator of farm,
//! drone, battery, dock, deer and sensors that drives the very same
//! `guard-core` mission API the real adapters drive.
//!
//! Not built yet: the mission core and the twin are the next piece of work
//! (issue "Mission core and the digital twin"). This crate must never read a
//! wall clock or ambient randomness: virtual time and seeded `rand_chacha`
//! streams only, so the same seed gives the same bytes out.
