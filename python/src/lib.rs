//! Python bindings of GUARD's digital twin (PyO3; built with maturin from
//! this folder, never published): the Rust half of the `guard` package,
//! imported as `guard._twin`. A thin skin over `guard_twin`:
//!
//! - `run_season` reads the farm map and the scenario as `guard season`
//!   does and gives the same event log, byte for byte;
//! - `Twin` holds a farm, its plan and a scenario, and runs episodes of
//!   nights: with the scenario's policy, a learned policy given as JSON, or
//!   step by step (`Episode`), where Python answers each decision (the
//!   Gymnasium and PettingZoo environments in `guard/env.py` are built on
//!   it). The world of an `Episode` runs on a thread of its own and waits
//!   for each answer; the mission's shield stays here, in Rust.
//!
//! It adds no mission logic of its own.

use guard_core::farm::Farm;
use guard_core::farm::geojson::parse_farm;
use guard_core::mission::policy::mlp::{FEATURES, MlpPolicy, features};
use guard_core::mission::{Action, Observation, Policy, RulePolicy, Weather};
use guard_core::plan::Plan;
use guard_core::time::{Date, Timestamp};
use guard_twin::episode::{Nights, NightsOutcome, Setting};
use guard_twin::{ExternalPolicy, Ledger, PolicyKind, RewardWeights, Scenario, run_season};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;
use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};

fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn read(path: &str, what: &str) -> PyResult<String> {
    std::fs::read_to_string(path)
        .map_err(|e| PyOSError::new_err(format!("cannot read {what} {path}: {e}")))
}

fn date(name: &str, s: &str) -> PyResult<Date> {
    s.parse()
        .map_err(|e: String| PyValueError::new_err(format!("{name}: {e}")))
}

fn read_farm(farm: &str) -> PyResult<Farm> {
    parse_farm(&read(farm, "the farm map")?)
        .map_err(|e| PyValueError::new_err(format!("farm map {farm}: {e}")))
}

fn read_scenario(
    scenario: Option<&str>,
    overrides: Option<&str>,
) -> PyResult<(Scenario, Option<String>)> {
    let overrides = match overrides {
        None => None,
        Some(json) => {
            let v: Value = serde_json::from_str(json)
                .map_err(|e| PyValueError::new_err(format!("overrides are not JSON: {e}")))?;
            match toml::Value::try_from(v) {
                Ok(toml::Value::Table(t)) => Some(t),
                Ok(_) => return Err(PyValueError::new_err("overrides must be a table of tables")),
                Err(e) => return Err(PyValueError::new_err(format!("overrides: {e}"))),
            }
        }
    };
    Scenario::read_file_with(scenario.map(Path::new), overrides.as_ref()).map_err(|e| {
        if e.starts_with("cannot read") {
            PyOSError::new_err(e)
        } else {
            PyValueError::new_err(e)
        }
    })
}

/// Runs a season in the twin, as `guard season` does: `farm` a GeoJSON
/// map, `start` and `end` the first and last evenings (YYYY-MM-DD),
/// `scenario` a TOML file (its `weather.csv` and learned policy read
/// beside it), `overrides` JSON text of a table of tables laid over the
/// scenario's values (`{"mission": {"pack": {"capacity_ah": 5.0}}}`).
/// Gives a dict with `summary` (as `summary.json`), `nights` (one dict a
/// night) and, when `keep_log`, `log` (the event log's text).
#[pyfunction]
#[pyo3(signature = (farm, start, end, seed=0, drones=1, scenario=None, keep_log=false, overrides=None))]
#[allow(clippy::too_many_arguments)]
fn run_season_py<'py>(
    py: Python<'py>,
    farm: &str,
    start: &str,
    end: &str,
    seed: u64,
    drones: usize,
    scenario: Option<&str>,
    keep_log: bool,
    overrides: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let map = read_farm(farm)?;
    let (sc, weather) = read_scenario(scenario, overrides)?;
    let (from, to) = (date("start", start)?, date("end", end)?);
    if to < from {
        return Err(PyValueError::new_err(format!(
            "end {end} is before start {start}"
        )));
    }
    if drones == 0 {
        return Err(PyValueError::new_err("drones must be at least 1"));
    }
    let season = py
        .detach(|| {
            run_season(
                &map,
                &sc,
                drones,
                from,
                to,
                seed,
                None,
                keep_log,
                weather.as_deref(),
                &mut |_| {},
            )
        })
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut out = serde_json::json!({
        "summary": season.summary,
        "nights": season.nights,
    });
    if let Some(log) = &season.log {
        out["log"] = Value::String(String::from_utf8_lossy(log).into_owned());
    }
    to_py(py, &out)
}

/// A farm, its plan and a scenario, ready to fly episodes of nights.
#[pyclass(frozen)]
struct Twin {
    farm: Arc<Farm>,
    plan: Arc<Plan>,
    sc: Arc<Scenario>,
    weather: Option<Arc<Vec<(Timestamp, Weather)>>>,
}

impl Twin {
    fn nights(&self, start: &str, nights: u32, seed: u64) -> PyResult<Nights> {
        if nights == 0 {
            return Err(PyValueError::new_err("nights must be at least 1"));
        }
        Ok(Nights {
            from: date("start", start)?,
            count: nights,
            seed,
        })
    }
}

fn summary(s: &Setting, with: &NightsOutcome, without: &NightsOutcome) -> Value {
    let dm_without = without.ledger.deer_minutes;
    let mut tdt = with.time_to_deter_s.clone();
    tdt.sort_by(f64::total_cmp);
    serde_json::json!({
        "return_kg": s.episode_return(&with.ledger, &without.ledger),
        "cost_kg": s.sc.reward.cost_kg(&with.ledger),
        "ledger": with.ledger,
        "damage_kg_without_drone": without.ledger.damage_kg,
        "damage_reduction_pct": if dm_without > 0.0 {
            100.0 * (1.0 - with.ledger.deer_minutes / dm_without)
        } else {
            0.0
        },
        "deer_deterred": tdt.len(),
        "median_time_to_deter_s": tdt.get(tdt.len() / 2),
        "policy_decisions": with.policy_decisions,
        "shield_overrides": with.shield_overrides,
        "violations": with.ledger.violations,
        "nights": with.nights.len(),
        "stalled": with.stalled,
    })
}

#[pymethods]
impl Twin {
    /// `farm` a GeoJSON map; `scenario` a TOML file (or the defaults);
    /// `drones` the drones to plan for. Plans the farm once.
    #[new]
    #[pyo3(signature = (farm, scenario=None, drones=1, overrides=None))]
    fn new(
        py: Python<'_>,
        farm: &str,
        scenario: Option<&str>,
        drones: usize,
        overrides: Option<&str>,
    ) -> PyResult<Twin> {
        if drones == 0 {
            return Err(PyValueError::new_err("drones must be at least 1"));
        }
        let map = read_farm(farm)?;
        let (sc, weather) = read_scenario(scenario, overrides)?;
        let weather = match weather {
            Some(text) => Some(Arc::new(
                guard_twin::weather::parse_csv(&text)
                    .map_err(|e| PyValueError::new_err(format!("weather CSV: {e}")))?,
            )),
            None => None,
        };
        let mut pc = sc.plan.clone();
        pc.drones = drones;
        let plan = py
            .detach(|| guard_core::plan::plan(&map, &pc))
            .map_err(|e| PyValueError::new_err(format!("planning {farm}: {e}")))?;
        if let Some(bad) = plan.drones.iter().find(|d| !d.valid) {
            return Err(PyValueError::new_err(format!(
                "planning {farm}: the tour of drone {} is not valid: {}",
                bad.drone,
                bad.problems.join("; ")
            )));
        }
        Ok(Twin {
            farm: Arc::new(map),
            plan: Arc::new(plan),
            sc: Arc::new(sc),
            weather,
        })
    }

    /// Drones flown.
    #[getter]
    fn drones(&self) -> usize {
        self.plan.drones.len()
    }

    /// The scenario's reward weights, as a dict.
    #[getter]
    fn reward<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &serde_json::json!(self.sc.reward))
    }

    /// Flies `nights` evenings from `start` with seed `seed`, deciding by
    /// `policy` (a learned policy's JSON text, `guard-policy-mlp/1`), or by
    /// the scenario's policy when `policy` is None, and the same nights
    /// without drones. Gives a dict: `return_kg` (the damage avoided less
    /// energy and wear), `ledger`, `damage_reduction_pct`,
    /// `policy_decisions`, `shield_overrides`, `violations` and more.
    #[pyo3(signature = (start, nights=1, seed=0, policy=None))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        start: &str,
        nights: u32,
        seed: u64,
        policy: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.nights(start, nights, seed)?;
        let mut sc = (*self.sc).clone();
        if let Some(json) = policy {
            let p = MlpPolicy::from_json(json)
                .map_err(|e| PyValueError::new_err(format!("policy: {e}")))?;
            sc.policy.kind = PolicyKind::Learned;
            sc.policy.learned = Some(p);
        }
        let out = py.detach(|| {
            let s = Setting {
                farm: &self.farm,
                plan: &self.plan,
                sc: &sc,
                weather: self.weather.as_deref().map(|v| v.as_slice()),
            };
            let with = s.run(n, true, None, &|| false)?;
            let without = s.run(n, false, None, &|| false)?;
            Ok::<_, String>(summary(&s, &with, &without))
        });
        to_py(py, &out.map_err(PyValueError::new_err)?)
    }

    /// Starts an episode of `nights` evenings from `start`, seed `seed`,
    /// whose decisions Python answers one by one ([`Episode`]).
    #[pyo3(signature = (start, nights=1, seed=0))]
    fn episode(&self, start: &str, nights: u32, seed: u64) -> PyResult<Episode> {
        let n = self.nights(start, nights, seed)?;
        let (to_py_tx, to_py_rx) = sync_channel::<Msg>(0);
        let (to_world_tx, to_world_rx) = sync_channel::<usize>(0);
        let (farm, plan, sc, weather) = (
            self.farm.clone(),
            self.plan.clone(),
            self.sc.clone(),
            self.weather.clone(),
        );
        std::thread::Builder::new()
            .name("guard-episode".into())
            .spawn(move || {
                let s = Setting {
                    farm: &farm,
                    plan: &plan,
                    sc: &sc,
                    weather: weather.as_deref().map(|v| v.as_slice()),
                };
                let asker = Rc::new(RefCell::new(Asker {
                    reward: sc.reward,
                    out: to_py_tx.clone(),
                    back: to_world_rx,
                    gone: false,
                }));
                let a2 = asker.clone();
                let result = s
                    .run(n, true, Some(asker), &|| a2.borrow().gone)
                    .and_then(|with| {
                        let without = s.run(n, false, None, &|| false)?;
                        Ok(summary(&s, &with, &without))
                    });
                // Nobody may be listening any more: that is fine.
                let _ = to_py_tx.send(Msg::Done(result));
            })
            .map_err(|e| {
                PyRuntimeError::new_err(format!("cannot start the episode's thread: {e}"))
            })?;
        Ok(Episode {
            rx: Mutex::new(Some(to_py_rx)),
            tx: Mutex::new(Some(to_world_tx)),
            waiting: None,
            done: false,
        })
    }
}

/// What the world's thread tells Python.
enum Msg {
    Decide {
        drone: usize,
        obs: Observation,
        ledger: Ledger,
        cost_kg: f64,
    },
    Done(Result<Value, String>),
}

/// Hands each decision to Python and waits for its answer; once Python has
/// gone (the episode dropped or reset), flies the rules to a quick end.
struct Asker {
    reward: RewardWeights,
    out: SyncSender<Msg>,
    back: Receiver<usize>,
    gone: bool,
}

impl ExternalPolicy for Asker {
    fn decide(&mut self, drone: usize, obs: &Observation, ledger: &Ledger) -> Action {
        if !self.gone {
            let asked = self.out.send(Msg::Decide {
                drone,
                obs: *obs,
                ledger: ledger.clone(),
                cost_kg: self.reward.cost_kg(ledger),
            });
            match asked.ok().and_then(|_| self.back.recv().ok()) {
                Some(a) => return Action::from_index(a).unwrap_or(Action::Continue),
                None => self.gone = true,
            }
        }
        RulePolicy.decide(obs)
    }
}

/// An episode answered step by step from Python. (The channels sit in
/// mutexes only so the class may be shared across Python threads; `step`
/// holds `&mut self` and never waits on them.)
#[pyclass]
struct Episode {
    rx: Mutex<Option<Receiver<Msg>>>,
    tx: Mutex<Option<SyncSender<usize>>>,
    /// The decision Python owes an answer to.
    waiting: Option<usize>,
    done: bool,
}

#[pymethods]
impl Episode {
    /// The number of features of an observation.
    #[classattr]
    const FEATURES: usize = FEATURES;

    /// Answers the decision asked (with `action`, an index into
    /// continue, deter, return_to_dock, wait; None for the first call) and
    /// runs to the next one. Gives a dict: for a decision `done` False,
    /// `drone`, `decision`, `features` (the learner's inputs), `allowed`
    /// (one flag an action), `observation` and `ledger`; at the end `done`
    /// True and the episode's summary.
    #[pyo3(signature = (action=None))]
    fn step<'py>(&mut self, py: Python<'py>, action: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
        if self.done {
            return Err(PyRuntimeError::new_err(
                "the episode has ended: start another",
            ));
        }
        match (self.waiting, action) {
            (Some(_), None) => {
                return Err(PyValueError::new_err(
                    "a decision is waiting: give an action",
                ));
            }
            (None, Some(_)) => {
                return Err(PyValueError::new_err(
                    "no decision is waiting: call step() with no action first",
                ));
            }
            (Some(_), Some(a)) if a >= Action::ALL.len() => {
                return Err(PyValueError::new_err(format!(
                    "action {a} is not one of 0..{} (continue, deter, return_to_dock, wait)",
                    Action::ALL.len()
                )));
            }
            (Some(_), Some(a)) => {
                let stopped = || PyRuntimeError::new_err("the episode's world has stopped");
                let tx = lock(&mut self.tx).as_ref().ok_or_else(stopped)?;
                tx.send(a).map_err(|_| stopped())?;
            }
            (None, None) => {}
        }
        let silent = || PyRuntimeError::new_err("the episode's world stopped without a word");
        let rx = lock(&mut self.rx).take().ok_or_else(silent)?;
        let (rx, msg) = py.detach(move || {
            let m = rx.recv();
            (rx, m)
        });
        *lock(&mut self.rx) = Some(rx);
        let msg = msg.map_err(|_| silent())?;
        let v = match msg {
            Msg::Decide {
                drone,
                obs,
                ledger,
                cost_kg,
            } => {
                self.waiting = Some(drone);
                serde_json::json!({
                    "done": false,
                    "drone": drone,
                    "decision": obs.decision,
                    "features": features(&obs).to_vec(),
                    "allowed": obs.allowed.mask(),
                    "observation": obs,
                    "ledger": ledger,
                    "cost_kg": cost_kg,
                })
            }
            Msg::Done(r) => {
                self.waiting = None;
                self.done = true;
                *lock(&mut self.tx) = None;
                let mut s = r.map_err(PyValueError::new_err)?;
                s["done"] = Value::Bool(true);
                s
            }
        };
        to_py(py, &v)
    }

    /// Whether the episode has ended.
    #[getter]
    fn done(&self) -> bool {
        self.done
    }
}

/// The value in `m`, poisoned or not (nothing is left half-done in it).
fn lock<T>(m: &mut Mutex<T>) -> &mut T {
    m.get_mut().unwrap_or_else(|e| e.into_inner())
}

/// GUARD's digital twin from Python (the Rust half of `guard`).
#[pymodule]
fn _twin(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("run_season", wrap_pyfunction!(run_season_py, m)?)?;
    m.add_class::<Twin>()?;
    m.add_class::<Episode>()?;
    m.add(
        "FEATURE_NAMES",
        guard_core::mission::policy::mlp::FEATURE_NAMES.to_vec(),
    )?;
    m.add(
        "ACTIONS",
        vec!["continue", "deter", "return_to_dock", "wait"],
    )?;
    Ok(())
}
