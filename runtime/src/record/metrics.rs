//! Run metrics declared in a diagram's `metrics: [...]` (spec S9): tracking error (ℓ1 or ℓ2 over the selected
//! elements each tick, MAE over the run, peak after a settling time) and the largest absolute value of a signal.
//! Per-tick values are kept in buffers sized before the run so that several runs can be averaged as S9 asks
//! (E(i) is the mean over runs of the per-tick error; MAE and peak are taken on that mean).

use crate::stats::prefaulted;
use ctrlgraph_core::block::Slot;
use ctrlgraph_core::diagram::KindDecl;
use ctrlgraph_core::params::FromParams;
use ctrlgraph_core::{Code, Diagnostic, Plan};
use serde_json::{Map, Value};

ctrlgraph_core::params! {
    /// `TrackingError(actual: "drone.pose[0..3]", reference: "traj.qd_exact[0..3]")`.
    pub struct TrackingParams {
        /// Measured signal (e.g. position).
        actual: String,
        /// Desired signal of the same size.
        reference: String,
        /// The peak is taken over ticks with t ≥ this (s).
        peak_after: f64 = 3.0,
        /// "l1" (spec S9 default) or "l2".
        norm: String = "l1".to_string(),
        /// Prefix of the metric names in summary.json (`mae_m`, `peak_m`).
        prefix: String = String::new(),
    }
}

ctrlgraph_core::params! {
    /// `MaxAbs(signal: "drone.cmd", name: "max_abs_cmd")`.
    pub struct MaxAbsParams {
        /// Signal to watch.
        signal: String,
        /// Name in summary.json.
        name: String,
    }
}

ctrlgraph_core::params! {
    /// `ControlShare(part: "comp.u_dist", rest: "ctrl.u", name: "u_dist_share")`: the share of the control effort
    /// taken by `part`, Σ|part|₁ / (Σ|part|₁ + Σ|rest|₁) over the run (spec S9, seed Table 5). Both signals must
    /// be in the same units.
    pub struct ShareParams {
        /// The signal whose share is measured (e.g. the disturbance compensation).
        part: String,
        /// The rest of the control effort (e.g. the feedback law).
        rest: String,
        /// Name in summary.json.
        name: String = "u_dist_share".to_string(),
        /// `rest` already contains `part` (FL: v includes the compensation), so count |rest − part|.
        rest_includes_part: bool = false,
    }
}

#[derive(Clone)]
enum Kind {
    Tracking {
        actual: Slot,
        reference: Slot,
        peak_after: f64,
        l2: bool,
        prefix: String,
    },
    MaxAbs {
        slot: Slot,
        name: String,
    },
    Share {
        part: Slot,
        rest: Slot,
        name: String,
        minus_part: bool,
    },
}

/// The metrics of one diagram, with per-tick storage. Cloning a `Metrics` gives an independent accumulator for the
/// same plan layout: runs made in parallel each fill their own, and [`Metrics::absorb`] joins them (in a fixed order,
/// so the result does not depend on the thread count).
#[derive(Clone)]
pub struct Metrics {
    kinds: Vec<Kind>,
    /// Per tracking metric: per-tick error of the current run.
    err: Vec<Vec<f64>>,
    /// Per tracking metric: sum over runs of per-tick errors.
    err_sum: Vec<Vec<f64>>,
    max_abs: Vec<f64>,
    max_abs_all: Vec<f64>,
    runs: u32,
    period: f64,
}

impl Metrics {
    /// Resolves the declared metrics against a plan; storage for `ticks` ticks.
    pub fn new(decls: &[KindDecl], plan: &Plan, ticks: usize) -> Result<Metrics, Vec<Diagnostic>> {
        let mut kinds = vec![];
        let mut diags = vec![];
        let slot = |name: &str, diags: &mut Vec<Diagnostic>| match plan.probe_slot(name) {
            Ok(s) => Some(s),
            Err(e) => {
                diags.push(Diagnostic::new(
                    Code::BadMetric,
                    format!("metric signal `{name}`: {e}"),
                ));
                None
            }
        };
        for d in decls {
            match d.kind.as_str() {
                "TrackingError" => match TrackingParams::from_params(&d.params) {
                    Ok(p) => {
                        let (a, r) = (slot(&p.actual, &mut diags), slot(&p.reference, &mut diags));
                        if p.norm != "l1" && p.norm != "l2" {
                            diags.push(
                                Diagnostic::new(
                                    Code::BadMetric,
                                    format!("TrackingError: unknown norm `{}`", p.norm),
                                )
                                .hint("use \"l1\" (spec S9) or \"l2\""),
                            );
                        }
                        if let (Some(a), Some(r)) = (a, r) {
                            if a.len != r.len {
                                diags.push(Diagnostic::new(
                                    Code::BadMetric,
                                    format!(
                                        "TrackingError: `{}` has {} elements, `{}` has {}",
                                        p.actual, a.len, p.reference, r.len
                                    ),
                                ));
                            }
                            kinds.push(Kind::Tracking {
                                actual: a,
                                reference: r,
                                peak_after: p.peak_after,
                                l2: p.norm == "l2",
                                prefix: p.prefix,
                            });
                        }
                    }
                    Err(es) => diags.extend(es.into_iter().map(|e| {
                        Diagnostic::new(Code::BadMetric, format!("TrackingError: {}", e.message))
                    })),
                },
                "MaxAbs" => match MaxAbsParams::from_params(&d.params) {
                    Ok(p) => {
                        if let Some(s) = slot(&p.signal, &mut diags) {
                            kinds.push(Kind::MaxAbs {
                                slot: s,
                                name: p.name,
                            });
                        }
                    }
                    Err(es) => diags.extend(es.into_iter().map(|e| {
                        Diagnostic::new(Code::BadMetric, format!("MaxAbs: {}", e.message))
                    })),
                },
                "ControlShare" => match ShareParams::from_params(&d.params) {
                    Ok(p) => {
                        if let (Some(a), Some(b)) =
                            (slot(&p.part, &mut diags), slot(&p.rest, &mut diags))
                        {
                            if a.len != b.len {
                                diags.push(Diagnostic::new(
                                    Code::BadMetric,
                                    format!(
                                        "ControlShare: `{}` and `{}` differ in size",
                                        p.part, p.rest
                                    ),
                                ));
                            }
                            kinds.push(Kind::Share {
                                part: a,
                                rest: b,
                                name: p.name,
                                minus_part: p.rest_includes_part,
                            });
                        }
                    }
                    Err(es) => diags.extend(es.into_iter().map(|e| {
                        Diagnostic::new(Code::BadMetric, format!("ControlShare: {}", e.message))
                    })),
                },
                other => diags.push(
                    Diagnostic::new(Code::BadMetric, format!("unknown metric `{other}`"))
                        .hint("metrics are TrackingError(...), MaxAbs(...) and ControlShare(...)"),
                ),
            }
        }
        if !diags.is_empty() {
            return Err(diags);
        }
        let nt = kinds
            .iter()
            .filter(|k| matches!(k, Kind::Tracking { .. }))
            .count();
        // Two accumulators per non-tracking metric: the max (one used), or the two sums of a share.
        let nm = 2 * (kinds.len() - nt);
        Ok(Metrics {
            kinds,
            err: (0..nt).map(|_| prefaulted(ticks)).collect(),
            err_sum: vec![vec![0.0; ticks]; nt],
            max_abs: vec![0.0; nm],
            max_abs_all: vec![0.0; nm],
            runs: 0,
            period: plan.period(),
        })
    }

    /// Records this tick (call after the output phase). Does not allocate within the announced tick count.
    #[inline]
    pub fn record(&mut self, plan: &Plan) {
        let (mut t, mut m) = (0, 0);
        for k in &self.kinds {
            match k {
                Kind::Tracking {
                    actual,
                    reference,
                    l2,
                    ..
                } => {
                    let a = plan.read(*actual);
                    let r = plan.read(*reference);
                    let e = if *l2 {
                        a.iter()
                            .zip(r)
                            .map(|(a, r)| (a - r) * (a - r))
                            .sum::<f64>()
                            .sqrt()
                    } else {
                        a.iter().zip(r).map(|(a, r)| (a - r).abs()).sum::<f64>()
                    };
                    self.err[t].push(e);
                    t += 1;
                }
                Kind::MaxAbs { slot, .. } => {
                    let v = plan
                        .read(*slot)
                        .iter()
                        .fold(0.0f64, |acc, x| acc.max(x.abs()));
                    self.max_abs[m] = self.max_abs[m].max(v);
                    m += 2;
                }
                Kind::Share {
                    part,
                    rest,
                    minus_part,
                    ..
                } => {
                    let (p, r) = (plan.read(*part), plan.read(*rest));
                    self.max_abs[m] += p.iter().map(|x| x.abs()).sum::<f64>();
                    self.max_abs[m + 1] += if *minus_part {
                        r.iter().zip(p).map(|(r, p)| (r - p).abs()).sum::<f64>()
                    } else {
                        r.iter().map(|x| x.abs()).sum::<f64>()
                    };
                    m += 2;
                }
            }
        }
    }

    /// Closes a run: returns its own metrics and adds it to the multi-run average.
    pub fn finish_run(&mut self) -> Map<String, Value> {
        let out = self.summarise(
            &self.err.iter().map(|e| e.as_slice()).collect::<Vec<_>>(),
            &self.max_abs,
        );
        for (t, e) in self.err.iter_mut().enumerate() {
            let sum = &mut self.err_sum[t];
            if sum.len() < e.len() {
                sum.resize(e.len(), 0.0);
            }
            for (s, v) in sum.iter_mut().zip(e.iter()) {
                *s += v;
            }
            e.clear();
        }
        let mut m = 0;
        for k in &self.kinds {
            match k {
                Kind::Tracking { .. } => continue,
                Kind::MaxAbs { .. } => {
                    self.max_abs_all[m] = self.max_abs_all[m].max(self.max_abs[m])
                }
                Kind::Share { .. } => {
                    self.max_abs_all[m] += self.max_abs[m];
                    self.max_abs_all[m + 1] += self.max_abs[m + 1];
                }
            }
            m += 2;
        }
        self.max_abs.iter_mut().for_each(|v| *v = 0.0);
        self.runs += 1;
        out
    }

    /// The current run's per-tick error of the `k`-th `TrackingError` metric (before [`Metrics::finish_run`]).
    pub fn error_series(&self, k: usize) -> &[f64] {
        self.err.get(k).map_or(&[], Vec::as_slice)
    }

    /// Adds the finished runs of `other` (same diagram, made with [`Clone`] of this one) to this accumulator, as if
    /// they had been run here.
    pub fn absorb(&mut self, other: &Metrics) {
        for (s, o) in self.err_sum.iter_mut().zip(&other.err_sum) {
            if s.len() < o.len() {
                s.resize(o.len(), 0.0);
            }
            for (a, b) in s.iter_mut().zip(o) {
                *a += b;
            }
        }
        let mut m = 0;
        for k in &self.kinds {
            match k {
                Kind::Tracking { .. } => continue,
                Kind::MaxAbs { .. } => {
                    self.max_abs_all[m] = self.max_abs_all[m].max(other.max_abs_all[m])
                }
                Kind::Share { .. } => {
                    self.max_abs_all[m] += other.max_abs_all[m];
                    self.max_abs_all[m + 1] += other.max_abs_all[m + 1];
                }
            }
            m += 2;
        }
        self.runs += other.runs;
    }

    /// A copy with no runs recorded (what [`Metrics::absorb`] starts from).
    pub fn empty_like(&self) -> Metrics {
        let mut m = self.clone();
        m.err.iter_mut().for_each(Vec::clear);
        m.err_sum
            .iter_mut()
            .for_each(|s| s.iter_mut().for_each(|v| *v = 0.0));
        m.max_abs.iter_mut().for_each(|v| *v = 0.0);
        m.max_abs_all.iter_mut().for_each(|v| *v = 0.0);
        m.runs = 0;
        m
    }

    /// Metrics over all finished runs (S9: E(i) averaged over runs first).
    pub fn aggregate(&self) -> Map<String, Value> {
        let n = f64::from(self.runs.max(1));
        let mean: Vec<Vec<f64>> = self
            .err_sum
            .iter()
            .map(|s| s.iter().map(|v| v / n).collect())
            .collect();
        self.summarise(
            &mean.iter().map(|e| e.as_slice()).collect::<Vec<_>>(),
            &self.max_abs_all,
        )
    }

    fn summarise(&self, errs: &[&[f64]], max_abs: &[f64]) -> Map<String, Value> {
        let mut out = Map::new();
        let (mut t, mut m) = (0, 0);
        for k in &self.kinds {
            match k {
                Kind::Tracking {
                    peak_after, prefix, ..
                } => {
                    let e = errs[t];
                    let mae = if e.is_empty() {
                        0.0
                    } else {
                        e.iter().sum::<f64>() / e.len() as f64
                    };
                    let first = (peak_after / self.period - 1e-9).ceil().max(0.0) as usize;
                    let peak = e.iter().skip(first).fold(0.0f64, |a, v| a.max(*v));
                    out.insert(format!("{prefix}mae_m"), Value::from(mae));
                    out.insert(format!("{prefix}peak_m"), Value::from(peak));
                    t += 1;
                }
                Kind::MaxAbs { name, .. } => {
                    out.insert(name.clone(), Value::from(max_abs[m]));
                    m += 2;
                }
                Kind::Share { name, .. } => {
                    let total = max_abs[m] + max_abs[m + 1];
                    let share = if total > 0.0 { max_abs[m] / total } else { 0.0 };
                    out.insert(name.clone(), Value::from(share));
                    m += 2;
                }
            }
        }
        out
    }
}
