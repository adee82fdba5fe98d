//! Architecture 1's correction part (`graphs/parts/arch1_correction.ron`, in `graphs/arch1/<c>.ron` and
//! `graphs/arch12/<c>.ron`) adds its offset to the reference as documented. With the network replaced by zero
//! (`--set 'ref/dnn=Gain(k: 0.0)'`, how the iterative-learning oracle flies) and the shipped zero offset, each
//! diagram flies exactly its controller without Architecture 1; a constant position offset δ flies exactly that
//! controller on a circle whose centre is moved by δ; and a time-varying offset reaches the controller's reference as
//! qᵈ + row k at tick k in x, y and q̇ᵈ + row k in ẋ, ẏ.

use ctrlgraph::testing::Sim;
use std::path::PathBuf;

const CONTROLLERS: [&str; 4] = ["rlqr", "lqr", "pid", "fl"];
const TICKS: u64 = 600;
/// The network replaced by zero: the oracle's way of flying the diagram.
const NO_NETWORK: &str = "ref/dnn=Gain(k: 0.0)";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn trace(diagram: &str, sets: &[&str], signal: &str) -> Vec<Vec<f64>> {
    let mut sim = Sim::with_sets(root().join(diagram), Some("gusts_turbulence"), 3, sets)
        .unwrap_or_else(|d| panic!("{diagram}: {}", d.render(false)));
    sim.trace(signal, TICKS)
        .unwrap_or_else(|e| panic!("{diagram}: {e}"))
}

/// A fresh offset file under the temp folder, and the `--set` that selects it.
fn offset_file(name: &str, text: &str) -> (PathBuf, String) {
    let p = std::env::temp_dir().join(format!(
        "ctrlgraph-oracle-{}-{name}.csv",
        std::process::id()
    ));
    std::fs::write(&p, text).unwrap();
    let set = format!("ref.offset=\"{}\"", p.display());
    (p, set)
}

#[test]
fn zero_offset_flies_the_controller_without_architecture_1() {
    for c in CONTROLLERS {
        // Architecture 1+2 without its network is Architecture 2 with the trained DNN.
        let pairs = [
            (format!("arch1/{c}"), format!("standalone/{c}")),
            (format!("arch12/{c}"), format!("arch2/{c}_dnn")),
        ];
        for (with, without) in pairs {
            let oracle = trace(&format!("graphs/{with}.ron"), &[NO_NETWORK], "drone.pose");
            let alone = trace(&format!("graphs/{without}.ron"), &[], "drone.pose");
            // qᵈ + 0 is qᵈ: the same flight, number for number.
            assert!(
                oracle == alone,
                "{with}: the zero offset changes the flight"
            );
        }
        // With its network the correction does change the flight.
        let net = trace(&format!("graphs/arch1/{c}.ron"), &[], "drone.pose");
        let alone = trace(&format!("graphs/standalone/{c}.ron"), &[], "drone.pose");
        assert!(
            net != alone,
            "{c}: the network's offset does not reach the controller"
        );
    }
}

#[test]
fn constant_offset_moves_the_circle() {
    let (dx, dy) = (0.05, -0.03);
    let (file, set) = offset_file("const", &format!("t,dx,dy,dvx,dvy\n0,{dx},{dy},0,0\n"));
    for c in CONTROLLERS {
        let oracle = trace(
            &format!("graphs/arch1/{c}.ron"),
            &[NO_NETWORK, &set],
            "drone.pose",
        );
        let centre = format!("traj.center=[{dx}, {dy}, 0.0]");
        let moved = trace(
            &format!("graphs/standalone/{c}.ron"),
            &[&centre],
            "drone.pose",
        );
        // The same flight up to the rounding of (c + r cos θ) + δ against (c + δ) + r cos θ.
        let worst = oracle
            .iter()
            .zip(&moved)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{c}: poses differ by {worst:e} m");
        // And it is a different flight from the unmoved one (the offset did reach the controller).
        let alone = trace(&format!("graphs/standalone/{c}.ron"), &[], "drone.pose");
        let last = (TICKS - 1) as usize;
        assert!(
            (oracle[last][0] - alone[last][0] - dx).abs() < 0.02,
            "{c}: {:?} vs {:?}",
            oracle[last],
            alone[last]
        );
    }
    std::fs::remove_file(file).unwrap();
}

#[test]
fn time_varying_offset_reaches_the_reference_row_by_row() {
    // Row k: dx = k mm, dy = −2k mm, dvx = 0.5 + k/100 m/s, dvy = −k/1000 m/s, for k < 200; held after that.
    let row = |k: usize| {
        let k = k.min(199) as f64;
        [k * 1e-3, -2.0 * k * 1e-3, 0.5 + k / 100.0, -k / 1000.0]
    };
    let mut text = String::from("t,dvy,dx,dvx,dy\n");
    for k in 0..200 {
        let r = row(k);
        // Columns in another order than the diagram's: the block picks them by name.
        text += &format!("{},{},{},{},{}\n", k as f64 * 0.01, r[3], r[0], r[2], r[1]);
    }
    let (file, set) = offset_file("ramp", &text);
    for c in CONTROLLERS {
        let d = format!("graphs/arch1/{c}.ron");
        let sets = [NO_NETWORK, &set];
        let (qr, dqr) = (trace(&d, &sets, "ref.qr"), trace(&d, &sets, "ref.dqr"));
        let (qd, dqd) = (trace(&d, &sets, "traj.qd"), trace(&d, &sets, "traj.dqd"));
        for k in 0..TICKS as usize {
            let r = row(k);
            let want_q = [qd[k][0] + r[0], qd[k][1] + r[1], qd[k][2], qd[k][3]];
            let want_dq = [dqd[k][0] + r[2], dqd[k][1] + r[3], dqd[k][2], dqd[k][3]];
            assert_eq!(qr[k], want_q, "{c} tick {k}: qʳ");
            assert_eq!(dqr[k], want_dq, "{c} tick {k}: q̇ʳ");
        }
    }
    std::fs::remove_file(file).unwrap();
}
