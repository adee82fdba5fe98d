//! CMA-ES with a full covariance matrix (Hansen, *The CMA Evolution Strategy: A Tutorial*, 2016, the
//! `purecma` update: weighted recombination of the best half, cumulative step-size adaptation, rank-one and
//! rank-μ covariance updates) in the unit box. A sample that leaves the box is mirrored back into it
//! ([`super::algo::reflect`]) and the mirrored point is what is evaluated and what enters the update.
//!
//! Normal deviates come from a ChaCha8 stream seeded with the optimiser seed (Box–Muller), and the covariance is
//! decomposed by cyclic Jacobi rotations: both are plain arithmetic in a fixed order, so a seed gives the same
//! candidates on every machine and for every thread count.

use super::algo::{reflect, Optimizer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// CMA-ES state.
pub struct CmaEs {
    n: usize,
    lambda: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: Vec<f64>,
    sigma: f64,
    c: Vec<Vec<f64>>,
    /// Eigenvectors of `c` (columns) and the square roots of its eigenvalues.
    b: Vec<Vec<f64>>,
    d: Vec<f64>,
    pc: Vec<f64>,
    ps: Vec<f64>,
    generation: usize,
    rng: ChaCha8Rng,
    pending: Vec<Vec<f64>>,
}

impl CmaEs {
    /// A search around `x0` with step size `sigma` (unit-box units) and `population` candidates per generation
    /// (`None`: 4 + ⌊3 ln n⌋, the default of the tutorial).
    pub fn new(x0: &[f64], sigma: f64, population: Option<usize>, seed: u64) -> CmaEs {
        let n = x0.len();
        let lambda = population
            .unwrap_or(4 + (3.0 * (n as f64).ln()).floor() as usize)
            .max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let nf = n as f64;
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        CmaEs {
            n,
            lambda,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            mean: x0.iter().map(|v| v.clamp(0.0, 1.0)).collect(),
            sigma,
            c: identity(n),
            b: identity(n),
            d: vec![1.0; n],
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            generation: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
            pending: vec![],
        }
    }

    /// Candidates per generation.
    pub fn population(&self) -> usize {
        self.lambda
    }

    /// The current mean (the search's estimate of the minimum).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// One standard normal deviate (Box–Muller on two uniform draws in (0, 1]).
    fn normal(&mut self) -> f64 {
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// C^(−½) v = B D⁻¹ Bᵀ v.
    fn inv_sqrt_c(&self, v: &[f64]) -> Vec<f64> {
        let n = self.n;
        let bt_v: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| self.b[i][j] * v[i]).sum::<f64>() / self.d[j])
            .collect();
        (0..n)
            .map(|i| (0..n).map(|j| self.b[i][j] * bt_v[j]).sum())
            .collect()
    }

    /// The covariance update from the ranked steps `ys` (best first, (x − old mean) / σ) and the mean step `yw`.
    fn update_covariance(&mut self, ys: &[Vec<f64>], yw: &[f64], hsig: f64) {
        let n = self.n;
        for (p, y) in self.pc.iter_mut().zip(yw) {
            *p = (1.0 - self.cc) * *p + hsig * (self.cc * (2.0 - self.cc) * self.mueff).sqrt() * y;
        }
        let keep = 1.0 - self.c1 - self.cmu + (1.0 - hsig) * self.c1 * self.cc * (2.0 - self.cc);
        for i in 0..n {
            for j in 0..=i {
                let rank_mu: f64 = self
                    .weights
                    .iter()
                    .zip(ys)
                    .map(|(w, y)| w * y[i] * y[j])
                    .sum();
                let v =
                    keep * self.c[i][j] + self.c1 * self.pc[i] * self.pc[j] + self.cmu * rank_mu;
                self.c[i][j] = v;
                self.c[j][i] = v;
            }
        }
        let (vals, vecs) = jacobi_eigen(&self.c);
        self.d = vals.iter().map(|v| v.max(1e-300).sqrt()).collect();
        self.b = vecs;
    }
}

impl Optimizer for CmaEs {
    fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.n;
        self.pending = (0..self.lambda)
            .map(|_| {
                let z: Vec<f64> = (0..n).map(|_| self.normal()).collect();
                (0..n)
                    .map(|i| {
                        let y: f64 = (0..n).map(|j| self.b[i][j] * self.d[j] * z[j]).sum();
                        reflect(self.mean[i] + self.sigma * y)
                    })
                    .collect()
            })
            .collect();
        self.pending.clone()
    }

    fn tell(&mut self, f: &[f64]) {
        let n = self.n;
        let mut order: Vec<usize> = (0..f.len()).collect();
        order.sort_by(|&a, &b| f[a].total_cmp(&f[b]));
        let old = self.mean.clone();
        let ys: Vec<Vec<f64>> = order
            .iter()
            .take(self.weights.len())
            .map(|&k| {
                (0..n)
                    .map(|i| (self.pending[k][i] - old[i]) / self.sigma)
                    .collect()
            })
            .collect();
        let yw: Vec<f64> = (0..n)
            .map(|i| self.weights.iter().zip(&ys).map(|(w, y)| w * y[i]).sum())
            .collect();
        for (m, y) in self.mean.iter_mut().zip(&yw) {
            *m += self.sigma * y;
        }
        let c_yw = self.inv_sqrt_c(&yw);
        for (p, v) in self.ps.iter_mut().zip(&c_yw) {
            *p = (1.0 - self.cs) * *p + (self.cs * (2.0 - self.cs) * self.mueff).sqrt() * v;
        }
        self.generation += 1;
        let ps_norm = self.ps.iter().map(|v| v * v).sum::<f64>().sqrt();
        let decay = 1.0 - (1.0 - self.cs).powi(2 * self.generation as i32);
        let hsig = if ps_norm / decay.sqrt() / self.chi_n < 1.4 + 2.0 / (n as f64 + 1.0) {
            1.0
        } else {
            0.0
        };
        self.update_covariance(&ys, &yw, hsig);
        // The box has width 1: a step size above it only samples the faces.
        self.sigma =
            (self.sigma * ((self.cs / self.damps) * (ps_norm / self.chi_n - 1.0)).exp()).min(1.0);
    }

    fn converged(&self) -> bool {
        let spread = self.d.iter().fold(0.0f64, |a, &d| a.max(d)) * self.sigma;
        spread < 1e-11 || !spread.is_finite()
    }
}

fn identity(n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
        .collect()
}

/// Eigenvalues and eigenvectors (columns) of the symmetric matrix `a`, by cyclic Jacobi rotations until the
/// off-diagonal part is below 10⁻³⁰ of the matrix's norm (at most 64 sweeps; n is a handful of parameters).
pub fn jacobi_eigen(a: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = a.len();
    let mut a: Vec<Vec<f64>> = a.to_vec();
    let mut v = identity(n);
    let norm: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _ in 0..64 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off <= 1e-30 * norm || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A ← Jᵀ A J and V ← V J, J the rotation in the (p, q) plane that zeroes a[p][q].
                for row in a.iter_mut().chain(v.iter_mut()) {
                    let (xp, xq) = (row[p], row[q]);
                    row[p] = c * xp - s * xq;
                    row[q] = s * xp + c * xq;
                }
                let (rp, rq) = (a[p].clone(), a[q].clone());
                a[p] = rp.iter().zip(&rq).map(|(x, y)| c * x - s * y).collect();
                a[q] = rp.iter().zip(&rq).map(|(x, y)| s * x + c * y).collect();
            }
        }
    }
    ((0..n).map(|i| a[i][i]).collect(), v)
}
