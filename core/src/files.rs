//! Reading the files a diagram names (subsystems, models, scenarios) without trusting them: a path that names a
//! device (`/dev/zero`), a FIFO or a directory, or a file larger than the caller's limit, is an error instead of an
//! endless read that exhausts memory.

use std::io::{self, Read};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// Largest diagram or scenario file read (16 MiB): far beyond any hand-written diagram.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// Reads a regular file of at most `max` bytes.
pub fn read_bounded(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a regular file (a directory, device or pipe)",
        ));
    }
    // A file already larger than the limit is refused before a byte is read (a sparse 1 GB file would otherwise
    // be read whole).
    if meta.len() > max {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{} bytes, larger than the limit of {max} bytes", meta.len()),
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // `take` guards against a file that grows while it is read.
    std::fs::File::open(path)?
        .take(max + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than the limit of {max} bytes"),
        ));
    }
    Ok(bytes)
}

/// Reads a UTF-8 text file of at most [`MAX_TEXT_BYTES`]. Other bytes are an error that says where they start and
/// quotes none of the file (it may be a binary, or not the user's file at all).
pub fn read_text(path: &Path) -> io::Result<String> {
    let bytes = read_bounded(path, MAX_TEXT_BYTES)?;
    String::from_utf8(bytes).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (the bytes from offset {} are not valid UTF-8): a binary file, or not a RON file",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// One file a run read: its path as the diagram named it, the SHA-256 of its bytes, and why it was read (a
/// summary's `inputs`).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Input {
    /// The path, as resolved from the file that named it (relative paths stay relative to the working folder).
    pub path: String,
    /// SHA-256 of the bytes read, hex.
    pub sha256: String,
    /// What the file is to the run.
    #[serde(default)]
    pub role: Role,
}

/// Why a run read a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The diagram or one of its parts (`diagram_sha256` hashes their texts).
    #[default]
    Diagram,
    /// Read by a block while it was built: a model, a table, a diagram a design block linearised (its hash
    /// enters `diagram_sha256`).
    Block,
    /// The scenario of a simulated run or flight.
    Scenario,
    /// The adapter file of a real flight.
    Adapter,
    /// A `--changes` file of timed parameter changes.
    Changes,
}

impl Input {
    /// The fingerprint of `bytes` read from `path`, as a diagram file.
    pub fn of(path: &Path, bytes: &[u8]) -> Input {
        use sha2::{Digest, Sha256};
        Input {
            path: path.display().to_string(),
            sha256: format!("{:x}", Sha256::digest(bytes)),
            role: Role::Diagram,
        }
    }

    /// The same file in another role.
    pub fn as_role(mut self, role: Role) -> Input {
        self.role = role;
        self
    }
}

/// The files that blocks read while a plan is built (models, tables, the diagrams a design block linearises),
/// handed to each constructor in its [`crate::registry::BuildCtx`]: reading through it is what puts a file into the
/// run's fingerprint. Cloning shares the log (a constructor's clone of the context records into the same one).
#[derive(Clone, Debug, Default)]
pub struct InputLog(Arc<Mutex<Vec<Input>>>);

impl InputLog {
    /// Records `input`, read by a block, once (a file read twice, by two blocks, is one input).
    pub fn record(&self, input: Input) {
        let input = input.as_role(Role::Block);
        let mut v = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if !v.contains(&input) {
            v.push(input);
        }
    }
    /// [`read_bounded`], recorded.
    pub fn read_bounded(&self, path: &Path, max: u64) -> io::Result<Vec<u8>> {
        let bytes = read_bounded(path, max)?;
        self.record(Input::of(path, &bytes));
        Ok(bytes)
    }
    /// [`read_text`], recorded.
    pub fn read_text(&self, path: &Path) -> io::Result<String> {
        let text = read_text(path)?;
        self.record(Input::of(path, text.as_bytes()));
        Ok(text)
    }
    /// What was recorded, in reading order.
    pub fn inputs(&self) -> Vec<Input> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_input_log_fingerprints_each_file_once_in_reading_order() {
        let dir = std::env::temp_dir().join(format!("ctrlgraph-inputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
        std::fs::write(&a, "abc").unwrap();
        std::fs::write(&b, "t,x\n").unwrap();
        let log = InputLog::default();
        let shared = log.clone();
        assert_eq!(shared.read_text(&b).unwrap(), "t,x\n");
        log.read_bounded(&a, 10).unwrap();
        log.read_text(&b).unwrap();
        let got = log.inputs();
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0].path, b.display().to_string());
        // SHA-256("abc"), FIPS 180-2's first example.
        assert_eq!(
            got[1].sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn devices_and_oversized_files_are_refused() {
        if Path::new("/dev/zero").exists() {
            let e = read_bounded(Path::new("/dev/zero"), 1 << 20).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let dir = std::env::temp_dir().join(format!("ctrlgraph-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("big.txt");
        std::fs::write(&f, vec![b'x'; 100]).unwrap();
        assert_eq!(read_bounded(&f, 100).unwrap().len(), 100);
        let e = read_bounded(&f, 99).unwrap_err();
        assert!(e.to_string().contains("limit of 99 bytes"), "{e}");
        assert!(read_bounded(&dir, 100).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[cfg(test)]
mod size_tests {
    #[test]
    fn a_file_that_is_not_utf8_is_refused_saying_where() {
        let p = std::env::temp_dir().join(format!("cg-bin-{}", std::process::id()));
        // Valid up to byte 9, then a lone continuation byte.
        std::fs::write(&p, b"Diagram(\n\x80\xff rest").unwrap();
        let e = super::read_text(&p).unwrap_err().to_string();
        assert!(
            e.starts_with("not UTF-8 text (the bytes from offset 9 "),
            "{e}"
        );
        assert!(!e.contains("Diagram"), "{e}");
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn an_oversized_file_is_refused_by_its_size() {
        let p = std::env::temp_dir().join(format!("cg-big-{}", std::process::id()));
        let f = std::fs::File::create(&p).unwrap();
        // Sparse: 2 GiB long, nothing written. The message names the size: only the check before reading says it.
        f.set_len(2 << 30).unwrap();
        let e = super::read_bounded(&p, 1 << 30).unwrap_err();
        assert!(
            e.to_string()
                .contains("2147483648 bytes, larger than the limit of 1073741824 bytes"),
            "{e}"
        );
        std::fs::remove_file(&p).ok();
    }
}
