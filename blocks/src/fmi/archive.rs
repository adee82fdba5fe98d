//! Unpacking an `.fmu` (a zip archive) into a private temporary folder: entries whose names would land outside
//! it (`../x`, `/etc/x`: "zip slip") are refused, and so are archives with more than [`MAX_ENTRIES`] entries or
//! more than [`MAX_UNPACKED`] bytes once inflated (counted while inflating, not taken from the headers). The
//! folder is removed when the [`Unpacked`] value is dropped.

use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Most entries an FMU may hold.
pub const MAX_ENTRIES: usize = 10_000;

/// Most bytes an FMU may unpack to (1 GiB).
pub const MAX_UNPACKED: u64 = 1 << 30;

/// A folder holding an unpacked FMU; removed on drop.
#[derive(Debug)]
pub struct Unpacked {
    dir: PathBuf,
}

impl Unpacked {
    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for Unpacked {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A fresh folder only this user can read (mode 0700), under the system's temporary folder.
fn private_dir() -> std::io::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt;
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let base = std::env::temp_dir();
    let mut last = None;
    for _ in 0..16 {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = base.join(format!("ctrlgraph-fmu-{}-{n}-{nanos}", std::process::id()));
        match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other("no temporary folder")))
}

/// Unpacks `bytes` (the content of the FMU file `name`, for messages). Every error names the file and the cause.
pub fn unpack(name: &Path, bytes: &[u8]) -> Result<Unpacked, String> {
    let f = name.display();
    let mut zip = zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| {
        format!("{f} is not an FMU: it is not a zip archive ({e}); an FMU is a .zip holding modelDescription.xml and binaries/")
    })?;
    if zip.len() > MAX_ENTRIES {
        return Err(format!(
            "{f}: the archive has {} entries, more than the {MAX_ENTRIES} an FMU may hold",
            zip.len()
        ));
    }
    let dir = private_dir()
        .map_err(|e| format!("{f}: cannot create a temporary folder to unpack it: {e}"))?;
    let out = Unpacked { dir };
    let mut total = 0u64;
    let mut buf = vec![0u8; 64 * 1024];
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| format!("{f}: cannot read entry {i} of the archive: {e}"))?;
        let raw = entry.name().to_string();
        let Some(rel) = entry.enclosed_name().map(Path::to_path_buf) else {
            return Err(format!(
                "{f}: the archive entry `{raw}` would be written outside the folder the FMU is unpacked into \
                 (an absolute path or `..`: a \"zip slip\"); refusing to unpack it"
            ));
        };
        let path = out.dir.join(&rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&path)
                .map_err(|e| format!("{f}: cannot unpack `{raw}`: {e}"))?;
            continue;
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| format!("{f}: cannot unpack `{raw}`: {e}"))?;
        }
        let mut file =
            std::fs::File::create(&path).map_err(|e| format!("{f}: cannot unpack `{raw}`: {e}"))?;
        loop {
            let n = entry
                .read(&mut buf)
                .map_err(|e| format!("{f}: cannot inflate `{raw}`: {e}"))?;
            if n == 0 {
                break;
            }
            total += n as u64;
            if total > MAX_UNPACKED {
                return Err(format!(
                    "{f}: the archive inflates to more than {MAX_UNPACKED} bytes (a zip bomb?); refusing to unpack it"
                ));
            }
            file.write_all(&buf[..n])
                .map_err(|e| format!("{f}: cannot unpack `{raw}`: {e}"))?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zip_of(entries: &[(&str, &[u8])]) -> Vec<u8> {
        let mut w = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let opts =
            zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, data) in entries {
            w.start_file(*name, opts).unwrap();
            w.write_all(data).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn unpacks_into_a_private_folder_removed_on_drop() {
        let z = zip_of(&[
            ("modelDescription.xml", b"<x/>"),
            ("binaries/linux64/a.so", b"elf"),
        ]);
        let u = unpack(Path::new("a.fmu"), &z).unwrap();
        let dir = u.dir().to_path_buf();
        assert_eq!(
            std::fs::read(dir.join("modelDescription.xml")).unwrap(),
            b"<x/>"
        );
        assert_eq!(
            std::fs::read(dir.join("binaries/linux64/a.so")).unwrap(),
            b"elf"
        );
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(
            std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777,
            0o700
        );
        drop(u);
        assert!(!dir.exists());
    }

    #[test]
    fn refuses_zip_slip_and_non_zips() {
        for name in ["../evil.txt", "/tmp/evil.txt", "a/../../evil.txt"] {
            let z = zip_of(&[("modelDescription.xml", b"<x/>"), (name, b"x")]);
            let e = unpack(Path::new("bad.fmu"), &z).unwrap_err();
            assert!(
                e.contains("bad.fmu") && e.contains("zip slip") && e.contains(name),
                "{e}"
            );
        }
        let many: Vec<(String, Vec<u8>)> = (0..=MAX_ENTRIES)
            .map(|i| (format!("f{i}"), vec![]))
            .collect();
        let refs: Vec<(&str, &[u8])> = many
            .iter()
            .map(|(n, d)| (n.as_str(), d.as_slice()))
            .collect();
        let e = unpack(Path::new("many.fmu"), &zip_of(&refs)).unwrap_err();
        assert!(e.contains("many.fmu") && e.contains("10001 entries"), "{e}");
        let e = unpack(Path::new("text.fmu"), b"hello, not a zip").unwrap_err();
        assert!(
            e.contains("text.fmu") && e.contains("not a zip archive"),
            "{e}"
        );
    }
}
