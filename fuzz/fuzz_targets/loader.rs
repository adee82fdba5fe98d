//! Fuzz target `loader`: arbitrary bytes (as lossy UTF-8) through the whole loading pipeline — RON parse,
//! subsystem inlining and constant substitution (`flatten::load_str`), validation and planning (`plan::build`) —
//! then the diagnostics' plain rendering (which locates spans in the text) and, when the diagram plans, a few
//! ticks of the executor with no world bound. Any panic, abort, timeout or out-of-memory is a finding.
//! See docs/fuzzing.md.
#![no_main]

use ctrlgraph_core::flatten::{self, Overrides};
use ctrlgraph_core::{plan, Diagnostic};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fn check(diags: &[Diagnostic]) {
    assert!(!diags.is_empty(), "an error without any diagnostic");
    for d in diags {
        assert!(!d.code.as_str().is_empty() && !d.message.is_empty(), "empty diagnostic: {d:?}");
        let _ = d.to_string();
        let _ = d.line_col();
    }
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let path = Path::new("fuzz.ron");
    let flat = match flatten::load_str(path, &text, &Overrides::default()) {
        Ok(f) => f,
        Err(d) => return check(&d),
    };
    let mut plan = match plan::build(&flat, &ctrlgraph_blocks::registry(), 0) {
        Ok(p) => p,
        Err(d) => return check(&d),
    };
    for _ in 0..3 {
        plan.output_phase();
        let _ = plan.check_finite();
        plan.update_phase();
    }
});
