//! The test FMUs that the `Fmu` block's catalog example names (`target/fmi/fmi2/MassSpringDamper.fmu`), built
//! with `python3 tests/fmi/build.py target/fmi` when missing, so the per-kind checks run on the `Fmu` block too.
//! Fails (never skips) without python3 and a C compiler, which exist wherever this crate links.

use std::path::Path;
use std::sync::Once;

/// Builds the FMUs under `root/target/fmi` unless the example's is there (into a fresh folder renamed into
/// place, so an interrupted build leaves nothing half-written behind).
pub fn ensure(root: &Path) {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let out = root.join("target/fmi");
        if out.join("fmi2/MassSpringDamper.fmu").is_file() {
            return;
        }
        let tmp = root.join(format!("target/fmi.building-{}", std::process::id()));
        let st = std::process::Command::new("python3")
            .arg(root.join("tests/fmi/build.py"))
            .arg(&tmp)
            .output()
            .unwrap_or_else(|e| panic!("cannot run `python3 tests/fmi/build.py` (python3 and cc build the test FMUs): {e}"));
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
