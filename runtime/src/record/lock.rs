//! One writer per output folder: a run, a replay or a flight holds an exclusive lock on `DIR/.ctrlgraph.lock`
//! (an OS file lock, released when the process ends, also by a crash or kill -9) for as long as it writes there.
//! A second run with the same `--out` fails at once, naming the process that holds the folder, instead of tearing
//! the first one's log.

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
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| format!("cannot open {}: {e}", path.display()))?;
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
}
