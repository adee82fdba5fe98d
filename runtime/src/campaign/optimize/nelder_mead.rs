//! Nelder–Mead downhill simplex (Nelder & Mead 1965, with the usual coefficients: reflection 1, expansion 2,
//! contraction ½, shrink ½) in the unit box. Trial points are clamped onto the box: a projection keeps every
//! evaluation inside the bounds without a penalty the simplex would have to learn.
//!
//! It is sequential by nature: one point per step (reflection, then expansion or contraction), n points for the
//! first simplex and for a shrink. Only those batches run in parallel; CMA-ES ([`super::cmaes`]) is the algorithm
//! for many threads.

use super::algo::Optimizer;

/// What the points last asked for are.
#[derive(Clone, Debug)]
enum Phase {
    /// The first simplex.
    Init,
    /// The reflection of the worst point through the centroid of the others.
    Reflect,
    /// The expansion beyond a reflection that beat the best point.
    Expand { xr: Vec<f64>, fr: f64 },
    /// The contraction towards a reflection between the second-worst and the worst point.
    ContractOut { xr: Vec<f64>, fr: f64 },
    /// The contraction towards the worst point.
    ContractIn,
    /// Every point but the best moved halfway to it.
    Shrink,
}

/// Nelder–Mead state: the simplex (sorted best first after every step) and its values.
pub struct NelderMead {
    simplex: Vec<Vec<f64>>,
    values: Vec<f64>,
    phase: Phase,
    pending: Vec<Vec<f64>>,
    /// Simplex diameter (∞-norm, unit box) below which the search has converged.
    xtol: f64,
}

fn clamp(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(|v| v.clamp(0.0, 1.0)).collect()
}

/// a + t (b − a), clamped onto the box.
fn along(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    clamp(a.iter().zip(b).map(|(a, b)| a + t * (b - a)).collect())
}

impl NelderMead {
    /// A simplex at `x0` with edges of `step` along each axis (towards the inside of the box where `x0 + step`
    /// would leave it).
    pub fn new(x0: &[f64], step: f64) -> NelderMead {
        let x0 = clamp(x0.to_vec());
        let mut simplex = vec![x0.clone()];
        for i in 0..x0.len() {
            let mut v = x0.clone();
            v[i] = if v[i] + step <= 1.0 {
                v[i] + step
            } else {
                v[i] - step
            };
            simplex.push(clamp(v));
        }
        NelderMead {
            simplex,
            values: vec![],
            phase: Phase::Init,
            pending: vec![],
            xtol: 1e-10,
        }
    }

    fn n(&self) -> usize {
        self.simplex.len() - 1
    }

    /// Centroid of every point but the worst.
    fn centroid(&self) -> Vec<f64> {
        let n = self.n();
        let mut c = vec![0.0; n];
        for p in &self.simplex[..n] {
            for (c, v) in c.iter_mut().zip(p) {
                *c += v / n as f64;
            }
        }
        c
    }

    fn replace_worst(&mut self, x: Vec<f64>, f: f64) {
        let n = self.n();
        self.simplex[n] = x;
        self.values[n] = f;
    }

    /// Sorts best first; ties keep their order, so the result is a function of the values alone.
    fn sort(&mut self) {
        let mut idx: Vec<usize> = (0..self.simplex.len()).collect();
        idx.sort_by(|&a, &b| self.values[a].total_cmp(&self.values[b]));
        self.simplex = idx.iter().map(|&i| self.simplex[i].clone()).collect();
        self.values = idx.iter().map(|&i| self.values[i]).collect();
    }

    /// The best point found and its value (`None` before the first simplex is told).
    pub fn best(&self) -> Option<(&[f64], f64)> {
        self.values
            .first()
            .map(|&f| (self.simplex[0].as_slice(), f))
    }
}

impl Optimizer for NelderMead {
    fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.n();
        let c = self.centroid();
        self.pending = match &self.phase {
            Phase::Init => self.simplex.clone(),
            Phase::Reflect => vec![along(&c, &self.simplex[n], -1.0)],
            Phase::Expand { xr, .. } => vec![along(&c, xr, 2.0)],
            Phase::ContractOut { xr, .. } => vec![along(&c, xr, 0.5)],
            Phase::ContractIn => vec![along(&c, &self.simplex[n], 0.5)],
            Phase::Shrink => (1..=n)
                .map(|i| along(&self.simplex[0], &self.simplex[i], 0.5))
                .collect(),
        };
        self.pending.clone()
    }

    fn tell(&mut self, f: &[f64]) {
        let n = self.n();
        let pending = std::mem::take(&mut self.pending);
        let phase = std::mem::replace(&mut self.phase, Phase::Reflect);
        match phase {
            Phase::Init => self.values = f.to_vec(),
            Phase::Reflect => {
                let (xr, fr) = (pending[0].clone(), f[0]);
                if fr < self.values[0] {
                    self.phase = Phase::Expand { xr, fr };
                } else if fr < self.values[n - 1] {
                    self.replace_worst(xr, fr);
                } else if fr < self.values[n] {
                    self.phase = Phase::ContractOut { xr, fr };
                } else {
                    self.phase = Phase::ContractIn;
                }
            }
            Phase::Expand { xr, fr } => {
                if f[0] < fr {
                    self.replace_worst(pending[0].clone(), f[0]);
                } else {
                    self.replace_worst(xr, fr);
                }
            }
            Phase::ContractOut { fr, .. } if f[0] <= fr => {
                self.replace_worst(pending[0].clone(), f[0])
            }
            Phase::ContractIn if f[0] < self.values[n] => {
                self.replace_worst(pending[0].clone(), f[0])
            }
            Phase::ContractOut { .. } | Phase::ContractIn => self.phase = Phase::Shrink,
            Phase::Shrink => {
                for (i, (x, v)) in pending.into_iter().zip(f).enumerate() {
                    self.simplex[i + 1] = x;
                    self.values[i + 1] = *v;
                }
            }
        }
        self.sort();
    }

    fn converged(&self) -> bool {
        if self.values.is_empty() {
            return false;
        }
        let best = &self.simplex[0];
        let diameter = self.simplex[1..]
            .iter()
            .flat_map(|p| p.iter().zip(best).map(|(a, b)| (a - b).abs()))
            .fold(0.0f64, f64::max);
        diameter < self.xtol
    }
}
