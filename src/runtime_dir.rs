//! A private runtime folder for Mesa's Vulkan driver when the environment
//! has none (a service, a container, `ssh host guard ...`).
//!
//! Mesa's device-select layer looks for a Wayland display as the Vulkan
//! loader starts and prints `error: XDG_RUNTIME_DIR is invalid or not set`
//! when the variable is missing. The message is harmless but reads as a
//! failure. The variable must be set before any thread starts and the
//! workspace forbids `unsafe` (which `std::env::set_var` needs), so `guard`
//! runs itself again, once, with the variable set to a folder only this
//! user can enter. It never touches a folder it did not make or that is not
//! the user's own and private, and it changes nothing when the variable is
//! already set.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;

/// The variable Mesa reads.
const VAR: &str = "XDG_RUNTIME_DIR";

/// For `guard render` and `guard fly --sim-camera` (the commands that start
/// the GPU) with
/// `XDG_RUNTIME_DIR` unset: runs this program again with it set to a
/// private folder (`$TMPDIR/guard-runtime-UID`) and never returns. Returns
/// for every other command, when the variable is set, or when no safe
/// folder can be had (the program then runs as it is, and Mesa may print
/// its message).
pub fn ensure() {
    let mut args = std::env::args_os().skip(1);
    let first = args.next();
    let renders = first.as_ref().is_some_and(|a| a == "render")
        || (first.is_some_and(|a| a == "fly")
            && args.any(|a| a.to_string_lossy().starts_with("--sim-camera")));
    if !renders || std::env::var_os(VAR).is_some() {
        return;
    }
    let (Some(dir), Ok(exe)) = (private_dir(), std::env::current_exe()) else {
        return;
    };
    let err = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env(VAR, &dir)
        .exec();
    // exec returns only on failure: carry on without the folder.
    eprintln!(
        "note: could not restart with {VAR}={}: {err}",
        dir.display()
    );
}

/// `$TMPDIR/guard-runtime-UID`, made with mode 0700 when missing; `None`
/// unless it is a real folder (not a link) owned by this user and closed to
/// everyone else.
fn private_dir() -> Option<PathBuf> {
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = std::env::temp_dir().join(format!("guard-runtime-{uid}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    let m = std::fs::symlink_metadata(&dir).ok()?;
    let private = m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0;
    private.then_some(dir)
}
