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
