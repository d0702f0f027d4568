//! The Python bindings (`python/`, PyO3, installed into .venv by
//! `scripts/test.sh` with `pip install ./python`): a season run from Python
//! gives the same event log, by its SHA-256, as `guard season` with the
//! same farm, dates, seed and scenario; bad arguments raise an exception
//! naming what is wrong.
//!
//! Skips, saying so, when the module is not installed, unless
//! GUARD_REQUIRE_BINDINGS is set (scripts/test.sh sets it).

mod common;

fn season_sha(dir: &std::path::Path, extra: &[&str]) -> String {
    let farm = common::fixture("farms/guard-paper.geojson");
    let mut args = vec![
        "season",
        "--farm",
        farm.to_str().expect("path"),
        "--from",
        "2025-06-01",
        "--to",
        "2025-06-20",
        "--seed",
        "3",
        "--out",
        dir.to_str().expect("path"),
    ];
    args.extend_from_slice(extra);
    common::run_ok(&args);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
            .expect("json");
    s["event_log_sha256"].as_str().expect("sha").to_string()
}

#[test]
fn a_season_from_python_is_guard_season_s_season() {
    let Some(py) = common::venv_python("guard", "GUARD_REQUIRE_BINDINGS") else {
        return;
    };
    let dir = common::tempdir("python-bindings");
    let farm = common::fixture("farms/guard-paper.geojson");
    let faults = common::fixture("scenarios/faults-demo.toml");
    for (name, scenario) in [("default", None), ("faults", Some(&faults))] {
        let want = match scenario {
            Some(s) => season_sha(&dir.join(name), &["--scenario", s.to_str().expect("path")]),
            None => season_sha(&dir.join(name), &[]),
        };
        let code = format!(
            "import guard\n\
s = guard.run_season({farm:?}, '2025-06-01', '2025-06-20', seed=3, scenario={sc}, keep_log=True)\n\
assert len(s['nights']) == 20, len(s['nights'])\n\
assert s['log'].count('\\n') == s['summary']['event_log_lines']\n\
print(s['summary']['event_log_sha256'])\n",
            farm = farm.to_str().expect("path"),
            sc = scenario.map_or("None".to_string(), |s| format!(
                "{:?}",
                s.to_str().expect("path")
            )),
        );
        let out = std::process::Command::new(&py)
            .args(["-c", &code])
            .output()
            .expect("python runs");
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            want,
            "{name}: Python's season differs from guard season's"
        );
    }
    // Bad arguments: an exception that names what is wrong.
    for (call, needle) in [
        (
            "guard.run_season('nowhere.geojson', '2025-06-01', '2025-06-02')",
            "cannot read the farm map nowhere.geojson",
        ),
        (
            &format!(
                "guard.run_season({:?}, '2025-06-31', '2025-07-02')",
                farm.to_str().expect("path")
            ),
            "start",
        ),
        (
            &format!(
                "guard.run_season({:?}, '2025-07-02', '2025-07-01')",
                farm.to_str().expect("path")
            ),
            "before start",
        ),
    ] {
        let code = format!(
            "import guard\ntry:\n    {call}\nexcept (OSError, ValueError) as e:\n    print(e)\n"
        );
        let out = std::process::Command::new(&py)
            .args(["-c", &code])
            .output()
            .expect("python runs");
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(
            said.contains(needle),
            "{call}: {said}{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// The Gymnasium and PettingZoo environments pass their own checkers, stay
/// deterministic, and random actions break no rule
/// (`scripts/check/check_env.py`).
#[test]
fn the_environments_pass_their_checkers_and_random_actions_break_no_rule() {
    let Some(py) = common::venv_python("guard.env", "GUARD_REQUIRE_BINDINGS") else {
        return;
    };
    let out = std::process::Command::new(&py)
        .arg("scripts/check/check_env.py")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("python runs");
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for line in [
        "check_env: passed",
        "0 violations",
        "parallel_api_test: passed",
    ] {
        assert!(said.contains(line), "{line:?} not in {said}");
    }
}

/// A small sweep on a local Ray (two dock layouts, one and two drones,
/// three seeds): every season comes back, the two whose
/// workers were killed on their first try are retried, the table and the
/// plot are written, and the results are those of the same seasons run one
/// after another; a grid that names a missing farm is refused.
#[test]
fn a_sweep_on_ray_retries_killed_workers_and_matches_a_sequential_run() {
    let Some(py) = common::venv_python("ray", "GUARD_REQUIRE_BINDINGS") else {
        return;
    };
    let dir = common::tempdir("sweep");
    let farm = common::fixture("farms/guard-paper.geojson");
    let grid = dir.join("grid.toml");
    std::fs::write(
        &grid,
        format!(
            "name = \"test sweep\"\nstart = \"2025-07-01\"\nend = \"2025-07-05\"\nseeds = 3\n\
             farms = [{farm:?}]\ndrones = [1, 2]\n\
             [packs.small]\n\"mission.pack.capacity_ah\" = 5.0\n\"battery.capacity_ah\" = 5.0\n\
             [docks]\n\"as drawn\" = []\n\
             moved = [[-92.81657, 44.85545], [-92.81641865868205, 44.85534978360412]]\n"
        ),
    )
    .expect("grid");
    let sweep = |out: &str, extra: &[&str]| {
        let o = std::process::Command::new(&py)
            .args(["-m", "guard.sweep", grid.to_str().expect("path"), "--out"])
            .arg(dir.join(out))
            .args(extra)
            .env_remove("RAY_ADDRESS")
            .output()
            .expect("python runs");
        let said = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{said}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        said
    };
    let said = sweep("ray", &["--kill-first", "2"]);
    assert!(said.contains("12 of 12 seasons"), "{said}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("ray/summary.json")).expect("summary"),
    )
    .expect("json");
    assert_eq!(summary["retried"], 2, "{summary}");
    assert_eq!(summary["missing"].as_array().map(Vec::len), Some(0));
    assert!(dir.join("ray/damage.svg").exists());
    sweep("seq", &["--sequential"]);
    let table = |d: &str| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(dir.join(d).join("seasons.csv")).expect("csv");
        let head: Vec<&str> = text.lines().next().expect("header").split(',').collect();
        let keep: Vec<usize> = (0..head.len())
            .filter(|&i| !["attempts", "wall_s"].contains(&head[i]))
            .collect();
        text.lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                keep.iter().map(|&i| f[i].to_string()).collect()
            })
            .collect()
    };
    let (ray, seq) = (table("ray"), table("seq"));
    assert_eq!(ray.len(), 13);
    assert_eq!(ray, seq, "Ray's seasons differ from the sequential run's");
    assert!(ray[1..].iter().all(|r| r[7] == "ok"), "{ray:?}");
    // The moved docks fly another season than the drawn ones.
    let by = |docks: &str| -> Vec<&String> {
        ray[1..]
            .iter()
            .filter(|r| r[2] == docks)
            .map(|r| &r[8])
            .collect()
    };
    assert_ne!(by("as drawn"), by("moved"));

    // A season that cannot run (three drones, two docks) is recorded with
    // the reason the task raised, not Ray's wrapper ("RayTaskError(...):
    // ray::run_job() (pid=...)").
    std::fs::write(
        &grid,
        format!(
            "start = \"2025-07-01\"\nend = \"2025-07-02\"\nseeds = 1\nfarms = [{farm:?}]\ndrones = [3]\n"
        ),
    )
    .expect("grid");
    let o = std::process::Command::new(&py)
        .args(["-m", "guard.sweep", grid.to_str().expect("path"), "--out"])
        .arg(dir.join("failing"))
        .env_remove("RAY_ADDRESS")
        .output()
        .expect("python runs");
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("failing/summary.json")).expect("summary"),
    )
    .expect("json");
    let why = summary["missing"][0]["error"]
        .as_str()
        .unwrap_or("")
        .to_string();
    assert!(
        !why.contains("RayTaskError") && !why.contains("ray::"),
        "{why}"
    );
    assert!(
        why.contains("station"),
        "the reason names the stations: {why}"
    );

    std::fs::write(&grid, "farms = [\"nowhere.geojson\"]\n").expect("grid");
    let o = std::process::Command::new(&py)
        .args(["-m", "guard.sweep", grid.to_str().expect("path"), "--out"])
        .arg(dir.join("bad"))
        .output()
        .expect("python runs");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cannot read the farm") && err.contains("nowhere.geojson"),
        "{err}"
    );
}
