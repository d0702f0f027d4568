//! What every `guard` command shares: `--version` names the commit, the
//! default model and the features; a negative number after any flag reaches
//! that flag's own check; and no Mesa message when the environment has no
//! `XDG_RUNTIME_DIR`.

mod common;

use common::{fixture, run, tempdir};

#[test]
fn version_names_the_commit_the_model_and_the_features() {
    let out = run(&["--version"]);
    assert!(out.status.success());
    let v = String::from_utf8_lossy(&out.stdout);
    for needle in [
        concat!("guard ", env!("CARGO_PKG_VERSION")),
        "\ncommit ",
        "\nmodel fixtures/models/deer-yolov8n.onnx",
        "threshold 0.",
        "\nlive camera model fixtures/models/deer-low-yolov5nu.onnx",
        "\nfeatures ",
    ] {
        assert!(v.contains(needle), "'{needle}' not in: {v}");
    }
    assert!(
        !v.contains("commit unknown"),
        "built in a git checkout: {v}"
    );
}

#[test]
fn negative_numbers_reach_their_flags_check() {
    let farm = fixture("farms/guard-paper.geojson");
    let f = farm.to_str().expect("utf8");
    let model = fixture("models/deer-yolov8n.onnx");
    let m = model.to_str().expect("utf8");
    let img = fixture("render/day.png");
    let i = img.to_str().expect("utf8");
    let d = tempdir("negatives");
    let o = d.to_str().expect("utf8");
    for (args, needle) in [
        (
            vec!["detect", "--model", m, "--threshold", "-0.5", i],
            "--threshold -0.5: expected 0..=1",
        ),
        (
            vec!["eval", "--model", m, "--data", o, "--threshold", "-0.5"],
            "--threshold -0.5: expected 0..=1",
        ),
        (
            vec!["season", "--farm", f, "--out", o, "--seed", "-1"],
            "invalid value '-1' for '--seed <SEED>'",
        ),
        (vec!["plan", f, "--spacing-m", "-4"], "spacing_m = -4"),
    ] {
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: '{err}' lacks '{needle}'");
        assert!(!err.contains("unexpected argument"), "{args:?}: {err}");
    }
    // And a negative value that is valid is taken as one.
    let out = run(&[
        "plan",
        f,
        "--grid-angle-deg",
        "-15",
        "--grid-offset-m",
        "-3,-4",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn no_mesa_message_without_a_runtime_folder() {
    let d = tempdir("no-xdg");
    let png = d.join("v.png");
    let out = std::process::Command::new(common::guard_bin())
        .args(["render", "frame", "--farm"])
        .arg(fixture("farms/guard-paper.geojson"))
        .args([
            "--x", "100", "--y", "100", "--alt", "15", "--size", "64", "--out",
        ])
        .arg(&png)
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .expect("guard runs");
    if !common::rendered(&out) {
        return;
    }
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("XDG_RUNTIME_DIR"), "Mesa complained: {err}");
    assert!(png.is_file());
}
