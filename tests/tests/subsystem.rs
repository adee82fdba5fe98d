//! Subsystems: a part used as a block computes exactly what the same blocks written inline compute; constants
//! flow into the part; feedback through a part with a feedthrough path is legal when the loop has a stateful block.

use ctrlgraph::testing::Sim;
use std::path::PathBuf;

fn graphs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../graphs")
}

#[test]
fn part_equals_inline_blocks() {
    let mut inline = Sim::new(graphs().join("examples/mass_spring_pid.ron"), None, 0).unwrap();
    let mut part = Sim::new(graphs().join("examples/mass_spring_subsystem.ron"), None, 0).unwrap();
    let a = inline.trace("plant.y", 1000).unwrap();
    let b = part.trace("plant.y", 1000).unwrap();
    assert_eq!(a, b);
    // The step response settles on the reference (integral action), so the comparison is not between two zeros.
    assert!((a[999][0] - 1.0).abs() < 0.02, "{:?}", a[999]);
    // The exposed port and the inner block are both readable.
    assert_eq!(
        part.signal("pid.u").unwrap(),
        part.signal("pid/u.y").unwrap()
    );
}

#[test]
fn part_constants_are_overridable() {
    let mut soft = Sim::with_sets(
        graphs().join("examples/mass_spring_subsystem.ron"),
        None,
        0,
        &["kp=2.0"],
    )
    .unwrap();
    let mut stiff = Sim::new(graphs().join("examples/mass_spring_subsystem.ron"), None, 0).unwrap();
    let s = soft.trace("plant.y[0]", 150).unwrap();
    let t = stiff.trace("plant.y[0]", 150).unwrap();
    assert!(
        t[149][0] > s[149][0] + 0.05,
        "a larger kp rises faster: {} vs {}",
        t[149][0],
        s[149][0]
    );
}

#[test]
fn dot_draws_the_part_as_a_cluster() {
    let l = ctrlgraph::load::load(&graphs().join("examples/mass_spring_subsystem.ron"), &[], 0)
        .unwrap();
    let dot = ctrlgraph::tools::dot::to_dot(&l.plan);
    assert!(dot.contains("subgraph \"cluster_pid\""), "{dot}");
    assert!(dot.contains("\"pid/p\""));
}

#[test]
fn set_reaches_a_parts_own_constant() {
    let file = graphs().join("examples/mass_spring_subsystem.ron");
    let via_part = Sim::with_sets(&file, None, 0, &["pid.kp=2.0"])
        .unwrap()
        .trace("plant.y[0]", 150)
        .unwrap();
    let via_outer = Sim::with_sets(&file, None, 0, &["kp=2.0"])
        .unwrap()
        .trace("plant.y[0]", 150)
        .unwrap();
    let default = Sim::new(&file, None, 0)
        .unwrap()
        .trace("plant.y[0]", 150)
        .unwrap();
    assert_eq!(
        via_part, via_outer,
        "`--set pid.kp` sets the part's constant kp"
    );
    assert_ne!(via_part, default);
    let err = ctrlgraph::testing::load_with(&file, &["pid.nope=1"], 0)
        .err()
        .expect("an unknown part constant is an error")
        .render(false);
    assert!(
        err.contains("the part `pid` has no constant `nope`"),
        "{err}"
    );
    assert!(err.contains("--set pid/BLOCK.PARAM"), "{err}");
}

#[test]
fn a_probe_on_a_parts_port_is_named_as_written() {
    let plan =
        ctrlgraph::testing::load(graphs().join("examples/mass_spring_subsystem.ron")).unwrap();
    let columns: Vec<&str> = plan
        .probes()
        .iter()
        .flat_map(|p| p.columns.iter().map(|c| c.name.as_str()))
        .collect();
    assert_eq!(
        columns,
        ["ref.y[0]", "plant.y[0]", "plant.y[1]", "pid.u[0]"],
        "columns name the signals as the diagram's probes do"
    );
}
