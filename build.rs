//! Build facts for `guard --version`: the commit the binary was built from
//! (with `-dirty` when the tree had changes) and the default patrol model's
//! card. Reads only this repository; a checkout without git says `unknown`.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).map_or_else(
        || "unknown".to_string(),
        |c| match git(&["status", "--porcelain", "--untracked-files=no"]) {
            Some(s) if !s.is_empty() => format!("{c}-dirty"),
            _ => c,
        },
    );
    println!("cargo:rustc-env=GUARD_COMMIT={commit}");
    let card = "fixtures/models/deer-yolov8n.json";
    let threshold = std::fs::read_to_string(card)
        .ok()
        .and_then(|t| {
            let at = t.find("\"threshold\"")?;
            let rest = t[at + 11..].trim_start().strip_prefix(':')?;
            let end = rest.find([',', '\n', '}'])?;
            Some(rest[..end].trim().to_string())
        })
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=GUARD_MODEL_THRESHOLD={threshold}");
    // Only paths that exist: a missing one would rerun this on every build.
    println!("cargo:rerun-if-changed=build.rs");
    for p in [".git/HEAD", ".git/index", card] {
        if std::path::Path::new(p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
}
