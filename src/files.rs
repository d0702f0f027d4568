//! Reading a farm map and writing output files, with errors that name the
//! file. The only file helpers of the command-line program; no parsing of
//! arguments and no decisions here.

use anyhow::{Context, Result};
use guard_core::farm::Farm;
use guard_core::farm::geojson::parse_farm;
use std::path::Path;

/// Reads and validates a farm map.
pub fn read_farm(path: &Path) -> Result<Farm> {
    read_farm_and_text(path).map(|(farm, _)| farm)
}

/// Reads and validates a farm map, and gives its text too (for a flight
/// record, which carries the map as it was read).
pub fn read_farm_and_text(path: &Path) -> Result<(Farm, String)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read farm map {}", path.display()))?;
    let farm =
        parse_farm(&text).with_context(|| format!("farm map {} is not valid", path.display()))?;
    Ok((farm, text))
}

/// Makes an output folder before any work is done, so that a run that
/// could not write its results stops at once, saying why (`flag` names
/// the option in the error).
pub fn prepare_out_dir(dir: &Path, flag: &str) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "{flag} {}: it is a file, not a folder; give a folder to write into",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{flag} {}: cannot create the folder", dir.display()))
}

/// Writes text to a file, creating its folder.
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create folder {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}
