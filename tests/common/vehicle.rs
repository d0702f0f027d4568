//! The pymavlink test vehicle (`scripts/px4/px4_sim.py`, an independent
//! MAVLink implementation that answers as PX4 does) and `guard fly`
//! against it, for the tests that fly: ports, the vehicle's process, its
//! report and the event log.

use super::*;
use std::process::{Child, Command, Stdio};

/// The project's Python with pymavlink (and OpenCV, which setup installs with it).
pub fn python() -> Option<std::path::PathBuf> {
    venv_python("pymavlink", "GUARD_REQUIRE_PYMAVLINK")
}

pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Waits until the test vehicle's dock listens on `port` (its Python
/// takes a while to start on a busy machine); gives up after 30 s, and
/// the flight that follows then says why.
pub fn wait_for_dock(port: u16) {
    let until = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while std::time::Instant::now() < until {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// The paper farm's station S1, where the vehicle's home is.
pub const HOME: &str = "44.85534978,-92.81667167,250";

pub struct Sim(pub Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn sim(py: &std::path::Path, port: u16, extra: &[&str]) -> Sim {
    let script = fixture("../scripts/px4/px4_sim.py");
    let mut args = vec![
        script.to_string_lossy().into_owned(),
        "--port".into(),
        port.to_string(),
        "--home".into(),
        HOME.into(),
        "--max-wall-s".into(),
        "240".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    Sim(Command::new(py)
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("test vehicle starts"))
}

/// Runs `guard fly` on the paper farm against the vehicle on `port`.
pub fn fly(port: u16, extra: &[&str]) -> std::process::Output {
    let link = format!("udpin:127.0.0.1:{port}");
    let farm = paper();
    let mut args = vec!["fly", "--link", &link, "--farm", &farm];
    args.extend_from_slice(extra);
    // The test vehicle gives up after 240 s of the wall.
    run_for(&args, 300)
}

pub fn paper() -> String {
    fixture("farms/guard-paper.geojson")
        .to_string_lossy()
        .into_owned()
}

pub fn sim_report(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).expect("the vehicle's report");
    serde_json::from_str(&text).expect("report JSON")
}

pub fn events_in(path: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .expect("event log")
        .lines()
        .map(|l| serde_json::from_str(l).expect("event JSON"))
        .collect()
}

/// The paper farm's plan cut to its first two waypoints (a short lap).
pub fn short_plan(dir: &std::path::Path) -> String {
    let path = dir.join("plan.json");
    let p = path.to_string_lossy().into_owned();
    let out = run(&["plan", &paper(), "--out", &p]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("plan")).expect("json");
    let order = plan["drones"][0]["waypoint_order"]
        .as_array()
        .expect("order")[..2]
        .to_vec();
    plan["drones"][0]["waypoint_order"] = serde_json::Value::Array(order);
    std::fs::write(&path, plan.to_string()).expect("write plan");
    p
}

/// One lap of `guard fly` (with `fly_extra`) against the vehicle started
/// with `vehicle`'s arguments, at 8x, the vehicle also the dock: the
/// vehicle's report, the event log and guard's output.
pub fn fly_against(
    name: &str,
    vehicle: &[&str],
    fly_extra: &[&str],
) -> Option<(
    serde_json::Value,
    Vec<serde_json::Value>,
    std::process::Output,
)> {
    let py = python()?;
    let (port, dock_port) = (free_port(), free_tcp_port());
    let dir = tempdir(name);
    let report = dir.join("vehicle.json");
    let (dock_arg, report_arg) = (dock_port.to_string(), report.to_string_lossy().into_owned());
    let mut args = vec![
        "--speed",
        "8",
        "--dock-port",
        &dock_arg,
        "--report",
        &report_arg,
    ];
    args.extend_from_slice(vehicle);
    let sim = sim(&py, port, &args);
    wait_for_dock(dock_port);
    let log = dir.join("events.jsonl");
    let (dock_url, log_arg) = (
        format!("tcp:127.0.0.1:{dock_port}"),
        log.to_string_lossy().into_owned(),
    );
    let mut fly_args = vec![
        "--laps",
        "1",
        "--dock",
        &dock_url,
        "--no-signing",
        "--window-h",
        "2",
        "--time-scale",
        "8",
        "--log",
        &log_arg,
    ];
    fly_args.extend_from_slice(fly_extra);
    let out = fly(port, &fly_args);
    // Let the vehicle see out whatever guard did last.
    std::thread::sleep(std::time::Duration::from_millis(500));
    drop(sim);
    Some((sim_report(&report), events_in(&log), out))
}
