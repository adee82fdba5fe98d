//! The algorithms on functions whose minimum is known: Rosenbrock (minimum 0 at (1, …, 1)) and shifted spheres,
//! in 2–4 dimensions, each mapped from the unit box; a minimum on a face of the box; the eigen-decomposition;
//! and determinism (one seed, one sequence of candidates, bit for bit).

use super::algo::{drive, Budget, Ended, Optimizer};
use super::cmaes::{jacobi_eigen, CmaEs};
use super::nelder_mead::NelderMead;
use std::sync::atomic::AtomicBool;

/// Minimises `f` (over the unit box) with `opt` within `evals` evaluations: the best point, its value, the
/// evaluations used and why it ended.
fn minimize(
    opt: &mut dyn Optimizer,
    f: impl Fn(&[f64]) -> f64,
    evals: usize,
) -> (Vec<f64>, f64, usize, Ended) {
    let (mut best, mut best_f, mut used) = (vec![], f64::INFINITY, 0);
    let budget = Budget {
        evaluations: evals,
        wall_s: None,
    };
    let ended = drive(opt, &budget, &AtomicBool::new(false), |_, batch| {
        let v: Vec<f64> = batch.iter().map(|u| f(u)).collect();
        for (u, y) in batch.iter().zip(&v) {
            if *y < best_f {
                (best, best_f) = (u.clone(), *y);
            }
        }
        used += batch.len();
        Some(v)
    });
    (best, best_f, used, ended)
}

/// x = lo + (hi − lo) u, per coordinate.
fn scale(u: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    u.iter().map(|u| lo + (hi - lo) * u).collect()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

const SHIFT: [f64; 4] = [0.3, -0.2, 0.7, 0.1];

fn sphere(x: &[f64]) -> f64 {
    x.iter().zip(SHIFT).map(|(x, c)| (x - c).powi(2)).sum()
}

fn max_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

#[test]
fn nelder_mead_finds_the_rosenbrock_minimum_in_2d() {
    // [−2, 2]², start at the box's centre (0, 0).
    let f = |u: &[f64]| rosenbrock(&scale(u, -2.0, 2.0));
    let (u, fx, used, _) = minimize(&mut NelderMead::new(&[0.5, 0.5], 0.2), f, 2000);
    let x = scale(&u, -2.0, 2.0);
    eprintln!("Nelder–Mead, Rosenbrock 2-D: x {x:?}, f {fx:e}, {used} evaluations");
    assert!(
        max_dist(&x, &[1.0, 1.0]) < 1e-4 && fx < 1e-8,
        "x {x:?}, f {fx:e}, {used} evaluations"
    );
    assert!(used < 600, "{used} evaluations");
}

#[test]
fn nelder_mead_finds_a_shifted_sphere_in_4d() {
    let f = |u: &[f64]| sphere(&scale(u, -1.0, 1.0));
    let (u, fx, used, ended) = minimize(&mut NelderMead::new(&[0.5; 4], 0.2), f, 3000);
    let x = scale(&u, -1.0, 1.0);
    eprintln!("Nelder–Mead, sphere 4-D: f {fx:e}, {used} evaluations, {ended:?}");
    assert!(
        max_dist(&x, &SHIFT) < 1e-6 && fx < 1e-11,
        "x {x:?}, f {fx:e}, {used} evaluations, {ended:?}"
    );
}

#[test]
fn cma_es_finds_the_rosenbrock_minimum_in_2d_and_3d() {
    for (n, evals) in [(2, 3000), (3, 6000)] {
        let f = |u: &[f64]| rosenbrock(&scale(u, -2.0, 2.0));
        let (u, fx, used, ended) = minimize(&mut CmaEs::new(&vec![0.5; n], 0.3, None, 1), f, evals);
        let x = scale(&u, -2.0, 2.0);
        eprintln!("CMA-ES, Rosenbrock {n}-D: f {fx:e}, {used} evaluations, {ended:?}");
        assert!(
            max_dist(&x, &vec![1.0; n]) < 1e-4 && fx < 1e-8,
            "{n}-D: x {x:?}, f {fx:e}, {used} evaluations, {ended:?}"
        );
    }
}

#[test]
fn cma_es_finds_a_shifted_sphere_in_4d_for_several_seeds() {
    for seed in [0, 1, 2, 3] {
        let f = |u: &[f64]| sphere(&scale(u, -1.0, 1.0));
        let (u, fx, used, ended) = minimize(&mut CmaEs::new(&[0.5; 4], 0.3, None, seed), f, 4000);
        let x = scale(&u, -1.0, 1.0);
        eprintln!("CMA-ES, sphere 4-D, seed {seed}: f {fx:e}, {used} evaluations, {ended:?}");
        assert!(
            max_dist(&x, &SHIFT) < 1e-6 && fx < 1e-11,
            "seed {seed}: x {x:?}, f {fx:e}, {used}, {ended:?}"
        );
    }
}

#[test]
fn a_minimum_outside_the_box_is_found_on_its_face() {
    // The unconstrained minimum is at u = (1.5, 0.3): inside the box the minimum is (1, 0.3), value 0.25.
    let f = |u: &[f64]| (u[0] - 1.5).powi(2) + (u[1] - 0.3).powi(2);
    let (u, fx, ..) = minimize(&mut NelderMead::new(&[0.5, 0.5], 0.2), f, 1000);
    assert!(
        max_dist(&u, &[1.0, 0.3]) < 1e-6 && (fx - 0.25).abs() < 1e-9,
        "Nelder–Mead: {u:?} {fx}"
    );
    let (u, fx, ..) = minimize(&mut CmaEs::new(&[0.5, 0.5], 0.3, None, 5), f, 2000);
    assert!(
        max_dist(&u, &[1.0, 0.3]) < 1e-3 && (fx - 0.25).abs() < 1e-3,
        "CMA-ES: {u:?} {fx}"
    );
}

#[test]
fn one_seed_gives_one_sequence_of_candidates_bit_for_bit() {
    let run = |seed: u64| {
        let mut o = CmaEs::new(&[0.5; 3], 0.3, Some(6), seed);
        let mut all = vec![];
        for _ in 0..20 {
            let b = o.ask();
            let v: Vec<f64> = b.iter().map(|u| rosenbrock(&scale(u, -2.0, 2.0))).collect();
            all.extend(b.into_iter().flatten().map(f64::to_bits));
            o.tell(&v);
        }
        all
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn every_candidate_is_inside_the_box() {
    let mut o = CmaEs::new(&[0.95, 0.05], 0.9, Some(20), 3);
    for _ in 0..10 {
        let b = o.ask();
        assert!(b.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
        let v: Vec<f64> = b.iter().map(|u| u[0] + u[1]).collect();
        o.tell(&v);
    }
}

#[test]
fn jacobi_rotations_diagonalise_a_symmetric_matrix() {
    let a = vec![
        vec![4.0, 1.0, 0.5],
        vec![1.0, 3.0, -0.2],
        vec![0.5, -0.2, 1.0],
    ];
    let (vals, vecs) = jacobi_eigen(&a);
    for k in 0..3 {
        for i in 0..3 {
            let av: f64 = (0..3).map(|j| a[i][j] * vecs[j][k]).sum();
            assert!(
                (av - vals[k] * vecs[i][k]).abs() < 1e-12,
                "A v ≠ λ v for eigenpair {k}"
            );
        }
    }
    // The trace is kept.
    assert!((vals.iter().sum::<f64>() - 8.0).abs() < 1e-12);
}
