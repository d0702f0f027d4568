//! Python bindings of GUARD's digital twin (PyO3; built with maturin from
//! this folder, never published). A thin skin: it reads the farm map and
//! the scenario as `guard season` does, runs `guard_twin::run_season`, and
//! hands back the summary, the nights and the event log as Python values.
//! It adds no mission logic of its own, and the same arguments give the
//! same event log, byte for byte, as `guard season`.

use guard_core::farm::geojson::parse_farm;
use guard_core::time::Date;
use guard_twin::{Scenario, run_season};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;
use std::path::Path;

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

/// Runs a season in the twin, as `guard season` does: `farm` a GeoJSON
/// map, `start` and `end` the first and last evenings (YYYY-MM-DD),
/// `scenario` a TOML file (its `weather.csv` read beside it). Gives a dict
/// with `summary` (as `summary.json`), `nights` (one dict a night) and,
/// when `keep_log`, `log` (the event log's text).
#[pyfunction]
#[pyo3(signature = (farm, start, end, seed=0, drones=1, scenario=None, keep_log=false))]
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
) -> PyResult<Bound<'py, PyAny>> {
    let map = parse_farm(&read(farm, "the farm map")?)
        .map_err(|e| PyValueError::new_err(format!("farm map {farm}: {e}")))?;
    let (sc, weather) = Scenario::read_file(scenario.map(Path::new)).map_err(|e| {
        if e.starts_with("cannot read") {
            PyOSError::new_err(e)
        } else {
            PyValueError::new_err(e)
        }
    })?;
    let (from, to) = (date("start", start)?, date("end", end)?);
    if to < from {
        return Err(PyValueError::new_err(format!("end {end} is before start {start}")));
    }
    if drones == 0 {
        return Err(PyValueError::new_err("drones must be at least 1"));
    }
    let season = py
        .detach(|| {
            run_season(&map, &sc, drones, from, to, seed, None, keep_log, weather.as_deref(), &mut |_| {})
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

/// GUARD's digital twin from Python.
#[pymodule]
fn guard(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("run_season", wrap_pyfunction!(run_season_py, m)?)?;
    Ok(())
}
