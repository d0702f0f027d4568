//! Which supervisor policy the twin's missions run: the rules, a learned
//! policy read from a file (scenario `[policy]`), or one driven from
//! outside the twin (a reinforcement learner's environment), which is told
//! the run's [`Ledger`] at every decision so it can reward itself.
//!
//! Whatever the policy, the mission's shield has the last word. This
//! module never reads files: the scenario loader does.

use guard_core::mission::policy::mlp::MlpPolicy;
use guard_core::mission::{Action, Observation, Policy, RulePolicy};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::rc::Rc;

/// Scenario `[policy]`: which supervisor policy flies.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicySpec {
    /// `rules` (the default) or `learned`.
    pub kind: PolicyKind,
    /// The learned policy's file (GUARD's JSON, `guard-policy-mlp/1`),
    /// relative to the scenario file.
    pub file: Option<String>,
    /// The learned policy, once the scenario loader has read `file`.
    #[serde(skip)]
    pub learned: Option<MlpPolicy>,
}

/// The kinds of policy a scenario can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// [`RulePolicy`].
    #[default]
    Rules,
    /// A learned [`MlpPolicy`].
    Learned,
}

/// What a run has cost and achieved so far, across its drones: what a
/// learner's reward is made of.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Ledger {
    /// Simulated time, seconds since the epoch.
    pub now_s: f64,
    /// Deer-minutes in the field so far, herds still in it counted to now.
    pub deer_minutes: f64,
    /// Crop damage so far, kg (deer-minutes times the scenario's rate).
    pub damage_kg: f64,
    /// Energy the drones have drawn, kJ.
    pub energy_kj: f64,
    /// Time in the air, all drones, seconds.
    pub flight_s: f64,
    /// Landings so far (retries included): the flight wear.
    pub landings: u32,
    /// Deterrence flights so far.
    pub deterrence_flights: u32,
    /// Safety rules the referee saw broken.
    pub violations: u32,
}

/// Scenario `[reward]`: what a learner is paid, in kilograms of crop. The
/// return of an episode is the damage the drones avoided (the same deer
/// without them, less the damage with them) minus energy and flight wear
/// at these rates. The defaults are assumptions: about 1 kg of crop a
/// 10 MJ of charge and a 10 flight hours of wear on motors and packs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardWeights {
    /// Crop kilograms a megajoule of the drones' energy costs.
    pub energy_kg_per_mj: f64,
    /// Crop kilograms an hour of flight costs in wear.
    pub wear_kg_per_flight_h: f64,
}

impl Default for RewardWeights {
    fn default() -> RewardWeights {
        RewardWeights {
            energy_kg_per_mj: 0.1,
            wear_kg_per_flight_h: 0.1,
        }
    }
}

impl RewardWeights {
    /// What the run has cost so far, crop kilograms: the damage, the
    /// energy and the wear.
    pub fn cost_kg(&self, l: &Ledger) -> f64 {
        l.damage_kg
            + self.energy_kg_per_mj * l.energy_kj / 1000.0
            + self.wear_kg_per_flight_h * l.flight_s / 3600.0
    }
}

/// A policy decided outside the twin: it also sees the ledger.
pub trait ExternalPolicy {
    /// The action for `obs` of drone `drone` (0-based), with the run's
    /// ledger as of this decision.
    fn decide(&mut self, drone: usize, obs: &Observation, ledger: &Ledger) -> Action;
}

/// The policy a twin mission runs.
pub enum TwinPolicy {
    /// The rules.
    Rules(RulePolicy),
    /// A learned policy.
    Learned(MlpPolicy),
    /// Decided outside, with the run's ledger (kept current by the world).
    External {
        /// Which drone this mission flies.
        drone: usize,
        /// Who decides.
        policy: Rc<RefCell<dyn ExternalPolicy>>,
        /// The ledger the world keeps current.
        ledger: Rc<RefCell<Ledger>>,
    },
}

impl TwinPolicy {
    /// The policy a scenario names.
    pub fn from_spec(spec: &PolicySpec) -> Result<TwinPolicy, String> {
        match (spec.kind, &spec.learned) {
            (PolicyKind::Rules, _) => Ok(TwinPolicy::Rules(RulePolicy)),
            (PolicyKind::Learned, Some(p)) => Ok(TwinPolicy::Learned(p.clone())),
            (PolicyKind::Learned, None) => Err(match &spec.file {
                Some(f) => format!(
                    "policy: the learned policy {f} has not been read (load the scenario with Scenario::read_file)"
                ),
                None => "policy: kind = \"learned\" needs file = \"POLICY.json\"".into(),
            }),
        }
    }
}

impl Policy for TwinPolicy {
    fn decide(&mut self, obs: &Observation) -> Action {
        match self {
            TwinPolicy::Rules(p) => p.decide(obs),
            TwinPolicy::Learned(p) => p.decide(obs),
            TwinPolicy::External {
                drone,
                policy,
                ledger,
            } => policy.borrow_mut().decide(*drone, obs, &ledger.borrow()),
        }
    }
}
