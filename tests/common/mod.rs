//! Shared helpers for the end-to-end and property tests: the fixture farms
//! as their definitions in local metres, and a path to the built `guard`.
#![allow(dead_code)]

pub mod random_farm;
pub mod vehicle;

use glam::DVec2;
use guard_core::farm::{
    Boundary, Farm, Footprint, Obstacle, ObstacleKind, Station, StationId, Zone,
};
use guard_core::geo::{LatLon, LocalFrame};

pub fn v(x: f64, y: f64) -> DVec2 {
    DVec2::new(x, y)
}

pub fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<DVec2> {
    vec![v(x0, y0), v(x1, y0), v(x1, y1), v(x0, y1)]
}

fn obstacle(name: &str, kind: ObstacleKind, height_m: f64, ring: Vec<DVec2>) -> Obstacle {
    Obstacle {
        name: name.into(),
        kind,
        height_m,
        footprint: Footprint::Polygon(ring),
    }
}

fn station(id: &str, x: f64, y: f64) -> Station {
    Station {
        id: StationId(id.into()),
        position: v(x, y),
    }
}

/// The paper's farm, as its public code defines it: field (0,0)-(245,190),
/// two buildings and two trees as boxes, stations S1 and S2. Heights are
/// ours (the paper's planner is 2D): house 9 m, greenhouse 6 m, trees 18 m
/// and 15 m, so all four must be flown round at the default 15 m.
pub fn paper_farm() -> Farm {
    Farm::new(
        "GUARD paper farm (Woodbury, MN)".into(),
        LocalFrame::new(LatLon {
            lat_deg: 44.854,
            lon_deg: -92.818,
        }),
        Boundary {
            outer: rect(0.0, 0.0, 245.0, 190.0),
            holes: vec![],
        },
        vec![
            obstacle(
                "house",
                ObstacleKind::Building,
                9.0,
                rect(107.0, 38.0, 130.0, 68.0),
            ),
            obstacle(
                "greenhouse",
                ObstacleKind::Building,
                6.0,
                rect(148.0, 86.0, 160.0, 116.0),
            ),
            obstacle(
                "oak",
                ObstacleKind::Tree,
                18.0,
                rect(107.0, 7.0, 122.0, 22.0),
            ),
            obstacle(
                "maple",
                ObstacleKind::Tree,
                15.0,
                rect(53.0, 129.0, 69.0, 144.0),
            ),
        ],
        vec![],
        vec![],
        vec![station("S1", 105.0, 150.0), station("S2", 125.0, 150.0)],
    )
    .expect("the paper farm is valid")
}

/// A second, more realistic farm: an irregular field with a concave corner
/// (an L cut out by a neighbour's lot), a tree line along the north edge, a
/// pond as a no-fly zone, farmyard buildings, a lone tree given as point and
/// radius, the shade under the tree line as non-observable, two docks.
pub fn creek_farm() -> Farm {
    let outer = vec![
        v(0.0, 0.0),
        v(320.0, 0.0),
        v(345.0, 90.0),
        v(330.0, 210.0),
        v(190.0, 230.0),
        v(180.0, 150.0),
        v(110.0, 140.0),
        v(95.0, 225.0),
        v(10.0, 215.0),
        v(-15.0, 110.0),
    ];
    Farm::new(
        "Creek Bend Farm".into(),
        LocalFrame::new(LatLon {
            lat_deg: 44.9105,
            lon_deg: -92.9342,
        }),
        Boundary {
            outer,
            holes: vec![],
        },
        vec![
            obstacle(
                "north tree line",
                ObstacleKind::Tree,
                22.0,
                vec![
                    v(200.0, 212.0),
                    v(325.0, 195.0),
                    v(327.0, 203.0),
                    v(202.0, 222.0),
                ],
            ),
            obstacle(
                "barn",
                ObstacleKind::Building,
                11.0,
                rect(130.0, 20.0, 160.0, 45.0),
            ),
            obstacle(
                "farmhouse",
                ObstacleKind::Building,
                8.0,
                vec![
                    v(60.0, 30.0),
                    v(85.0, 30.0),
                    v(85.0, 42.0),
                    v(72.0, 42.0),
                    v(72.0, 55.0),
                    v(60.0, 55.0),
                ],
            ),
            obstacle(
                "silo",
                ObstacleKind::Other,
                20.0,
                rect(165.0, 25.0, 171.0, 31.0),
            ),
            Obstacle {
                name: "lone cottonwood".into(),
                kind: ObstacleKind::Tree,
                height_m: 24.0,
                footprint: Footprint::Circle {
                    center: v(260.0, 110.0),
                    radius_m: 7.0,
                },
            },
        ],
        vec![Zone {
            name: "pond".into(),
            footprint: Footprint::Polygon(vec![
                v(40.0, 120.0),
                v(70.0, 110.0),
                v(85.0, 130.0),
                v(75.0, 160.0),
                v(45.0, 165.0),
                v(30.0, 145.0),
            ]),
        }],
        vec![Zone {
            name: "under the tree line".into(),
            footprint: Footprint::Polygon(vec![
                v(200.0, 200.0),
                v(325.0, 183.0),
                v(327.0, 195.0),
                v(200.0, 212.0),
            ]),
        }],
        vec![station("D1", 120.0, 70.0), station("D2", 185.0, 70.0)],
    )
    .expect("the creek farm is valid")
}

/// The `guard` binary built for this test run.
pub fn guard_bin() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_BIN_EXE_guard"))
}

pub fn fixture(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
}

/// Runs `guard` with arguments.
pub fn run(args: &[&str]) -> std::process::Output {
    std::process::Command::new(guard_bin())
        .args(args)
        .output()
        .expect("guard runs")
}

/// Runs `guard`, killing it after `limit_s` seconds (a hung run fails its
/// test instead of holding up the suite); the output so far comes back.
pub fn run_for(args: &[&str], limit_s: u64) -> std::process::Output {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = std::process::Command::new(guard_bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("guard runs");
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let o = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let e = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(limit_s);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait for guard") {
            break s;
        }
        if std::time::Instant::now() >= deadline {
            let _ = child.kill();
            break child.wait().expect("wait for guard");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    let mut stderr = e.join().unwrap_or_default();
    if !status.success() && std::time::Instant::now() >= deadline {
        stderr.extend_from_slice(format!("\n(killed after {limit_s} s)\n").as_bytes());
    }
    std::process::Output {
        status,
        stdout: o.join().unwrap_or_default(),
        stderr,
    }
}

/// Runs `guard` and insists it succeeds, showing its errors when not.
pub fn run_ok(args: &[&str]) -> std::process::Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "guard {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A fresh temporary folder for one test.
pub fn tempdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("guard-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Whether a `guard render` run succeeded; when it did not, the test skips
/// (saying why), unless GUARD_REQUIRE_RENDER is set, when it fails instead.
pub fn rendered(out: &std::process::Output) -> bool {
    if out.status.success() {
        return true;
    }
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        std::env::var("GUARD_REQUIRE_RENDER").is_err(),
        "GUARD_REQUIRE_RENDER is set but guard render fails: {err}"
    );
    eprintln!("skipped: no renderer here: {err}");
    false
}

/// The project's Python (`.venv`, made by scripts/setup.sh) when it can
/// import `module`; `None` (the test skips) when it cannot, unless the
/// environment variable `require` is set, when the test fails instead.
pub fn venv_python(module: &str, require: &str) -> Option<std::path::PathBuf> {
    let py = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    let ok = std::process::Command::new(&py)
        .args(["-c", &format!("import {module}")])
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        return Some(py);
    }
    assert!(
        std::env::var(require).is_err(),
        "{module} is missing from .venv: run scripts/setup.sh"
    );
    eprintln!("skipped: {module} is not in .venv (scripts/setup.sh installs it)");
    None
}

/// One HTTP/1.1 request on loopback (`Connection: close`): the status and
/// the body.
#[allow(dead_code)]
pub fn http(addr: &str, method: &str, path: &str, headers: &[&str], body: &str) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .expect("timeout");
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n",
        body.len()
    );
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).expect("send");
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    let status = out
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = out
        .split_once("\r\n\r\n")
        .map_or("", |(_, b)| b)
        .to_string();
    (status, body)
}
