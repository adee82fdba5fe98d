//! Every block kind's `reset` restores the state it was built with: run from its catalog example, reset, run
//! again on the same inputs, and the outputs repeat bit for bit, both against the first run and against a clone
//! taken before it. This is what lets each block define its initial state once and have `new` and `reset` share it.

mod common;
mod fmus;

use common::{every_kind, run};

#[test]
fn reset_restores_the_initial_state_of_every_kind() {
    let kinds = every_kind();
    let mut checked = 0;
    for mut k in kinds {
        let mut fresh = k.block.clone();
        let first = run(&mut *k.block, &k.ins, &k.outs, true);
        k.block.reset();
        let again = run(&mut *k.block, &k.ins, &k.outs, true);
        assert!(
            first == again,
            "{}: a reset run differs from the first",
            k.kind
        );
        let cloned = run(&mut *fresh, &k.ins, &k.outs, true);
        assert!(first == cloned, "{}: a fresh clone differs", k.kind);
        checked += 1;
    }
    assert_eq!(checked, ctrlgraph_blocks::registry().kinds().count());
}
