//! GUARD's offscreen renderer: synthetic farm scenes with deer drawn with
//! `wgpu` (RGB, depth, instance ids, box labels) for training and evaluating
//! the detector, and camera replays of twin runs.
//!
//! Not built yet (issue "Offscreen wgpu renderer"). It reads the world; it
//! must never drive the mission or change the twin's state.
