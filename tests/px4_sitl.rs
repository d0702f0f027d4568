//! `guard fly` against the real PX4 autopilot (SITL, SIH physics), by hand:
//! one row of the fault matrix (GPS lost for 30 s a minute into the lap)
//! and one tag-guided landing (within 10 cm of the pad in 30 s), each
//! judged by the scripts from PX4's own ground-station link and the
//! simulator's truth. About five minutes. The landing does not pass yet
//! (docs/landing.md says why); the matrix row does.
//!
//! CI cannot build PX4, so without `PX4_SITL_ROOTFS` (the rootfs folder of
//! a build by scripts/px4/px4_sitl_build.sh) these skip, saying so. Nothing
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
                "skipped: PX4_SITL_ROOTFS is not set (scripts/px4/px4_sitl_build.sh builds PX4 SITL)"
            );
            None
        }
    }
}

/// Runs one of the SITL scripts against PX4 (one at a time) with the
/// `guard` under test, writing under a scratch folder; `None` when it
/// skips. Its exit status and its output.
fn sitl_script(script: &str, name: &str, args: &[&str]) -> Option<(bool, String)> {
    let root = rootfs()?;
    let _px4 = ONE_PX4.lock().unwrap_or_else(|e| e.into_inner());
    let py = common::venv_python("pymavlink", "PX4_SITL_ROOTFS")?;
    let out_dir = common::tempdir(name);
    let path = common::fixture(&format!("../scripts/px4/{script}"));
    let mut all = vec![
        path.to_str().expect("utf8"),
        "--rootfs",
        &root,
        "--guard",
        env!("CARGO_BIN_EXE_guard"),
        "--out",
        out_dir.to_str().expect("utf8"),
    ];
    all.extend_from_slice(args);
    let out = std::process::Command::new(py)
        .args(&all)
        .output()
        .expect("the script runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    Some((out.status.success(), text))
}

#[test]
fn px4s_blind_landing_after_gps_loss_is_never_undone() {
    let Some((ok, text)) = sitl_script(
        "px4_fault_matrix.py",
        "px4-sitl-gps",
        &["--rows", "gps_loss"],
    ) else {
        return;
    };
    assert!(ok, "{text}");
    assert!(text.contains("position_loss: yield"), "{text}");
}

#[test]
fn a_tag_guided_landing_touches_down_within_10_cm() {
    let args = ["--runs", "1", "--short-tour", "--sim-camera", "night"];
    let Some((ok, text)) = sitl_script("px4_landing.py", "px4-sitl-landing", &args) else {
        return;
    };
    assert!(ok, "{text}");
}
