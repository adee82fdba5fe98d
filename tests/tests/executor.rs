//! The executor against hand-computed sequences: unit delay, a discrete state-space system inside a feedback loop,
//! multi-rate blocks with held outputs, and wire element selection.

use ctrlgraph_core::{load_plan_str, Overrides, Plan};
use std::path::Path;

fn plan(text: &str) -> Plan {
    let reg = ctrlgraph_blocks::registry();
    match load_plan_str(Path::new("mem.ron"), text, &reg, &Overrides::default(), 0) {
        Ok(p) => p,
        Err(d) => panic!("{}", d.render(false)),
    }
}

fn trace(p: &mut Plan, signal: &str, n: usize) -> Vec<f64> {
    let slot = p.probe_slot(signal).unwrap();
    let mut v = vec![];
    for _ in 0..n {
        p.output_phase();
        v.push(p.read(slot)[0]);
        p.update_phase();
    }
    v
}

#[test]
fn unit_delay_shifts_by_one_tick() {
    let mut p = plan(
        r#"Diagram(name: "d", period: 0.5, blocks: {
            "c": Clock(), "z": UnitDelay(initial: [7.0]) },
            wires: [("c.t", "z.u")])"#,
    );
    assert_eq!(trace(&mut p, "z.y", 5), vec![7.0, 0.0, 0.5, 1.0, 1.5]);
    p.reset();
    assert_eq!(
        trace(&mut p, "z.y", 2),
        vec![7.0, 0.0],
        "reset restores the initial state"
    );
}

#[test]
fn accumulator_loop_through_a_delay() {
    // y_k = y_{k-1} + 1 through a feedback loop: Sum has feedthrough, the delay breaks the loop.
    let mut p = plan(
        r#"Diagram(name: "d", period: 0.01, blocks: {
            "one": Constant(value: 1.0), "s": Sum(signs: "++"), "z": UnitDelay(initial: [0.0]) },
            wires: [("one.y", "s.in0"), ("z.y", "s.in1"), ("s.y", "z.u")])"#,
    );
    assert_eq!(trace(&mut p, "s.y", 6), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
}

#[test]
fn discrete_state_space_in_closed_loop_matches_hand_recursion() {
    // Plant x⁺ = A x + B u, y = C x (D = 0) under u = r − K y, r = 1.
    let mut p = plan(
        r#"Diagram(name: "d", period: 0.1, blocks: {
            "r": Constant(value: 1.0),
            "e": Sum(signs: "+-"),
            "k": Gain(k: 0.5),
            "g": DiscreteStateSpace(a: [[0.9, 0.1], [0.0, 0.8]], b: [[0.0], [1.0]], c: [[1.0, 0.0]], x0: [0.2, -0.1]) },
            wires: [("r.y", "e.in0"), ("g.y", "e.in1"), ("e.y", "k.u"), ("k.y", "g.u")])"#,
    );
    let got = trace(&mut p, "g.y", 30);
    let (mut x1, mut x2) = (0.2f64, -0.1f64);
    for (k, g) in got.iter().enumerate() {
        let y = x1;
        assert!((g - y).abs() < 1e-15, "tick {k}: {g} vs {y}");
        let u = 0.5 * (1.0 - y);
        let n1 = 0.9 * x1 + 0.1 * x2;
        let n2 = 0.8 * x2 + u;
        x1 = n1;
        x2 = n2;
    }
}

#[test]
fn multi_rate_blocks_hold_their_outputs() {
    // The clock runs every tick; a gain with `every: 3` samples it on ticks 0, 3, 6… and holds in between; a delay
    // with `every: 2` advances on even ticks only, so its period is 2 base ticks.
    let mut p = plan(
        r#"Diagram(name: "d", period: 0.1, blocks: {
            "c": Clock(),
            "slow": Gain(k: 10.0, every: 3),
            "z": UnitDelay(initial: [-1.0], every: 2) },
            wires: [("c.t", "slow.u"), ("c.t", "z.u")])"#,
    );
    let slow = trace(&mut p, "slow.y", 8);
    let expect = [0.0, 0.0, 0.0, 3.0, 3.0, 3.0, 6.0, 6.0];
    for (a, b) in slow.iter().zip(expect) {
        assert!((a - b).abs() < 1e-12, "{slow:?}");
    }
    p.reset();
    let z = trace(&mut p, "z.y", 7);
    let expect = [-1.0, -1.0, 0.0, 0.0, 0.2, 0.2, 0.4];
    for (a, b) in z.iter().zip(expect) {
        assert!((a - b).abs() < 1e-12, "{z:?}");
    }
}

#[test]
fn element_selection_reads_a_slice_of_the_producer() {
    let mut p = plan(
        r#"Diagram(name: "d", period: 0.1, blocks: {
            "v": Constant(value: [1.0, 2.0, 3.0, 4.0]),
            "a": Gain(k: 2.0), "b": Gain(k: [[1.0, 1.0]]) },
            wires: [("v.y[2]", "a.u"), ("v.y[0..2]", "b.u")])"#,
    );
    p.output_phase();
    assert_eq!(p.signal("a.y").unwrap(), &[6.0]);
    assert_eq!(p.signal("b.y").unwrap(), &[3.0]);
    assert_eq!(p.signal("v.y[1..3]").unwrap(), &[2.0, 3.0]);
}

ctrlgraph_core::params! {
    /// Parameters of the test block `FailsAt`.
    pub struct FailsAtParams {
        /// First tick whose output is NaN.
        at: u64 = 3,
        /// Whether the block says why (`Block::error`).
        says: bool = true,
    }
}

/// Outputs t until tick `at`, then NaN; with `says`, explains why through `Block::error`.
#[derive(Clone)]
struct FailsAt {
    p: FailsAtParams,
    failed: bool,
}

impl ctrlgraph_core::Block for FailsAt {
    fn spec(&self) -> ctrlgraph_core::BlockSpec {
        ctrlgraph_core::BlockSpec {
            inputs: vec![],
            outputs: vec![ctrlgraph_core::PortSpec::output(
                "y",
                ctrlgraph_core::Shape::SCALAR,
            )],
        }
    }
    fn output(
        &mut self,
        tick: &ctrlgraph_core::Tick,
        _: &ctrlgraph_core::Inputs,
        y: &mut ctrlgraph_core::Outputs,
    ) {
        self.failed |= tick.index >= self.p.at;
        y.set_scalar(0, if self.failed { f64::NAN } else { tick.t });
    }
    fn has_update(&self) -> bool {
        false
    }
    fn error(&self) -> Option<String> {
        (self.failed && self.p.says).then(|| "the library said no".to_string())
    }
}

/// The error channel of `Block::error`: a block that wrote NaN and says why stops the run with
/// `FaultKind::Block`, its id and its message; one that does not say stays a plain non-finite signal.
#[test]
fn a_block_that_says_why_it_failed_is_named_with_its_message() {
    use ctrlgraph_core::fault::FaultKind;
    let mut reg = ctrlgraph_blocks::registry();
    reg.register::<FailsAtParams, FailsAt, _>("FailsAt", "test", "test block", "", |p, _| {
        Ok(FailsAt { p, failed: false })
    });
    for (says, kind) in [(true, FaultKind::Block), (false, FaultKind::Signal)] {
        let text =
            format!(r#"Diagram(name: "d", period: 0.5, blocks: {{ "f": FailsAt(says: {says}) }})"#);
        let mut p = load_plan_str(Path::new("mem.ron"), &text, &reg, &Overrides::default(), 0)
            .unwrap_or_else(|d| panic!("{}", d.render(false)));
        for _ in 0..3 {
            p.output_phase();
            p.check_finite().unwrap();
            p.update_phase();
        }
        p.output_phase();
        let e = p.check_finite().unwrap_err();
        assert_eq!((e.kind, e.tick), (kind, 3), "{e}");
        if says {
            assert_eq!(
                (e.signal.as_str(), e.message.as_str()),
                ("f", "the library said no")
            );
            assert_eq!(
                e.to_string(),
                "block `f` failed (stopped in tick 3, t = 1.500000 s): the library said no"
            );
        } else {
            assert_eq!(e.signal, "f.y[0]");
        }
    }
}

ctrlgraph_core::params! {
    /// Parameters of the test block `Clockwork`.
    pub struct ClockworkParams {
        /// Unused.
        unused: f64 = 0.0,
    }
}

/// ẋ = 1 from x(0) = 0, so x = t: records the largest |x − tick.t| over the states handed to `project_cont`,
/// and how many there were, on its outputs.
#[derive(Clone)]
struct Clockwork {
    x: f64,
    worst: f64,
    calls: f64,
}

impl ctrlgraph_core::Block for Clockwork {
    fn spec(&self) -> ctrlgraph_core::BlockSpec {
        use ctrlgraph_core::{PortSpec, Shape};
        ctrlgraph_core::BlockSpec {
            inputs: vec![],
            outputs: vec![
                PortSpec::output("worst", Shape::SCALAR),
                PortSpec::output("calls", Shape::SCALAR),
            ],
        }
    }
    fn output(
        &mut self,
        _: &ctrlgraph_core::Tick,
        _: &ctrlgraph_core::Inputs,
        y: &mut ctrlgraph_core::Outputs,
    ) {
        y.set_scalar(0, self.worst);
        y.set_scalar(1, self.calls);
    }
    fn has_update(&self) -> bool {
        false
    }
    fn cont_len(&self) -> usize {
        1
    }
    fn read_cont(&self, x: &mut [f64]) {
        x[0] = self.x;
    }
    fn write_cont(&mut self, x: &[f64]) {
        self.x = x[0];
    }
    fn derivatives(&self, _: &ctrlgraph_core::Tick, _: &ctrlgraph_core::Inputs, dx: &mut [f64]) {
        dx[0] = 1.0;
    }
    fn project_cont(&mut self, tick: &ctrlgraph_core::Tick, x: &mut [f64]) {
        self.worst = self.worst.max((x[0] - tick.t).abs());
        self.calls += 1.0;
    }
    fn surfaces(&self) -> usize {
        1
    }
    /// x − 0.0123: one located crossing, so `project_cont` also sees the bisection's left end and the step across.
    fn surface(&self, _: &ctrlgraph_core::Tick, _: &ctrlgraph_core::Inputs, g: &mut [f64]) {
        g[0] = self.x - 0.0123;
    }
}

/// `project_cont` is handed the time of the state it gets (an FMU handles its events at that time): for x = t, the
/// two agree at every accepted step, under RK4 and Dopri5, across a located crossing too.
#[test]
fn project_cont_gets_the_time_of_the_accepted_state() {
    let mut reg = ctrlgraph_blocks::registry();
    reg.register::<ClockworkParams, Clockwork, _>("Clockwork", "test", "test block", "", |_, _| {
        Ok(Clockwork {
            x: 0.0,
            worst: 0.0,
            calls: 0.0,
        })
    });
    for solver in ["Rk4(step: 0.001)", "Dopri5(rtol: 1e-9, atol: 1e-12)"] {
        let text = format!(
            r#"Diagram(name: "d", period: 0.01, solver: {solver}, blocks: {{ "c": Clockwork() }})"#
        );
        let mut p = load_plan_str(Path::new("mem.ron"), &text, &reg, &Overrides::default(), 0)
            .unwrap_or_else(|d| panic!("{}", d.render(false)));
        p.run(100);
        p.output_phase();
        let (worst, calls) = (
            p.signal("c.worst").unwrap()[0],
            p.signal("c.calls").unwrap()[0],
        );
        assert!(
            calls >= 100.0,
            "{solver}: project_cont called {calls} times"
        );
        assert!(
            worst < 1e-12,
            "{solver}: |x − t| up to {worst:e} at project_cont"
        );
    }
}
