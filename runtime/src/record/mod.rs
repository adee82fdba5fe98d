//! What a run leaves behind: the CSV log of the probes ([`csv`]), the metrics ([`metrics`]) and
//! `summary.json` ([`summary`]).

pub mod csv;
pub mod lock;
pub mod metrics;
pub mod summary;

pub use csv::Recorder;
pub use metrics::Metrics;
pub use summary::Summary;

use std::fs::File;
use std::path::{Path, PathBuf};

/// The default output folder of a run, `runs/<name>`, with `name` made one plain path component: a diagram named
/// `"/etc/x"` or `"../../x"` still writes below `runs/` (separators and leading dots become `_`).
pub fn default_out_dir(name: &str) -> PathBuf {
    let mut safe: String = name
        .chars()
        .map(|c| {
            if c == '/' || c == '\\' || c.is_control() || c == ':' {
                '_'
            } else {
                c
            }
        })
        .collect();
    while safe.starts_with('.') {
        safe.replace_range(0..1, "_");
    }
    if safe.is_empty() {
        safe.push_str("unnamed");
    }
    PathBuf::from("runs").join(safe)
}

/// Creates `path` as a new file, never following a link planted there: whatever is at `path` (a file from an
/// earlier run, or a symlink to elsewhere) is removed first, the link itself and not its target, and the file is
/// created with `create_new`, which refuses to go through a link.
pub fn create_fresh(path: &Path) -> std::io::Result<File> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
}

/// Writes `text` to a fresh `path` (see [`create_fresh`]).
pub fn write_fresh(path: &Path, text: &[u8]) -> Result<(), String> {
    use std::io::Write;
    create_fresh(path)
        .and_then(|mut f| f.write_all(text))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_stay_inside_runs() {
        assert_eq!(default_out_dir("rlqr"), PathBuf::from("runs/rlqr"));
        assert_eq!(
            default_out_dir("/somewhere/x"),
            PathBuf::from("runs/_somewhere_x")
        );
        assert_eq!(default_out_dir("../../x"), PathBuf::from("runs/_._.._x"));
        assert_eq!(default_out_dir(".."), PathBuf::from("runs/_."));
        assert_eq!(default_out_dir(""), PathBuf::from("runs/unnamed"));
    }

    #[test]
    fn a_planted_symlink_is_replaced_not_followed() {
        let dir = std::env::temp_dir().join(format!("cg-fresh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("precious.txt");
        std::fs::write(&target, "keep me").unwrap();
        let link = dir.join("log.csv");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_fresh(&link, b"t,x\n").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
        assert_eq!(std::fs::read_to_string(&link).unwrap(), "t,x\n");
        assert!(!std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        std::fs::remove_dir_all(&dir).ok();
    }
}
