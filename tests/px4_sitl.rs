//! `guard fly` against the real PX4 autopilot (SITL, SIH physics), by hand:
//! one row of the fault matrix (GPS lost for 30 s a minute into the lap)
//! and one tag-guided landing, each judged by the scripts from PX4's own
//! ground-station link and the simulator's truth. About five minutes.
//!
//! CI cannot build PX4, so without `PX4_SITL_ROOTFS` (the rootfs folder of
//! a build by scripts/px4_sitl_build.sh) these skip, saying so. Nothing
//! else may use UDP 14540 or 14550 while they run.
//!
//!   PX4_SITL_ROOTFS=/path/to/build/px4_sitl_default/rootfs cargo test --release --test px4_sitl

mod common;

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
fn px4s_blind_landing_after_gps_loss_is_never_undone_and_a_tag_landing_lands() {
    let Some(root) = rootfs() else { return };
    let Some(py) = common::venv_python("pymavlink", "PX4_SITL_ROOTFS") else {
        return;
    };
    let dir = common::tempdir("px4-sitl");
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
