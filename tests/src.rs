//! Integration tests live in `tests/tests/`.

/// The test FMUs of `tests/fmi/` (tests/fmi/build.py) in `target/fmi`, where the diagrams of `graphs/fmi/` and the
/// `Fmu` block's catalog example name them: built when missing, into a fresh folder renamed into place (an
/// interrupted build leaves nothing half-written). Panics (a test fails, never skips) without python3 and a C
/// compiler, which exist wherever this crate links.
pub fn ensure_test_fmus() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let out = root.join("target/fmi");
        if out.join("fmi2/MassSpringDamper.fmu").is_file() {
            return;
        }
        let tmp = root.join(format!("target/fmi.building-{}", std::process::id()));
        let st = std::process::Command::new("python3")
            .arg(root.join("tests/fmi/build.py"))
            .arg(&tmp)
            .output()
            .unwrap_or_else(|e| {
                panic!("cannot run `python3 tests/fmi/build.py` (python3 and cc build the test FMUs): {e}")
            });
        assert!(
            st.status.success(),
            "`python3 tests/fmi/build.py` failed (it needs python3 and cc):\n{}{}",
            String::from_utf8_lossy(&st.stdout),
            String::from_utf8_lossy(&st.stderr)
        );
        if std::fs::rename(&tmp, &out).is_err() {
            // Another process put its build there first.
            let _ = std::fs::remove_dir_all(&tmp);
        }
    });
}
