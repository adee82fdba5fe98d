//! What a run leaves behind: the CSV log of the probes ([`csv`]), the MCAP log ([`mcap`](self::mcap)), the
//! metrics ([`metrics`]) and `summary.json` ([`summary`]).
//!
//! Also the one way output files are written, by runs and by the campaign layer alike ([`create_fresh`],
//! [`write_fresh`], [`write_fresh_via`], [`create_dir_real`]): an output folder may hold a symlink planted where a
//! file goes (`results.csv -> ~/.bashrc`), and writing through it would overwrite its target. Every writer here
//! replaces the link with a regular file instead and leaves the target alone.

pub mod csv;
pub mod live;
pub mod lock;
pub mod mcap;
pub mod metrics;
pub mod summary;

pub use self::mcap::{DiagramSource, McapRecorder};
pub use csv::Recorder;
pub use metrics::Metrics;
pub use summary::Summary;

use std::fs::File;

/// Which logs a run or a flight writes (`--record csv|mcap|both`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Formats {
    /// `log.csv`.
    pub csv: bool,
    /// `log.mcap`.
    pub mcap: bool,
}

impl Formats {
    /// `log.csv` only, the default.
    pub const CSV: Formats = Formats {
        csv: true,
        mcap: false,
    };
}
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

/// Has `write` write a file at a path of its choosing, then moves that file onto `path`: for writers that insist on
/// opening the file by name themselves (plotters' PNG encoder), which [`create_fresh`] cannot hand a `File` to.
///
/// The file is written in a new directory beside `path` that only this user can enter (created with `create_dir`,
/// which never goes through a link), and renamed onto `path`: a rename replaces a link at `path` itself, never its
/// target. Readers see the old file or the whole new one, never half of it. Errors of `write` come back unchanged;
/// file-system errors as "cannot write PATH: …".
pub fn write_fresh_via(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let fail = |e: std::io::Error| format!("cannot write {}: {e}", path.display());
    let name = path.file_name().ok_or_else(|| {
        format!(
            "cannot write {}: the path does not name a file",
            path.display()
        )
    })?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let staging = private_dir_beside(parent, name).map_err(fail)?;
    let staged = staging.join(name);
    let result = write(&staged).and_then(|()| std::fs::rename(&staged, path).map_err(fail));
    // Whatever happened, the staging directory goes (a failed `write` may have left part of a file in it).
    let _ = std::fs::remove_dir_all(&staging);
    result
}

/// A new, empty directory `PARENT/.NAME.tmp-PID-K` (mode 0700 on Unix): a name already taken, by a leftover or a
/// planted link, is skipped, never entered.
fn private_dir_beside(parent: &Path, name: &std::ffi::OsStr) -> std::io::Result<PathBuf> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut builder = std::fs::DirBuilder::new();
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    let mut last = None;
    for _ in 0..64 {
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        let mut dir_name = std::ffi::OsString::from(".");
        dir_name.push(name);
        dir_name.push(format!(".tmp-{}-{k}", std::process::id()));
        let dir = parent.join(dir_name);
        match builder.create(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.expect("64 tries"))
}

/// Creates the directory `dir` (and its parents) for output files to go in, as a real directory: a symlink planted
/// at `dir` itself is removed first, so that the files written below it stay in the output folder rather than
/// landing wherever the link points. (Only the last component is checked: the folder a user names with `--out` may
/// well be a link on purpose, and so may its parents; use this for the subfolders a command makes itself.)
pub fn create_dir_real(dir: &Path) -> Result<(), String> {
    let fail = |e: std::io::Error| format!("cannot create {}: {e}", dir.display());
    if std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        std::fs::remove_file(dir).map_err(fail)?;
    }
    std::fs::create_dir_all(dir).map_err(fail)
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

    #[test]
    fn a_file_written_by_name_replaces_a_planted_symlink() {
        let dir = std::env::temp_dir().join(format!("cg-fresh-via-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("precious.txt");
        std::fs::write(&target, "keep me").unwrap();
        let link = dir.join("fig.png");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_fresh_via(&link, |p| {
            std::fs::write(p, "png").map_err(|e| e.to_string())
        })
        .unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
        assert_eq!(std::fs::read_to_string(&link).unwrap(), "png");
        assert!(!std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        // A failed writer leaves neither the file nor its staging directory behind, and its error is passed on.
        let other = dir.join("other.png");
        let err = write_fresh_via(&other, |p| {
            std::fs::write(p, "half").unwrap();
            Err("drawing failed".to_string())
        })
        .unwrap_err();
        assert_eq!(err, "drawing failed");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_planted_directory_link_is_replaced_by_a_real_directory() {
        let dir = std::env::temp_dir().join(format!("cg-real-dir-{}", std::process::id()));
        let elsewhere = dir.join("elsewhere");
        std::fs::create_dir_all(&elsewhere).unwrap();
        let link = dir.join("figures");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&elsewhere, &link).unwrap();
        create_dir_real(&link).unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().is_dir());
        assert!(elsewhere.is_dir());
        create_dir_real(&link).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }
}
