//! End to end: run `guard plan` as a user would and check what it writes.

mod common;

use common::{run, run_ok, tempdir};
use serde_json::Value;

#[test]
fn plan_writes_json_qgc_geojson_and_svg() {
    let dir = tempdir("plan-two-drones");
    let farm = common::fixture("farms/guard-paper.geojson");
    run_ok(&[
        "plan",
        farm.to_str().expect("utf8"),
        "--drones",
        "2",
        "--seed",
        "3",
        "--out-dir",
        dir.to_str().expect("utf8"),
    ]);
    let plan: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plan.json")).expect("plan.json"))
            .expect("json");
    assert_eq!(plan["solver"], "best");
    assert_eq!(plan["seed"], 3);
    assert_eq!(
        plan["coverage_waypoints_local_m"].as_array().map(Vec::len),
        Some(29)
    );
    assert_eq!(plan["dropped_waypoints"].as_array().map(Vec::len), Some(1));
    let drones = plan["drones"].as_array().expect("drones");
    assert_eq!(drones.len(), 2);
    let mut total = 0.0;
    for d in drones {
        for key in [
            "station",
            "altitude_m",
            "path_local_m",
            "path_wgs84",
            "distance_m",
            "turn_deg",
            "energy_kj",
            "valid",
        ] {
            assert!(!d[key].is_null(), "drone field {key} missing");
        }
        assert_eq!(d["valid"], true);
        let path = d["path_local_m"].as_array().expect("path");
        assert_eq!(path.first(), path.last());
        let wgs = d["path_wgs84"].as_array().expect("wgs");
        assert_eq!(wgs.len(), path.len());
        let lat = wgs[0][0].as_f64().expect("lat");
        assert!((44.85..44.86).contains(&lat), "lat {lat}");
        total += d["energy_kj"].as_f64().expect("energy");
    }
    assert!((plan["total_energy_kj"].as_f64().expect("total") - total).abs() < 1e-9);
    assert!(
        plan["energy_model"]["convention"]
            .as_str()
            .expect("convention")
            .contains("no turn on the first departure")
    );

    for k in 1..=2 {
        let qgc: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("drone-drone{k}.plan"))).expect(".plan"),
        )
        .expect("json");
        assert_eq!(qgc["fileType"], "Plan");
        assert_eq!(qgc["mission"]["firmwareType"], 12);
        let items = qgc["mission"]["items"].as_array().expect("items");
        assert_eq!(items[0]["command"], 22, "takeoff first");
        assert_eq!(items[items.len() - 1]["command"], 21, "land last");
        let n_path = drones[k - 1]["path_local_m"]
            .as_array()
            .map(Vec::len)
            .expect("path");
        assert_eq!(
            items.len(),
            n_path + 1,
            "takeoff + every path point after the station + land"
        );
        let fences = qgc["geoFence"]["polygons"].as_array().expect("polygons");
        assert_eq!(fences.iter().filter(|p| p["inclusion"] == true).count(), 1);
        assert_eq!(
            fences.iter().filter(|p| p["inclusion"] == false).count(),
            4,
            "all four obstacles block at 15 m"
        );
        assert_eq!(
            qgc["rallyPoints"]["points"].as_array().map(Vec::len),
            Some(2)
        );
    }
    let gj: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plan.geojson")).expect("geojson"))
            .expect("json");
    let tours = gj["features"]
        .as_array()
        .expect("features")
        .iter()
        .filter(|f| f["properties"]["role"] == "tour")
        .count();
    assert_eq!(tours, 2);
    let svg = std::fs::read_to_string(dir.join("plan.svg")).expect("svg");
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("drone 2 from S2"));
}

#[test]
fn plan_to_stdout_and_every_solver() {
    let farm = common::fixture("farms/creek-bend.geojson");
    for solver in ["back-and-forth", "as", "mmas", "best"] {
        let out = run_ok(&[
            "plan",
            farm.to_str().expect("utf8"),
            "--solver",
            solver,
            "--ants",
            "30",
            "--iterations",
            "10",
        ]);
        let plan: Value = serde_json::from_slice(&out.stdout).expect("plan JSON on stdout");
        assert_eq!(plan["solver"], solver);
        assert_eq!(plan["drones"][0]["valid"], true, "{solver}");
        let reasons: Vec<String> = plan["dropped_waypoints"]
            .as_array()
            .expect("dropped")
            .iter()
            .map(|d| d["reason"].to_string())
            .collect();
        assert!(
            reasons.iter().any(|r| r.contains("no_fly")),
            "pond drops waypoints: {reasons:?}"
        );
    }
}

#[test]
fn bad_input_gets_a_clear_error_and_exit_code_2() {
    let dir = tempdir("bad-input");
    let broken = dir.join("broken.geojson");
    let text = std::fs::read_to_string(common::fixture("farms/guard-paper.geojson"))
        .expect("fixture")
        .replace("\"station\"", "\"statoin\"");
    std::fs::write(&broken, text).expect("write");
    let out = run(&["plan", broken.to_str().expect("utf8")]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.geojson") && err.contains("unknown role \"statoin\""),
        "{err}"
    );

    let out = run(&["plan", "no/such/farm.geojson"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("cannot read farm map no/such/farm.geojson")
    );

    let farm = common::fixture("farms/guard-paper.geojson");
    for (args, needle) in [
        (vec!["--drones", "3"], "3 drones need 3 stations"),
        (vec!["--solver", "genetic"], "--solver 'genetic'"),
        (vec!["--spacing-m", "-4"], "spacing_m = -4"),
        (vec!["--altitude-m", "500"], "altitude_m = 500"),
        (vec!["--split", "y:3", "--drones", "2"], "--split 'y:3'"),
        (vec!["--stations", "S9"], "station 'S9' is not in the map"),
    ] {
        let mut a = vec!["plan", farm.to_str().expect("utf8")];
        a.extend(args);
        let out = run(&a);
        assert_eq!(out.status.code(), Some(2), "{a:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{a:?}: {err}");
    }
}

#[test]
fn compare_reproduces_the_experiment_table() {
    let dir = tempdir("compare");
    let farm = common::fixture("farms/guard-paper.geojson");
    let out = run_ok(&[
        "plan",
        "compare",
        farm.to_str().expect("utf8"),
        "--trials",
        "3",
        "--ants",
        "40",
        "--iterations",
        "10",
        "--out-dir",
        dir.to_str().expect("utf8"),
    ]);
    let table = String::from_utf8_lossy(&out.stdout);
    let progress = String::from_utf8_lossy(&out.stderr);
    for line in [
        "[1/10] 1 drone(s), back-and-forth",
        "[10/10] 2 drone(s), best",
    ] {
        assert!(
            progress.contains(line),
            "no progress line '{line}': {progress}"
        );
    }
    assert!(
        table.contains("| 1 | as |")
            && table.contains("| 2 | mmas |")
            && table.contains("optimized"),
        "{table}"
    );
    let rows: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).expect("json"))
            .expect("json");
    for r in rows.as_array().expect("rows") {
        assert_eq!(r["valid"], r["trials"], "every trial valid: {r}");
    }
    assert!(
        std::fs::read_to_string(dir.join("compare.svg"))
            .expect("svg")
            .contains("paper, 1 drone")
    );
}
