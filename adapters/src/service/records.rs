//! The records folder within a disk budget: a night's flight record and
//! event log are named by the night's date, and before each night the
//! oldest files go first until the folder fits the budget. The files of
//! the night being flown are never removed. A record that cannot be
//! written (a full disk) is the service's to leave out; it never stops a
//! flight.

use std::path::{Path, PathBuf};

/// Why the folder could not be kept.
#[derive(Debug, thiserror::Error)]
pub enum RecordsError {
    /// The folder could not be read.
    #[error("records folder {path}: {reason}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// A file in the folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Kept {
    /// Its path.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
}

/// The folder's files, oldest first (by modification time, then name).
pub fn list(dir: &Path) -> Result<Vec<Kept>, RecordsError> {
    let bad = |e: std::io::Error| RecordsError::Folder {
        path: dir.to_path_buf(),
        reason: e.to_string(),
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(bad)? {
        let entry = entry.map_err(bad)?;
        let meta = match entry.metadata() {
            Ok(m) if m.is_file() => m,
            _ => continue,
        };
        let modified = meta.modified().unwrap_or(std::time::UNIX_EPOCH);
        files.push((modified, entry.path(), meta.len()));
    }
    files.sort();
    Ok(files
        .into_iter()
        .map(|(_, path, bytes)| Kept { path, bytes })
        .collect())
}

/// Removes the oldest files of `dir` until it holds at most
/// `budget_bytes`, never those in `keep`; the files removed.
pub fn rotate(dir: &Path, budget_bytes: u64, keep: &[&Path]) -> Result<Vec<Kept>, RecordsError> {
    let files = list(dir)?;
    let mut total: u64 = files.iter().map(|f| f.bytes).sum();
    let mut removed = Vec::new();
    for f in files {
        if total <= budget_bytes {
            break;
        }
        if keep.iter().any(|k| *k == f.path) {
            continue;
        }
        if std::fs::remove_file(&f.path).is_ok() {
            total -= f.bytes;
            removed.push(f);
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oldest_go_first_until_the_folder_fits_and_tonights_stay() {
        let dir = std::env::temp_dir().join(format!("guard-records-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let names = [
            "2026-06-01.mcap",
            "2026-06-02.mcap",
            "2026-06-03.mcap",
            "2026-06-04.mcap",
        ];
        for (i, n) in names.iter().enumerate() {
            std::fs::write(dir.join(n), vec![0u8; 1000]).expect("write");
            let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000 + i as u64);
            let f = std::fs::File::options()
                .write(true)
                .open(dir.join(n))
                .expect("open");
            f.set_modified(t).expect("mtime");
        }
        // Tonight's (the oldest by time, say a clock that jumped) is kept.
        let tonight = dir.join(names[0]);
        let removed = rotate(&dir, 2500, &[tonight.as_path()]).expect("rotate");
        let gone: Vec<_> = removed
            .iter()
            .map(|k| {
                k.path
                    .file_name()
                    .expect("a file name")
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        assert_eq!(gone, vec!["2026-06-02.mcap", "2026-06-03.mcap"]);
        let left: u64 = list(&dir).expect("list").iter().map(|k| k.bytes).sum();
        assert_eq!(left, 2000);
        assert!(rotate(&dir, 5000, &[]).expect("rotate").is_empty());
        assert!(matches!(
            rotate(&dir.join("missing"), 1, &[]),
            Err(RecordsError::Folder { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
