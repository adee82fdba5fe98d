//! The diagram of the peer comparison (`graphs/bench/lqr_euler.ron`, docs/performance.md §5) is the loop it claims
//! to be: its gain is the stationary LQR gain of the S2.3 error model at ψ = 0, and `ctrlgraph run` gives the same
//! MAE, peak and max |ν| as an independent loop written here with plain arrays from the S1 γ's (no ctrlgraph
//! block code involved). The Python peers in bench/peers/ are checked against the same MAE.

use ctrlgraph::run::{run, RunOptions};
use ctrlgraph_blocks::control::laws::dare;
use ctrlgraph_blocks::quad::model::{discretise, Disc, GAMMA};
use nalgebra::{Matrix4, SMatrix};
use std::path::PathBuf;

const T: f64 = 0.01;
const TICKS: usize = 6000;

fn file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../graphs/bench/lqr_euler.ron")
}

/// The 4×8 matrix written in the diagram's `"ctrl": Gain(k: [...])`.
fn diagram_gain() -> [[f64; 8]; 4] {
    let text = std::fs::read_to_string(file()).unwrap();
    let start = text
        .find("\"ctrl\": Gain(k: [")
        .expect("ctrl gain in the diagram");
    let body = &text[start + "\"ctrl\": Gain(k: [".len()..];
    let body = &body[..body.find("]),").unwrap()];
    let nums: Vec<f64> = body
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(nums.len(), 32, "K is 4×8");
    let mut k = [[0.0; 8]; 4];
    for (i, v) in nums.into_iter().enumerate() {
        k[i / 8][i % 8] = v;
    }
    k
}

#[test]
fn peer_diagram_gain_is_the_dare_gain() {
    let (f, g) = discretise(0.0, &GAMMA, T, Disc::Euler);
    let q = SMatrix::<f64, 8, 8>::from_diagonal(&[1.2, 1.2, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0].into());
    let r = Matrix4::identity() * 0.15;
    let (k, _, steps) = dare(&f, &g, &q, &r, 1e-15, 200_000);
    assert!(steps < 200_000, "Riccati iteration converged");
    let kd = diagram_gain();
    for (i, row) in kd.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            assert!(
                (v - k[(i, j)]).abs() <= 1e-9 * (1.0 + k[(i, j)].abs()),
                "K[{i}][{j}]: diagram {v}, Riccati iteration {}",
                k[(i, j)]
            );
        }
    }
    // S11: closed-loop spectral radius of the LQR at ψ = 0, T = 0.01 is 0.99048.
    let cl = f + g * k;
    let rho = cl
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0f64, f64::max);
    assert!((rho - 0.99048).abs() < 5e-6, "spectral radius {rho}");
}

/// The loop of bench/peers/README.md with plain arrays: returns (MAE, peak for t ≥ 3 s, max |ν|).
fn independent_loop() -> (f64, f64, f64) {
    let g = GAMMA;
    let (gam, lam) = ([g[0], g[2], g[4], g[6]], [g[1], g[3], g[5], g[7]]);
    let k = diagram_gain();
    let (r, w, zr) = (0.3f64, 0.5f64, 0.5f64);
    let (mut q, mut dq) = ([0.0f64; 4], [0.0f64; 4]);
    let (mut sum, mut peak, mut nu_max) = (0.0, 0.0f64, 0.0f64);
    for i in 0..TICKS {
        let t = i as f64 * T;
        let (s, c) = (w * t).sin_cos();
        let qd = [r * c, r * s, zr * r * s, 0.0];
        let dqd = [-w * r * s, w * r * c, w * zr * r * c, 0.0];
        let ddqd = [-w * w * r * c, -w * w * r * s, -w * w * zr * r * s, 0.0];
        let mut x = [0.0; 8];
        for j in 0..4 {
            x[j] = dq[j] - dqd[j];
            x[4 + j] = q[j] - qd[j];
        }
        let mut nu = [0.0; 4];
        for j in 0..4 {
            let u: f64 = (0..8).map(|m| k[j][m] * x[m]).sum();
            nu[j] = (u + ddqd[j] + lam[j] * dqd[j]) / gam[j];
            nu_max = nu_max.max(nu[j].abs());
        }
        let e: f64 = (0..3).map(|j| (q[j] - qd[j]).abs()).sum();
        sum += e;
        if t >= 3.0 - 1e-9 {
            peak = peak.max(e);
        }
        for j in 0..4 {
            let dq_old = dq[j];
            dq[j] += T * (gam[j] * nu[j] - lam[j] * dq_old);
            q[j] += T * dq_old;
        }
    }
    (sum / TICKS as f64, peak, nu_max)
}

#[test]
fn peer_diagram_matches_an_independent_loop() {
    matches_the_independent_loop(file());
}

/// The same loop built from generic blocks only (Sine, Concat, Select, Sum, Gain, DiscreteStateSpace) computes the
/// same numbers as the independent loop.
#[test]
fn generic_block_peer_diagram_matches_an_independent_loop() {
    matches_the_independent_loop(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../graphs/bench/lqr_generic.ron"),
    );
}

fn matches_the_independent_loop(file: PathBuf) {
    let stem = file.file_stem().unwrap().to_string_lossy().into_owned();
    let out = std::env::temp_dir().join(format!("ctrlgraph-peer-{stem}-{}", std::process::id()));
    let r = run(&RunOptions {
        file,
        duration: Some(60.0),
        seed: 0,
        runs: 1,
        out: Some(out.clone()),
        record: false,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_dir_all(&out).ok();
    assert_eq!(r.summary.ticks, TICKS);
    let m = &r.summary.metrics;
    let got = (
        m["mae_m"].as_f64().unwrap(),
        m["peak_m"].as_f64().unwrap(),
        m["max_abs_cmd"].as_f64().unwrap(),
    );
    let want = independent_loop();
    for (name, a, b) in [
        ("MAE", got.0, want.0),
        ("peak", got.1, want.1),
        ("max |nu|", got.2, want.2),
    ] {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs(),
            "{stem} {name}: ctrlgraph {a:.15}, independent loop {b:.15}"
        );
    }
    // Not a degenerate loop: it tracks (the initial 0.3 m error decays) and never saturates.
    assert!(want.0 > 0.005 && want.0 < 0.05, "MAE {}", want.0);
    assert!(want.2 < 0.5, "max |nu| {}", want.2);
}
