//! A stretch of nights as one learning episode: the twin flown with the
//! scenario's policy or one decided outside, the same nights without
//! drones as the counterfactual, and the return a learner is paid
//! (damage avoided less energy and wear, [`RewardWeights`]).
//!
//! This is what the Python environment and the policy search run; it adds
//! no behaviour to the world and reads no files.

use crate::policy::{ExternalPolicy, Ledger};
use crate::report::NightStats;
use crate::scenario::Scenario;
use crate::world::{RunConfig, World};
use guard_core::farm::Farm;
use guard_core::mission::Weather;
use guard_core::plan::Plan;
use guard_core::time::{Date, Timestamp};
use std::cell::RefCell;
use std::rc::Rc;

/// The nights to fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nights {
    /// First evening.
    pub from: Date,
    /// Evenings, at least 1.
    pub count: u32,
    /// Seed of every stream.
    pub seed: u64,
}

impl Nights {
    /// The last evening.
    pub fn to(&self) -> Date {
        (1..self.count.max(1)).fold(self.from, |d, _| d.succ())
    }
}

/// The farm, its plan and the scenario an episode flies in.
#[derive(Clone, Copy)]
pub struct Setting<'a> {
    /// The farm.
    pub farm: &'a Farm,
    /// Its plan (the drones flown are the plan's).
    pub plan: &'a Plan,
    /// The scenario.
    pub sc: &'a Scenario,
    /// The weather table, when the scenario names one.
    pub weather: Option<&'a [(Timestamp, Weather)]>,
}

/// What a run of nights gave.
#[derive(Debug, Clone)]
pub struct NightsOutcome {
    /// The ledger at the end.
    pub ledger: Ledger,
    /// One row a night.
    pub nights: Vec<NightStats>,
    /// Time-to-deter samples, seconds.
    pub time_to_deter_s: Vec<f64>,
    /// Decisions asked of the policy.
    pub policy_decisions: u64,
    /// ... of which the shield overrode.
    pub shield_overrides: u64,
    /// Why the run stopped early, if it did.
    pub stalled: Option<String>,
}

impl Setting<'_> {
    /// Runs `nights`, with the drones (deciding by `policy` when given,
    /// else by the scenario's) or without them. `stop` is asked between
    /// simulated hours and ends the run early when it says so.
    pub fn run(
        &self,
        nights: Nights,
        with_drones: bool,
        policy: Option<Rc<RefCell<dyn ExternalPolicy>>>,
        stop: &dyn Fn() -> bool,
    ) -> Result<NightsOutcome, String> {
        if nights.count == 0 {
            return Err("an episode needs at least one night".into());
        }
        let cfg = RunConfig {
            from: nights.from,
            to: nights.to(),
            seed: nights.seed,
            with_drones,
            trace_night: None,
            keep_log: false,
            record_missions: false,
        };
        let mut w = match self.weather {
            Some(t) => World::with_weather_table(self.farm, self.plan, self.sc, cfg, t.to_vec()),
            None => World::new(self.farm, self.plan, self.sc, cfg),
        }?;
        if let Some(p) = policy {
            w = w.with_external_policy(p);
        }
        let hour = guard_core::time::Duration::from_secs_f64(3600.0);
        while !stop() && w.run_until(w.now() + hour) {}
        let ledger = w.ledger();
        let out = w.into_outcome();
        Ok(NightsOutcome {
            ledger,
            nights: out.nights,
            time_to_deter_s: out.time_to_deter_s,
            policy_decisions: out.policy_counts.0,
            shield_overrides: out.policy_counts.1,
            stalled: out.stalled,
        })
    }

    /// An episode's return, crop kilograms: the damage the same nights
    /// without drones would have done, less what the run cost.
    pub fn episode_return(&self, with: &Ledger, without: &Ledger) -> f64 {
        without.damage_kg - self.sc.reward.cost_kg(with)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use guard_core::mission::{Action, Observation, Policy, RulePolicy};

    fn farm() -> Farm {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fixtures/farms/guard-paper.geojson"
        ))
        .expect("fixture");
        guard_core::farm::geojson::parse_farm(&text).expect("farm")
    }

    /// Draws an action for every decision, like a learner exploring.
    struct Random(crate::rng::Rand, u64);

    impl ExternalPolicy for Random {
        fn decide(&mut self, _: usize, _: &Observation, _: &Ledger) -> Action {
            self.1 += 1;
            Action::ALL[self.0.below(4)]
        }
    }

    /// The rules, decided from outside.
    struct Rules;

    impl ExternalPolicy for Rules {
        fn decide(&mut self, _: usize, obs: &Observation, _: &Ledger) -> Action {
            RulePolicy.decide(obs)
        }
    }

    /// The paper farm, planned, with the default scenario.
    fn with_setting(f: impl FnOnce(&Setting)) {
        let farm = farm();
        let sc = Scenario::default();
        let plan = guard_core::plan::plan(&farm, &sc.plan).expect("plan");
        f(&Setting {
            farm: &farm,
            plan: &plan,
            sc: &sc,
            weather: None,
        });
    }

    #[test]
    fn rules_from_outside_fly_as_the_rules_and_random_actions_break_no_rule() {
        with_setting(rules_and_random);
    }

    fn rules_and_random(s: &Setting) {
        let nights = Nights {
            from: "2025-07-01".parse().expect("valid"),
            count: 3,
            seed: 5,
        };
        let rules = s.run(nights, true, None, &|| false).expect("valid");
        let outside: Rc<RefCell<dyn ExternalPolicy>> = Rc::new(RefCell::new(Rules));
        let same = s
            .run(nights, true, Some(outside), &|| false)
            .expect("valid");
        assert_eq!(rules.ledger, same.ledger);
        assert_eq!(rules.policy_decisions, same.policy_decisions);
        assert!(rules.policy_decisions > 100, "{}", rules.policy_decisions);
        assert_eq!(
            rules.shield_overrides, 0,
            "the rules never ask for the forbidden"
        );
        let without = s.run(nights, false, None, &|| false).expect("valid");
        assert!(without.ledger.damage_kg > rules.ledger.damage_kg);
        assert_eq!(without.ledger.energy_kj, 0.0);
        assert!(s.episode_return(&rules.ledger, &without.ledger).is_finite());

        for seed in 0..4 {
            let random = Rc::new(RefCell::new(Random(crate::rng::Rand::new(seed, 99), 0)));
            let r = s
                .run(nights, true, Some(random.clone()), &|| false)
                .expect("valid");
            assert_eq!(r.ledger.violations, 0, "seed {seed}: {:?}", r.nights);
            assert!(r.stalled.is_none());
            assert_eq!(random.borrow().1, r.policy_decisions);
            assert!(
                r.shield_overrides > 0,
                "random actions ask for forbidden ones"
            );
        }
    }

    #[test]
    fn a_stop_ends_the_run_early() {
        with_setting(stop_early);
    }

    fn stop_early(s: &Setting) {
        let nights = Nights {
            from: "2025-07-01".parse().expect("valid"),
            count: 30,
            seed: 1,
        };
        let r = s.run(nights, true, None, &|| true).expect("valid");
        assert!(r.nights.len() <= 1);
        assert!(
            s.run(Nights { count: 0, ..nights }, true, None, &|| false)
                .is_err()
        );
    }
}
