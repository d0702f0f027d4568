//! Finding and loading the ONNX Runtime shared library.
//!
//! GUARD never downloads it: it is the `libonnxruntime.so` of the PyPI wheel
//! `onnxruntime==1.31.1` that `scripts/setup.sh` installs into the project's
//! `.venv`. Looked for, in order: `ORT_DYLIB_PATH`, the project's Python
//! environments (beside the working folder and beside the executable), then
//! the system's library folders. `ort` panics when a load fails inside it,
//! so the file is found and checked here first. Never touches the network.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The wheel GUARD is tested with.
pub const WHEEL: &str = "onnxruntime==1.31.1";

/// The loaded library and the process's environment, kept alive for good.
static LOADED: OnceLock<Result<(PathBuf, ort::environment::Environment), String>> = OnceLock::new();

fn venv_libs(root: &Path, out: &mut Vec<PathBuf>) {
    for venv in [".venv", ".venv-train"] {
        let lib = root.join(venv).join("lib");
        let Ok(pys) = std::fs::read_dir(&lib) else {
            continue;
        };
        let mut pys: Vec<PathBuf> = pys.filter_map(|e| e.ok().map(|e| e.path())).collect();
        pys.sort();
        for py in pys {
            let capi = py.join("site-packages/onnxruntime/capi");
            let Ok(files) = std::fs::read_dir(&capi) else {
                continue;
            };
            let mut libs: Vec<PathBuf> = files
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("libonnxruntime.so"))
                })
                .collect();
            libs.sort();
            out.extend(libs);
        }
    }
}

/// Where ONNX Runtime might be, in the order tried.
pub fn candidates() -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        out.push(PathBuf::from(p));
        return out;
    }
    let mut roots = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        roots.extend(cwd.ancestors().take(4).map(Path::to_path_buf));
    }
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().skip(1).take(5).map(Path::to_path_buf));
    }
    for r in &roots {
        venv_libs(r, &mut out);
    }
    for dir in [
        "/usr/local/lib",
        "/usr/lib/x86_64-linux-gnu",
        "/usr/lib/aarch64-linux-gnu",
        "/usr/lib",
    ] {
        out.push(Path::new(dir).join("libonnxruntime.so"));
    }
    out
}

/// The library loaded, or why not.
pub fn ensure_loaded() -> Result<PathBuf, String> {
    load().map(|(p, _)| p.clone())
}

/// The process's ONNX Runtime environment (loading the library first).
pub fn environment() -> Result<&'static ort::environment::Environment, String> {
    load().map(|(_, e)| e)
}

/// Loads ONNX Runtime once per process; later calls return the first
/// outcome. The error names every place looked and how to install it.
fn load() -> Result<&'static (PathBuf, ort::environment::Environment), String> {
    LOADED
        .get_or_init(|| {
            let tried = candidates();
            let Some(path) = tried.iter().find(|p| p.is_file()).cloned() else {
                let from_env = std::env::var_os("ORT_DYLIB_PATH").is_some();
                return Err(format!(
                    "ONNX Runtime not found{}. Looked at: {}. Install it with `scripts/setup.sh` \
                     (puts the PyPI wheel {WHEEL} into .venv) or point ORT_DYLIB_PATH at libonnxruntime.so",
                    if from_env { " at ORT_DYLIB_PATH" } else { "" },
                    tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
                ));
            };
            let env = ort::init_from(&path).map_err(|e| format!("cannot load ONNX Runtime from {}: {e}", path.display()))?;
            let env = env
                .with_name("guard")
                .build()
                .map_err(|e| format!("cannot start ONNX Runtime from {}: {e}", path.display()))?;
            Ok((path, env))
        })
        .as_ref()
        .map_err(Clone::clone)
}
