//! `guard run CONFIG`, the service, as systemd runs it on the drone's
//! computer: its config's errors name the file and the field; the
//! watchdog (systemd's through `NOTIFY_SOCKET`, or the loop's own) sees a
//! hang injected into the control loop; the unit in `packaging/` passes
//! `systemd-analyze verify`; and two compressed nights against the
//! pymavlink test vehicle, with the service killed (`kill -9`) by day and
//! started again, are both flown and docked.

mod common;

use common::vehicle::*;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};

/// A config for the service in `dir`, on the paper farm's short plan.
fn config(dir: &Path, link: &str, extra: &str) -> PathBuf {
    let path = dir.join("guard.toml");
    let text = format!(
        r#"[farm]
map = "{map}"

[link]
url = "{link}"
signing = false
connect_timeout_s = 20.0

[records]
dir = "records"
budget_mb = 50.0

[schedule]
lead_min = 0.0

{extra}
"#,
        map = paper(),
    );
    std::fs::write(&path, text).expect("write config");
    path
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_bad_config_is_refused_naming_the_file_and_the_field() {
    let dir = common::tempdir("run-bad-config");
    let cases = [
        (
            "[sim]\nnight_h = 1.0\nday_h = 0.5\nspeed = 2.0\n",
            "unknown field `speed`",
        ),
        (
            "[sim]\nnight_h = 0.0\nday_h = 0.5\n",
            "night_h must be more than 0",
        ),
        ("[camera]\nfps = \"fast\"\n", "invalid type"),
    ];
    for (extra, want) in cases {
        let cfg = config(&dir, "udpin:127.0.0.1:9", extra);
        let out = common::run_for(&["run", &cfg.to_string_lossy()], 30);
        assert!(!out.status.success());
        let err = stderr(&out);
        assert!(err.contains(want), "{extra}: {err}");
        assert!(err.contains("guard.toml"), "names the file: {err}");
    }
    // A system id PX4 cannot have (0 is MAVLink's broadcast).
    let cfg = config(&dir, "udpin:127.0.0.1:9", "");
    let text = std::fs::read_to_string(&cfg).expect("read config");
    std::fs::write(
        &cfg,
        text.replace("signing = false\n", "signing = false\nsystem_id = 0\n"),
    )
    .expect("write config");
    {
        let out = common::run_for(&["run", &cfg.to_string_lossy()], 30);
        assert!(!out.status.success());
        let err = stderr(&out);
        assert!(
            err.contains("[link] system_id = 0 must be from 1 to 254"),
            "{err}"
        );
    }
    // Signing on without a key, and a season date that is no date.
    let path = dir.join("guard.toml");
    let text = std::fs::read_to_string(config(&dir, "udpin:127.0.0.1:9", ""))
        .expect("config")
        .replace("signing = false\n", "");
    std::fs::write(&path, text).expect("write");
    let err = stderr(&common::run_for(&["run", &path.to_string_lossy()], 30));
    assert!(err.contains("[link] MAVLink signing is on"), "{err}");
    let cfg = config(&dir, "udpin:127.0.0.1:9", "");
    let text = std::fs::read_to_string(&cfg)
        .expect("config")
        .replace("lead_min = 0.0", "lead_min = 0.0\nseason_first = \"April\"");
    std::fs::write(&cfg, text).expect("write");
    let err = stderr(&common::run_for(&["run", &cfg.to_string_lossy()], 30));
    assert!(
        err.contains("season_first = \"April\": give MM-DD"),
        "{err}"
    );
    let err = stderr(&common::run(&["run", "/nonexistent/guard.toml"]));
    assert!(
        err.contains("cannot read the service's config /nonexistent/guard.toml"),
        "{err}"
    );
}

/// A simulator calendar whose first night starts at once, and a port
/// nobody answers on: the night's control loop runs, waiting for PX4.
fn waiting_service(dir: &Path) -> PathBuf {
    let port = free_port();
    config(
        dir,
        &format!("udpin:127.0.0.1:{port}"),
        "[sim]\ntime_scale = 8.0\nnight_h = 2.0\nday_h = 1.0\n",
    )
}

fn spawn(args: &[&str], env: &[(&str, &str)]) -> Child {
    let mut cmd = std::process::Command::new(common::guard_bin());
    cmd.args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("WATCHDOG_PID");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().expect("guard runs")
}

fn wait_for(child: &mut Child, limit_s: f64) -> Option<std::process::ExitStatus> {
    let end = std::time::Instant::now() + std::time::Duration::from_secs_f64(limit_s);
    while std::time::Instant::now() < end {
        if let Some(s) = child.try_wait().expect("wait") {
            return Some(s);
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    None
}

#[test]
fn without_systemd_the_loops_own_watchdog_ends_a_hung_loop() {
    use std::os::unix::process::ExitStatusExt;
    let dir = common::tempdir("run-own-watchdog");
    let cfg = waiting_service(&dir);
    let mut child = spawn(
        &[
            "run",
            &cfg.to_string_lossy(),
            "--watchdog-s",
            "2",
            "--inject-hang-after-s",
            "3",
        ],
        &[],
    );
    let status = wait_for(&mut child, 30.0);
    let _ = child.kill();
    let mut err = String::new();
    let _ = child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err);
    let status = status.unwrap_or_else(|| panic!("still running after 30 s:\n{err}"));
    assert!(
        err.contains("fault injection: the control loop hangs now"),
        "{err}"
    );
    assert!(
        err.contains("watchdog: the control loop has not run for"),
        "{err}"
    );
    // Aborted, so that whoever supervises it starts it again.
    assert_eq!(status.signal(), Some(6), "{status:?}\n{err}");
}

#[test]
fn under_systemd_the_pings_stop_when_the_loop_hangs() {
    use std::os::unix::net::UnixDatagram;
    let dir = common::tempdir("run-systemd-watchdog");
    let cfg = waiting_service(&dir);
    let sock_path = dir.join("notify.sock");
    let _ = std::fs::remove_file(&sock_path);
    let sock = UnixDatagram::bind(&sock_path).expect("bind the notify socket");
    sock.set_read_timeout(Some(std::time::Duration::from_millis(200)))
        .expect("timeout");
    let started = std::time::Instant::now();
    let mut child = spawn(
        &["run", &cfg.to_string_lossy(), "--inject-hang-after-s", "4"],
        &[
            ("NOTIFY_SOCKET", &sock_path.to_string_lossy()),
            ("WATCHDOG_USEC", "2000000"),
        ],
    );
    let mut got: Vec<(f64, String)> = Vec::new();
    let mut buf = [0u8; 512];
    while started.elapsed().as_secs_f64() < 10.0 {
        if let Ok(n) = sock.recv(&mut buf) {
            got.push((
                started.elapsed().as_secs_f64(),
                String::from_utf8_lossy(&buf[..n]).into_owned(),
            ));
        }
    }
    // systemd would now kill it: the pings stopped.
    let _ = child.kill();
    let _ = child.wait();
    let mut err = String::new();
    let _ = child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err);
    assert!(got.iter().any(|(_, m)| m == "READY=1"), "{got:?}");
    assert!(err.contains("watchdog systemd's (2 s)"), "{err}");
    let pings: Vec<f64> = got
        .iter()
        .filter(|(_, m)| m == "WATCHDOG=1")
        .map(|(t, _)| *t)
        .collect();
    assert!(pings.len() >= 4, "pings while the loop ran: {pings:?}");
    let last = pings.last().copied().unwrap_or(0.0);
    assert!(
        10.0 - last > 4.0,
        "the pings must stop with the hang (the last at {last:.1} s): {pings:?}\n{err}"
    );
    assert!(err.contains("fault injection"), "{err}");
}

#[test]
fn the_unit_passes_systemd_analyze_verify() {
    let Ok(v) = std::process::Command::new("systemd-analyze")
        .arg("--version")
        .output()
    else {
        eprintln!("skipped: no systemd-analyze here");
        return;
    };
    assert!(v.status.success());
    let dir = common::tempdir("run-unit");
    // The unit as installed, with ExecStart pointing at this build.
    let unit = std::fs::read_to_string(common::fixture("../packaging/guard.service"))
        .expect("the unit")
        .replace("/usr/bin/guard", &common::guard_bin().to_string_lossy());
    let path = dir.join("guard.service");
    std::fs::write(&path, unit).expect("write");
    let out = std::process::Command::new("systemd-analyze")
        .args(["verify", &path.to_string_lossy()])
        .output()
        .expect("systemd-analyze runs");
    let text =
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout);
    // User= names a user the package makes; nothing else may be said.
    let said: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(out.status.success() && said.is_empty(), "{text}");
}

/// A scenario whose nights may be short: sorties of a minute.
const SHORT_NIGHTS: &str = "[mission]\nmin_sortie_s = 60.0\ndawn_margin_s = 30.0\n";

#[test]
fn two_nights_with_a_kill_by_day_between_them_are_both_flown_and_docked() {
    let Some(py) = python() else { return };
    let (port, dock_port) = (free_port(), free_tcp_port());
    let dir = common::tempdir("run-two-nights");
    let plan = short_plan(&dir);
    // The service's station, served by day too.
    let station = format!("127.0.0.1:{}", free_tcp_port());
    let token = "two-nights-token-0123456789";
    let tokens = dir.join("station.tokens");
    std::fs::write(&tokens, format!("farmer {token}\n")).expect("tokens");
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&tokens, std::fs::Permissions::from_mode(0o600)).expect("mode");
    }
    std::fs::write(dir.join("short.toml"), SHORT_NIGHTS).expect("scenario");
    let report = dir.join("vehicle.json");
    let dock_arg = dock_port.to_string();
    let report_arg = report.to_string_lossy().into_owned();
    let _sim = sim(
        &py,
        port,
        &[
            "--speed",
            "8",
            "--dock-port",
            &dock_arg,
            "--report",
            &report_arg,
            "--max-wall-s",
            "400",
        ],
    );
    wait_for_dock(dock_port);
    let cfg = config(
        &dir,
        &format!("udpin:127.0.0.1:{port}"),
        &format!(
            "[dock]\nurl = \"tcp:127.0.0.1:{dock_port}\"\n\n[station]\naddress = \"{station}\"\ntoken_file = \"station.tokens\"\n\n[sim]\ntime_scale = 8.0\nnight_h = 0.1\nday_h = 0.1\n"
        ),
    );
    let text = std::fs::read_to_string(&cfg).expect("config").replace(
        "[farm]\n",
        &format!("[farm]\nplan = \"{plan}\"\nscenario = \"short.toml\"\n"),
    );
    std::fs::write(&cfg, text).expect("write");
    let cfg_arg = cfg.to_string_lossy().into_owned();
    // The first night, then killed by day.
    let mut first = spawn(&["run", &cfg_arg], &[]);
    let records = dir.join("records");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(150);
    let mut err1 = String::new();
    let mut stderr1 = first.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr1.read_to_string(&mut s);
        s
    });
    // Night one is over once its log says docked after the dawn line.
    let night_over = |dir: &Path| -> bool {
        std::fs::read_dir(dir).ok().is_some_and(|rd| {
            rd.filter_map(|e| e.ok())
                .filter(|e| e.path().extension().is_some_and(|x| x == "jsonl"))
                .any(|e| std::fs::read_to_string(e.path()).is_ok_and(|t| t.contains("\"docked\"")))
        })
    };
    while std::time::Instant::now() < deadline && !night_over(&records) {
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
    // Into the day: the service sleeps, and its station says so and
    // refuses commands; then it is killed.
    let day = std::time::Instant::now() + std::time::Duration::from_secs(60);
    // (The timeline is in order: the sleep said after the night's docking.)
    let asleep = |t: &str| t.rfind("sleeping until") > t.rfind("\"docked\"");
    let mut timeline = String::new();
    while std::time::Instant::now() < day && !asleep(&timeline) {
        std::thread::sleep(std::time::Duration::from_millis(500));
        timeline = common::http(&station, "GET", "/api/timeline", &[], "").1;
    }
    assert!(
        asleep(&timeline),
        "the station never said the service sleeps after the night: {timeline}"
    );
    let auth = format!("Authorization: Bearer {token}");
    let body = r#"{"drone":1,"request":"resume","nonce":"by-day-1"}"#;
    let (code, answer) = common::http(&station, "POST", "/api/command", &[&auth], body);
    assert_eq!(code, 503, "a command by day: {answer}");
    assert!(answer.contains("GUARD is not flying"), "{answer}");
    let _ = first.kill(); // SIGKILL: kill -9
    let _ = first.wait();
    err1.push_str(&reader.join().unwrap_or_default());
    assert!(err1.contains("the night of"), "{err1}");
    assert!(
        err1.contains("is over: "),
        "night one ended docked:\n{err1}"
    );
    assert!(err1.contains("sleeping until"), "{err1}");
    // Started again by day: it picks up the next night and flies it.
    let second = common::run_for(&["run", &cfg_arg, "--nights", "1"], 200);
    let err2 = stderr(&second);
    assert!(second.status.success(), "{err2}");
    let mut logs: Vec<PathBuf> = std::fs::read_dir(&records)
        .expect("records")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
        .collect();
    logs.sort();
    assert_eq!(logs.len(), 2, "a log a night: {logs:?}\n{err2}");
    for log in &logs {
        let ev = events_in(log);
        let n = |name: &str| ev.iter().filter(|e| e["event"] == name).count();
        assert!(n("took_off") >= 1, "{}: {ev:#?}", log.display());
        assert!(n("docked") >= 1, "{}", log.display());
        assert_eq!(n("landed_away"), 0);
        assert!(
            ev.iter()
                .any(|e| e["event"] == "started" && e["found"]["state"] == "on_pad"),
            "{}",
            log.display()
        );
    }
    // The second night is the next date, not the first again.
    let names: Vec<String> = logs
        .iter()
        .map(|p| {
            p.file_stem()
                .expect("a name")
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert_ne!(names[0], names[1]);
    // Each night's record replays through the core to the same commands.
    for log in &logs {
        let rec = log.with_extension("mcap");
        let out = common::run_ok(&["replay", &rec.to_string_lossy()]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("calls replayed: the same"), "{text}");
    }
    let r = sim_report(&report);
    for t in r["touchdowns"].as_array().expect("touchdowns") {
        assert!(
            t["from_pad_m"].as_f64().is_some_and(|d| d < 1.5),
            "a landing off the pad: {r}"
        );
    }
}

/// `guard doctor` against the test vehicle started with `vehicle`'s
/// arguments, with `config_extra` in the config.
fn doctor(name: &str, vehicle: &[&str], config_extra: &str) -> Option<(bool, String)> {
    let py = python()?;
    let (port, dock_port) = (free_port(), free_tcp_port());
    let dir = common::tempdir(name);
    let dock_arg = dock_port.to_string();
    let mut args = vec!["--dock-port", &dock_arg, "--max-wall-s", "30"];
    args.extend_from_slice(vehicle);
    let _sim = sim(&py, port, &args);
    wait_for_dock(dock_port);
    let extra = config_extra.replace("DOCK", &format!("tcp:127.0.0.1:{dock_port}"));
    let cfg = config(&dir, &format!("udpin:127.0.0.1:{port}"), &extra);
    let out = common::run_for(&["doctor", &cfg.to_string_lossy()], 60);
    Some((
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &stderr(&out),
    ))
}

#[test]
fn the_doctor_passes_a_ready_drone_and_finds_each_planted_fault() {
    let Some((ok, text)) = doctor("doctor-ok", &[], "[dock]\nurl = \"DOCK\"\n") else {
        return;
    };
    assert!(ok, "{text}");
    for line in [
        "ok    link: PX4 on",
        "ok    COM_OBL_RC_ACT: 3",
        "ok    home: PX4's home is 0.0 m from the dock",
        "ok    dock: tcp:",
        "guard doctor: 0 fault(s)",
    ] {
        assert!(text.contains(line), "{line}:\n{text}");
    }
    // PX4 at its defaults for the failsafes, with a fence that terminates,
    // home 500 m off the dock, no dock controller, no camera where named.
    let Some((ok, text)) = doctor(
        "doctor-faults",
        &[
            "--home",
            "44.86,-92.81667167,250",
            "--param",
            "COM_OBL_RC_ACT=0",
            "--param",
            "COM_LOW_BAT_ACT=0",
            "--param",
            "GF_ACTION=4",
            "--param",
            "COM_OF_LOSS_T=10",
            "--param",
            "COM_DISARM_PRFLT=0",
        ],
        "[dock]\nurl = \"tcp:127.0.0.1:9\"\n\n[camera]\ndevice = \"/dev/no-such-camera\"\n",
    ) else {
        return;
    };
    assert!(!ok, "{text}");
    for fault in [
        "FAIL  COM_OBL_RC_ACT: 0",
        "FAIL  COM_LOW_BAT_ACT: 0",
        "FAIL  GF_ACTION: 4",
        "FAIL  COM_OF_LOSS_T: 10",
        "FAIL  COM_DISARM_PRFLT: 0",
        "FAIL  home: PX4's home is 51",
        "FAIL  dock: tcp:127.0.0.1:9",
        "FAIL  camera: /dev/no-such-camera does not exist",
    ] {
        assert!(text.contains(fault), "{fault}:\n{text}");
    }
    // A signing key PX4 does not sign with: nothing it says is taken.
    let Some(py) = python() else { return };
    let dir = common::tempdir("doctor-signing");
    let key = dir.join("mavlink.key");
    std::fs::write(&key, [7u8; 32]).expect("key");
    let port = free_port();
    let _sim = sim(&py, port, &["--max-wall-s", "30"]);
    std::thread::sleep(std::time::Duration::from_millis(700));
    let cfg = config(&dir, &format!("udpin:127.0.0.1:{port}"), "");
    let signed = std::fs::read_to_string(&cfg).expect("config").replace(
        "signing = false\nconnect_timeout_s = 20.0",
        &format!(
            "signing_key_file = \"{}\"\nconnect_timeout_s = 3.0",
            key.display()
        ),
    );
    std::fs::write(&cfg, signed).expect("write");
    let out = common::run_for(&["doctor", &cfg.to_string_lossy()], 60);
    let (ok, text) = (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &stderr(&out),
    );
    assert!(!ok, "{text}");
    assert!(text.contains("FAIL  link: no PX4 heartbeat"), "{text}");
    assert!(text.contains("frame(s) refused"), "{text}");
}
