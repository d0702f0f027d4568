//! `guard fly` against the real PX4 autopilot (SITL, SIH physics), by hand:
//! one row of the fault matrix (GPS lost for 30 s a minute into the lap)
//! and one tag-guided landing (within 10 cm of the pad in 30 s), each
//! judged by the scripts from PX4's own ground-station link and the
//! simulator's truth. About five minutes. The landing does not pass yet
//! (docs/landing.md says why); the matrix row does.
//!
//! CI cannot build PX4, so without `PX4_SITL_ROOTFS` (the rootfs folder of
//! a build by scripts/px4_sitl_build.sh) these skip, saying so. Nothing
//! else may use UDP 14540 or 14550 while they run.
//!
//!   PX4_SITL_ROOTFS=/path/to/build/px4_sitl_default/rootfs cargo test --release --test px4_sitl

mod common;

/// One PX4 at a time: its ports are fixed (tests run in parallel threads).
static ONE_PX4: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn rootfs() -> Option<String> {
    match std::env::var("PX4_SITL_ROOTFS") {
        Ok(r) if std::path::Path::new(&r).is_dir() => Some(r),
        _ => {
            eprintln!(
                "skipped: PX4_SITL_ROOTFS is not set (scripts/px4_sitl_build.sh builds PX4 SITL)"
            );
            None
        }
    }
}

fn script(py: &std::path::Path, args: &[&str]) -> (bool, String) {
    let out = std::process::Command::new(py)
        .args(args)
        .output()
        .expect("the script runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn px4s_blind_landing_after_gps_loss_is_never_undone() {
    let Some(root) = rootfs() else { return };
    let _px4 = ONE_PX4.lock().unwrap_or_else(|e| e.into_inner());
    let Some(py) = common::venv_python("pymavlink", "PX4_SITL_ROOTFS") else {
        return;
    };
    let dir = common::tempdir("px4-sitl-gps");
    let guard = env!("CARGO_BIN_EXE_guard");
    let matrix = common::fixture("../scripts/px4_fault_matrix.py");
    let out = dir.join("matrix");
    let (ok, text) = script(
        &py,
        &[
            matrix.to_str().expect("utf8"),
            "--rootfs",
            &root,
            "--guard",
            guard,
            "--rows",
            "gps_loss",
            "--out",
            out.to_str().expect("utf8"),
        ],
    );
    assert!(ok, "{text}");
    assert!(text.contains("position_loss: yield"), "{text}");
}

#[test]
fn a_tag_guided_landing_touches_down_within_10_cm() {
    let Some(root) = rootfs() else { return };
    let _px4 = ONE_PX4.lock().unwrap_or_else(|e| e.into_inner());
    let Some(py) = common::venv_python("pymavlink", "PX4_SITL_ROOTFS") else {
        return;
    };
    let dir = common::tempdir("px4-sitl-landing");
    let guard = env!("CARGO_BIN_EXE_guard");
    let landing = common::fixture("../scripts/px4_landing.py");
    let out = dir.join("landing");
    let (ok, text) = script(
        &py,
        &[
            landing.to_str().expect("utf8"),
            "--rootfs",
            &root,
            "--guard",
            guard,
            "--runs",
            "1",
            "--short-tour",
            "--sim-camera",
            "night",
            "--out",
            out.to_str().expect("utf8"),
        ],
    );
    assert!(ok, "{text}");
}
