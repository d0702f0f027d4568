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
