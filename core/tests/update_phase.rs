//! The update phase runs only the blocks whose `update` does something (`Block::has_update`), in ascending block
//! index, and a block that declares `has_update() == false` is never asked to update.

use ctrlgraph_core::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use ctrlgraph_core::{params, BuildCtx, Overrides, ParamError, Registry, Shape};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

params! {
    /// Test block parameters.
    pub struct CParams {
        /// What `has_update` answers.
        stateful: bool,
    }
}

/// Counts the calls of `update` of all stateless (`stateful: false`) instances.
static STATELESS_UPDATES: AtomicUsize = AtomicUsize::new(0);
/// Counts the calls of `update` of all stateful instances.
static STATEFUL_UPDATES: AtomicUsize = AtomicUsize::new(0);

/// y = u + x, where x counts this block's updates (so a skipped update would change the numbers).
#[derive(Clone)]
struct C {
    stateful: bool,
    x: f64,
}

impl Block for C {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![PortSpec::input("u", Shape::SCALAR).optional()],
            outputs: vec![PortSpec::output("y", Shape::SCALAR)],
        }
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        y.set_scalar(0, u.scalar(0) + self.x);
    }
    fn update(&mut self, _: &Tick, _: &Inputs) {
        if self.stateful {
            STATEFUL_UPDATES.fetch_add(1, Ordering::Relaxed);
            self.x += 1.0;
        } else {
            STATELESS_UPDATES.fetch_add(1, Ordering::Relaxed);
        }
    }
    fn has_update(&self) -> bool {
        self.stateful
    }
    fn reset(&mut self) {
        self.x = 0.0;
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register::<CParams, C, _>(
        "C",
        "test",
        "test block",
        "stateful: true",
        |p, _: &BuildCtx| {
            Ok::<_, Vec<ParamError>>(C {
                stateful: p.stateful,
                x: 0.0,
            })
        },
    );
    r
}

#[test]
fn stateless_blocks_are_not_updated_and_the_update_list_ascends() {
    // Declared so that the output order (a chain against the declaration order) differs from the index order.
    let text = r#"Diagram(name: "upd", period: 0.01, blocks: {
        "a": C(stateful: false),
        "b": C(stateful: true),
        "c": C(stateful: false),
        "d": C(stateful: true),
        "e": C(stateful: true),
    }, wires: [
        ("e.y", "d.u"),
        ("d.y", "c.u"),
        ("c.y", "b.u"),
        ("b.y", "a.u"),
    ])"#;
    let reg = registry();
    let mut plan =
        ctrlgraph_core::load_plan_str(Path::new("upd.ron"), text, &reg, &Overrides::default(), 0)
            .unwrap_or_else(|d| panic!("plans: {d}"));
    assert_eq!(plan.update_blocks(), &[1, 3, 4]);
    assert!(plan.update_blocks().windows(2).all(|w| w[0] < w[1]));
    assert_ne!(
        plan.order(),
        &[0, 1, 2, 3, 4],
        "the output order is not the index order"
    );
    let ticks = 7;
    plan.run(ticks);
    assert_eq!(STATELESS_UPDATES.load(Ordering::Relaxed), 0);
    assert_eq!(STATEFUL_UPDATES.load(Ordering::Relaxed), 3 * ticks as usize);
    // The stateful blocks did update: each adds its count of updates before this tick (6) along the chain.
    plan.step();
    assert_eq!(plan.signal("a.y").unwrap(), &[3.0 * ticks as f64]);
}
