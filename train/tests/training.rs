//! Small, fast checks of the training pipeline (a few epochs on a few hundred samples).

use ctrlgraph::campaign::dataset::{arch1, arch2, Arch1Config, Arch2Config, Dataset};
use ctrlgraph_blocks::neural::export::mlp_to_onnx;
use ctrlgraph_blocks::neural::onnx::OnnxModel;
use ctrlgraph_train::pipeline::{round_trip, ROUND_TRIP_TOLERANCE};
use ctrlgraph_train::trainer::{train, TrainConfig, Trained};
use std::path::PathBuf;

fn small_arch2(samples: usize) -> Dataset {
    let mut c = Arch2Config::paper();
    c.samples = samples;
    c.forces = vec![0.1, 0.3, 0.5];
    c.duration = 8.0;
    arch2(&c).unwrap()
}

fn small_arch1() -> Dataset {
    let mut c = Arch1Config::paper("rlqr");
    c.samples = 300;
    c.radii = vec![0.3, 0.8];
    c.laps = 0.5;
    arch1(&c).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ctrlgraph-train-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn export(t: &Trained, path: &std::path::Path) {
    let bytes = mlp_to_onnx(&t.model.to_dense(), Some(&t.norm), &[]).unwrap();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn same_seed_same_weights() {
    let d1 = small_arch1();
    let mut c1 = TrainConfig::table1(3);
    c1.epochs = 2;
    let a = train(&c1, &d1, false).unwrap();
    let b = train(&c1, &d1, false).unwrap();
    assert_eq!(
        a.model.parameters(),
        b.model.parameters(),
        "Table 1 (dropout) training is not deterministic"
    );
    assert_eq!(a.history, b.history);
    c1.seed = 4;
    let c = train(&c1, &d1, false).unwrap();
    assert_ne!(
        a.model.parameters(),
        c.model.parameters(),
        "the seed has no effect"
    );

    let d2 = small_arch2(200);
    let mut c2 = TrainConfig::table2(3);
    c2.epochs = 2;
    let a = train(&c2, &d2, false).unwrap();
    let b = train(&c2, &d2, false).unwrap();
    assert_eq!(
        a.model.parameters(),
        b.model.parameters(),
        "Table 2 training is not deterministic"
    );
}

#[test]
fn onnx_round_trip_matches_burn() {
    let d = small_arch1();
    let mut c = TrainConfig::table1(0);
    c.epochs = 2;
    let t = train(&c, &d, false).unwrap();
    let path = tmp("rt").join("arch1.onnx");
    export(&t, &path);
    let rt = round_trip(&path, &t, &d).unwrap();
    assert!(rt.rows > 0);
    assert!(
        rt.max_raw <= ROUND_TRIP_TOLERANCE && rt.max_denormalized <= ROUND_TRIP_TOLERANCE,
        "{rt:?}"
    );
}

#[test]
fn loss_decreases() {
    let d = small_arch2(300);
    let mut c = TrainConfig::table2(1);
    c.epochs = 6;
    let t = train(&c, &d, false).unwrap();
    let (first, last) = (&t.history[0], t.last());
    assert!(
        last.loss < first.loss,
        "loss {} → {}",
        first.loss,
        last.loss
    );
    assert!(
        last.train.mse < first.train.mse,
        "train MSE {} → {}",
        first.train.mse,
        last.train.mse
    );
}

#[test]
fn arch2_force_has_the_right_sign() {
    let d = small_arch2(400);
    let mut c = TrainConfig::table2(0);
    c.epochs = 15;
    let t = train(&c, &d, false).unwrap();
    let path = tmp("sign").join("arch2.onnx");
    export(&t, &path);
    let mut r = OnnxModel::load(&path).unwrap().runner(2).unwrap();
    // The steady-state error of a 0.3 N push is about 0.3/(m·k_p) ≈ 0.4 m: probe inside the data range.
    let mut y = [0.0; 2];
    for (e, axis, sign) in [
        ([0.3, 0.0], 0, 1.0),
        ([-0.3, 0.0], 0, -1.0),
        ([0.0, 0.3], 1, 1.0),
        ([0.0, -0.3], 1, -1.0),
    ] {
        r.run(&e, &mut y, true).unwrap();
        assert!(y[axis] * sign > 0.1, "error {e:?} → force {y:?}");
        assert!(
            y[axis].abs() > 2.0 * y[1 - axis].abs(),
            "error {e:?} → force {y:?}: off-axis component too large"
        );
    }
}

/// Mean planar tracking error (m) of `diagram` with `sets`, calm air, one lap of the S8 circle, after 3 s.
fn planar_error(diagram: &str, sets: &[&str]) -> f64 {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../graphs")
        .join(diagram);
    let mut sim = ctrlgraph::testing::Sim::with_sets(&path, Some("nominal"), 0, sets)
        .unwrap_or_else(|d| panic!("{}", d.render(false)));
    let mut e = Vec::new();
    for _ in 0..1257 {
        sim.step().unwrap();
        let (q, qd) = (
            sim.signal("drone.pose").unwrap(),
            sim.signal("traj.qd_exact").unwrap(),
        );
        e.push((q[0] - qd[0]).hypot(q[1] - qd[1]));
    }
    e[300..].iter().sum::<f64>() / (e.len() - 300) as f64
}

/// The correction network's pipeline end to end, small (CI): the iterative-learning oracle on one path and world,
/// a reproducible data set, training, ONNX export with its round trip, and a flight of the exported network in
/// graphs/arch1/pid.ron. The PID has a systematic lag on the circle (no feed-forward), so the oracle and the
/// network trained on it both remove most of its calm-air error.
#[test]
fn small_correction_network_end_to_end() {
    use ctrlgraph::campaign::correction::{correction, CorrectionConfig, TrainingPath};
    let mut c = CorrectionConfig::shipped("pid", false);
    c.paths = vec![TrainingPath::circle(0.3, 0.5)];
    c.scenarios = vec!["nominal".into()];
    (c.runs, c.laps, c.samples, c.ilc.iterations) = (1, 1.0, 400, 4);
    c.work = tmp("ilc");
    let d = correction(&c).unwrap();
    assert_eq!(d.len(), 400);
    assert_eq!(
        d.sha256(),
        correction(&c).unwrap().sha256(),
        "not reproducible"
    );
    let cell = &d.meta()["cells"][0];
    let (alone, oracle) = (
        cell["standalone_m"].as_f64().unwrap(),
        cell["oracle_m"].as_f64().unwrap(),
    );
    assert!(
        oracle < 0.5 * alone,
        "the oracle does not learn the PID's lag: {cell}"
    );
    let mut cfg = TrainConfig::table1(0);
    cfg.layers[0] = 4;
    cfg.epochs = 40;
    let t = train(&cfg, &d, false).unwrap();
    let path = tmp("correction").join("arch1c_pid.onnx");
    export(&t, &path);
    round_trip(&path, &t, &d).unwrap();
    let model = format!("ref.model={:?}", path.display().to_string());
    let with = planar_error("arch1/pid.ron", &[&model]);
    let without = planar_error("standalone/pid.ron", &[]);
    assert!(
        with < 0.6 * without,
        "the small network flies {with} m against {without} m without it"
    );
}
