//! GUARD's digital twin: a deterministic discrete-event simulator of farm,
//! drone, battery, dock, deer, sensing and weather that drives the very same
//! `guard-core` [`Mission`](guard_core::mission::Mission) API the real
//! adapters drive, so whole seasons run in well under a second.
//!
//! Time is the core's integer microseconds; the queue orders events by
//! (time, sequence number); every random draw comes from a `rand_chacha`
//! stream of its own subsystem. Same seed, farm and scenario: the same
//! event log, byte for byte. This crate must never read a wall clock or
//! ambient randomness, and it never decides for the drone: only the mission
//! does.

pub mod battery;
pub mod charger;
pub mod deer;
pub mod episode;
pub mod landing;
pub mod log;
pub mod policy;
pub mod report;
pub mod rng;
pub mod scenario;
pub mod season;
pub mod sensing;
pub mod weather;
pub mod world;

pub use policy::{ExternalPolicy, Ledger, PolicyKind, PolicySpec, RewardWeights, TwinPolicy};
pub use scenario::{Scenario, ScenarioError};
pub use season::{Season, SeasonError, run_season};
pub use world::{
    CameraDetector, CameraMoment, CameraTap, ClutterSummary, MomentDeer, RunConfig, VisitorView,
    World,
};
