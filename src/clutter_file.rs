//! The file that keeps the places learned as clutter from one flight to
//! the next (`guard fly --clutter-map FILE`; the service keeps one in its
//! records folder): read before a flight, written each time a place gets
//! a strike. A missing file is an empty map; a file that cannot be read is
//! said, set aside (`.bad`), and flown without, never a reason not to fly;
//! a write that fails is said and the flight goes on.

use guard_core::vision::ClutterMap;
use guard_core::vision::clutter_map::Place;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file's content.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClutterFile {
    /// Every place, with its strikes.
    places: Vec<Place>,
}

/// The places in `path`, `None` when there is none to read (said on
/// stderr when the file was there but bad, and moved aside).
pub fn read(path: &Path) -> Option<Vec<Place>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return None,
        Err(e) => {
            eprintln!(
                "clutter map {}: cannot be read ({e}); flying without it",
                path.display()
            );
            return None;
        }
    };
    match serde_json::from_str::<ClutterFile>(&text) {
        Ok(f) => Some(f.places),
        Err(e) => {
            let bad = aside(path);
            let moved = std::fs::rename(path, &bad).is_ok();
            eprintln!(
                "clutter map {}: not a clutter map ({e}); {}, flying without it",
                path.display(),
                if moved {
                    format!("set aside as {}", bad.display())
                } else {
                    "left where it is".to_string()
                }
            );
            None
        }
    }
}

fn aside(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".bad");
    PathBuf::from(p)
}

/// Writes `map` to `path` whole (a new file moved into place, so that a
/// crash mid-write leaves the last one).
pub fn write(path: &Path, map: &ClutterMap) -> std::io::Result<()> {
    let f = ClutterFile {
        places: map.places().to_vec(),
    };
    let text = serde_json::to_string_pretty(&f).map_err(std::io::Error::other)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".new");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text + "\n")?;
    std::fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;
    use guard_core::time::Timestamp;
    use guard_core::vision::ClutterMapConfig;

    #[test]
    fn a_map_written_reads_back_and_a_bad_file_is_set_aside() {
        let dir = std::env::temp_dir().join(format!("guard-clutter-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("clutter-map.json");
        assert!(read(&path).is_none(), "no file: no map");
        let mut m = ClutterMap::new(ClutterMapConfig::default());
        m.strike(DVec2::new(3.0, 4.0), Timestamp(7));
        m.strike(DVec2::new(3.5, 4.0), Timestamp(9));
        write(&path, &m).expect("written");
        let places = read(&path).expect("read back");
        assert_eq!(places, m.places());

        std::fs::write(&path, "{\"places\": 3}").expect("write");
        assert!(read(&path).is_none());
        assert!(!path.exists() && aside(&path).exists(), "set aside");
        std::fs::remove_dir_all(&dir).expect("clean");
    }
}
