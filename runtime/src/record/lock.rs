//! One writer per output folder: a run, a replay or a flight holds an exclusive lock on `DIR/.ctrlgraph.lock`
//! (an OS file lock, released when the process ends, also by a crash or kill -9) for as long as it writes there.
//! A second run with the same `--out` fails at once, naming the process that holds the folder, instead of tearing
//! the first one's log.
//!
//! The lock file is opened without following a link (`O_NOFOLLOW`) and only used when it is a plain file with one
//! name: a symlink or hard link planted at `DIR/.ctrlgraph.lock` (to `~/.bashrc`, say) is refused, naming the path,
//! and its target is never truncated. The check is on the opened file itself, so nothing can swap the path between
//! the check and the write.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The held lock; dropping it releases the folder.
#[derive(Debug)]
pub struct OutLock {
    _file: File,
}

/// Creates `dir` if needed and takes its lock, or says who holds it.
pub fn lock_out_dir(dir: &Path) -> Result<OutLock, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let path = dir.join(".ctrlgraph.lock");
    let mut options = OpenOptions::new();
    options.read(true).write(true).create(true).truncate(false);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Neither follow a link at the last component nor block on a FIFO planted there.
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    let not_plain = |what: &str| {
        format!(
            "error: {} is {what}, not ctrlgraph's lock file: it is not followed or overwritten (a link planted there \
             would make a run overwrite its target)\n  hint: remove it (`rm {}`, the link only) and run again, or \
             give this run another `--out DIR`",
            path.display(),
            path.display()
        )
    };
    let mut file = match options.open(&path) {
        Ok(f) => f,
        // ELOOP: the last component is a symbolic link.
        #[cfg(unix)]
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
            return Err(not_plain("a symbolic link"))
        }
        Err(e) => return Err(format!("cannot open {}: {e}", path.display())),
    };
    let meta = file
        .metadata()
        .map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(not_plain("not a regular file"));
    }
    #[cfg(unix)]
    if std::os::unix::fs::MetadataExt::nlink(&meta) > 1 {
        return Err(not_plain("a file with another name (a hard link)"));
    }
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            return Err(format!(
                "error: {} is in use by another ctrlgraph process ({}): two runs writing one folder would corrupt each other's log\n  hint: give this run its own `--out DIR`, or wait for the other one to finish",
                dir.display(),
                if holder.is_empty() { "pid unknown".to_string() } else { holder.to_string() }
            ));
        }
        Err(TryLockError::Error(e)) => {
            return Err(format!("cannot lock {}: {e}", path.display()));
        }
    }
    // Who holds it, for the message above (best effort: the lock itself is what protects the folder).
    let _ = file.set_len(0);
    let _ = file.seek(SeekFrom::Start(0));
    let _ = write!(file, "pid {}", std::process::id());
    let _ = file.flush();
    Ok(OutLock { _file: file })
}

#[cfg(test)]
mod tests {
    use super::lock_out_dir;

    #[test]
    fn a_second_lock_on_one_folder_fails_naming_the_holder() {
        let dir = std::env::temp_dir().join(format!("cg-lock-{}", std::process::id()));
        let first = lock_out_dir(&dir).unwrap();
        let err = lock_out_dir(&dir).unwrap_err();
        assert!(
            err.contains("is in use by another ctrlgraph process"),
            "{err}"
        );
        assert!(
            err.contains(&format!("pid {}", std::process::id())),
            "{err}"
        );
        drop(first);
        let again = lock_out_dir(&dir);
        assert!(again.is_ok(), "released on drop: {again:?}");
        drop(again);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[cfg(unix)]
    #[test]
    fn a_link_planted_as_the_lock_file_is_refused_and_its_target_kept() {
        let dir = std::env::temp_dir().join(format!("cg-lock-link-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let precious = dir.join("precious.txt");
        std::fs::write(&precious, "keep me").unwrap();
        let out = dir.join("out");
        std::fs::create_dir_all(&out).unwrap();
        std::os::unix::fs::symlink(&precious, out.join(".ctrlgraph.lock")).unwrap();
        let err = lock_out_dir(&out).unwrap_err();
        assert!(err.contains("is a symbolic link"), "{err}");
        assert!(err.contains(".ctrlgraph.lock"), "names the path: {err}");
        std::fs::remove_file(out.join(".ctrlgraph.lock")).unwrap();
        std::fs::hard_link(&precious, out.join(".ctrlgraph.lock")).unwrap();
        let err = lock_out_dir(&out).unwrap_err();
        assert!(err.contains("hard link"), "{err}");
        assert_eq!(std::fs::read_to_string(&precious).unwrap(), "keep me");
        std::fs::remove_dir_all(&dir).ok();
    }
}
