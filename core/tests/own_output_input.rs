//! An input wired from its own block's output (legal only without feedthrough) reads zeros during `output`, while
//! the block is writing that output, and the value the block wrote during `update`: the planner points the output
//! phase's view of such an input at the buffer's zero region (`Plan::in_slots_out`), and the update phase reads
//! the real slot.

use ctrlgraph_core::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use ctrlgraph_core::{load_plan_str, Overrides, ParamError, Registry, Shape};
use std::path::Path;

/// y = [x, x + 1, what `fb` read in `output`]; `update` sets x to twice `fb[1]` (its own y[1] this tick) plus
/// `u`. With `fb` wired from its own `y`, x follows x⁺ = 2(x + 1) + u only if `update` reads the real output.
#[derive(Clone, Default)]
struct Loop {
    x: f64,
    seen: [f64; 3],
}

impl Block for Loop {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![
                PortSpec::input("u", Shape::SCALAR),
                PortSpec::input("fb", Shape::vector(3)).no_feedthrough(),
            ],
            outputs: vec![PortSpec::output("y", Shape::vector(3))],
        }
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        // Reading a no-feedthrough input here is what the contract forbids; the test does it to see what the
        // executor hands out while `y` is being written.
        let fb = u.get(1);
        self.seen = [fb[0], fb[1], fb[2]];
        let out = y.get(0);
        out[0] = self.x;
        out[1] = self.x + 1.0;
        out[2] = self.seen.iter().map(|v| v.abs()).sum();
    }
    fn update(&mut self, _: &Tick, u: &Inputs) {
        self.x = 2.0 * u.get(1)[1] + u.scalar(0);
    }
    fn reset(&mut self) {
        *self = Loop::default();
    }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.register::<(), Loop, _>("Loop", "test", "test block", "", |(), _| {
        Ok::<_, Vec<ParamError>>(Loop::default())
    });
    // A constant source, so the diagram has a feedthrough input too.
    r.register::<(), One, _>("One", "test", "y = 1", "", |(), _| {
        Ok::<_, Vec<ParamError>>(One)
    });
    r
}

#[derive(Clone)]
struct One;

impl Block for One {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: vec![PortSpec::output("y", Shape::SCALAR)],
        }
    }
    fn output(&mut self, _: &Tick, _: &Inputs, y: &mut Outputs) {
        y.set_scalar(0, 1.0);
    }
    fn has_update(&self) -> bool {
        false
    }
}

#[test]
fn own_output_reads_zeros_in_output_and_the_output_in_update() {
    let text = r#"Diagram(name: "own", period: 0.01, blocks: {
        "one": One(),
        "l": Loop(),
    }, wires: [("one.y", "l.u"), ("l.y", "l.fb")])"#;
    let mut plan = match load_plan_str(
        Path::new("own.ron"),
        text,
        &registry(),
        &Overrides::default(),
        0,
    ) {
        Ok(p) => p,
        Err(d) => panic!("{}", d.render(false)),
    };
    // x⁺ = 2 (x + 1) + 1 from x = 0: 0, 3, 9, 21, 45.
    let mut x = 0.0;
    for tick in 0..5 {
        plan.output_phase();
        let y = plan.signal("l.y").unwrap().to_vec();
        assert_eq!(y[..2], [x, x + 1.0], "tick {tick}");
        // Everything `fb` showed during `output` was zero, although `y` held last tick's non-zero values.
        assert_eq!(y[2], 0.0, "tick {tick}: output read its own output region");
        plan.update_phase();
        x = 2.0 * (x + 1.0) + 1.0;
    }
    assert_eq!(x, 93.0);
}
