//! Run metrics declared in a diagram's `metrics: [...]` (spec S9): tracking error (ℓ1 or ℓ2 over the selected
//! elements each tick, MAE over the run, peak after a settling time), the largest absolute value of a signal and
//! the share of the control effort.
//!
//! Memory. One run's metrics are accumulated as the run goes (a sum, a tick count and a running peak per metric),
//! so [`Metrics::streaming`] holds a few numbers whatever the run's length. Averaging several runs as S9 asks
//! (E(i) is the mean over runs of the per-tick error; MAE and peak are taken on that mean) needs the whole series:
//! the peak of a mean is not a function of the runs' own peaks. [`Metrics::new`] keeps it as **one `f64` per tick
//! per `TrackingError`** (the sum over runs, added to in place each tick), written once when it is made so that
//! the resident set does not grow during the run. The per-run numbers are the same, bit for bit, either way.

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
        /// First tick of the peak (ticks with t ≥ `peak_after`).
        first: usize,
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

/// A tracking error accumulated over ticks: Σ error (in tick order, as `Iterator::sum` would) and the peak over
/// the ticks from the metric's first peak tick on.
#[derive(Clone, Copy, Default)]
struct Running {
    sum: f64,
    peak: f64,
}

/// The metrics of one diagram. Cloning a `Metrics` gives an independent accumulator for the same plan layout: runs
/// made in parallel each fill their own, and [`Metrics::absorb`] joins them (in a fixed order, so the result does
/// not depend on the thread count).
#[derive(Clone)]
pub struct Metrics {
    kinds: Vec<Kind>,
    /// Per tracking metric: the current run.
    run: Vec<Running>,
    /// Ticks recorded in the current run.
    k: usize,
    /// Per tracking metric: the sum over runs of the per-tick error (the current run included, added tick by
    /// tick). Empty for a streaming accumulator.
    err_sum: Vec<Vec<f64>>,
    /// Streaming accumulator, per tracking metric: Σ over every finished run's ticks, largest run peak.
    all: Vec<Running>,
    /// Streaming accumulator: ticks of every finished run.
    all_ticks: usize,
    max_abs: Vec<f64>,
    max_abs_all: Vec<f64>,
    runs: u32,
}

impl Metrics {
    /// Resolves the declared metrics against a plan, keeping the per-tick error series of `ticks` ticks (one `f64`
    /// per tick per `TrackingError`, written now) so that several runs can be averaged as S9 asks. A run longer
    /// than `ticks` still works, but grows the series (allocating) past it.
    pub fn new(decls: &[KindDecl], plan: &Plan, ticks: usize) -> Result<Metrics, Vec<Diagnostic>> {
        let mut m = Metrics::streaming(decls, plan)?;
        m.err_sum = (0..m.run.len())
            .map(|_| {
                let mut v = prefaulted(ticks);
                v.resize(ticks, 0.0);
                v
            })
            .collect();
        Ok(m)
    }

    /// The declared metrics of one run, in constant memory: no per-tick storage. [`Metrics::finish_run`] gives the
    /// same numbers as with [`Metrics::new`]. Aggregated over several runs ([`Metrics::aggregate`]), the MAE is
    /// over all their ticks (the mean of E(i) when the runs are equally long, up to rounding) and the peak is the
    /// largest run's (an upper bound of E's): use [`Metrics::new`] for S9's exact average.
    pub fn streaming(decls: &[KindDecl], plan: &Plan) -> Result<Metrics, Vec<Diagnostic>> {
        let mut kinds = vec![];
        let mut diags = vec![];
        let period = plan.period();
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
                                first: (p.peak_after / period - 1e-9).ceil().max(0.0) as usize,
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
            run: vec![Running::default(); nt],
            k: 0,
            err_sum: vec![],
            all: vec![Running::default(); nt],
            all_ticks: 0,
            max_abs: vec![0.0; nm],
            max_abs_all: vec![0.0; nm],
            runs: 0,
        })
    }

    /// Bytes of per-tick storage [`Metrics::new`] keeps for `ticks` ticks (what `--runs N` needs).
    pub fn series_bytes(&self, ticks: usize) -> u64 {
        (self.run.len() * ticks * std::mem::size_of::<f64>()) as u64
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
                    first,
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
                    let run = &mut self.run[t];
                    run.sum += e;
                    if self.k >= *first {
                        run.peak = run.peak.max(e);
                    }
                    if let Some(s) = self.err_sum.get_mut(t) {
                        // 0 + e is e (errors are ≥ 0), so past the announced ticks a push is the same sum.
                        match s.get_mut(self.k) {
                            Some(v) => *v += e,
                            None => s.push(e),
                        }
                    }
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
        self.k += 1;
    }

    /// Closes a run: returns its own metrics and adds it to the multi-run average.
    pub fn finish_run(&mut self) -> Map<String, Value> {
        let ticks = self.k;
        let out = self.summarise(
            |_, r: &Running| {
                let mae = if ticks == 0 {
                    0.0
                } else {
                    r.sum / ticks as f64
                };
                (mae, r.peak)
            },
            &self.run,
            &self.max_abs,
        );
        for (a, r) in self.all.iter_mut().zip(&self.run) {
            a.sum += r.sum;
            a.peak = a.peak.max(r.peak);
        }
        self.run.iter_mut().for_each(|r| *r = Running::default());
        self.all_ticks += self.k;
        self.k = 0;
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

    /// The current run's per-tick error of the `k`-th `TrackingError` metric, before [`Metrics::finish_run`] of
    /// the first run of an accumulator made with [`Metrics::new`] (what an experiment traces); empty otherwise.
    pub fn error_series(&self, k: usize) -> &[f64] {
        match self.err_sum.get(k) {
            Some(s) if self.runs == 0 => &s[..self.k.min(s.len())],
            _ => &[],
        }
    }

    /// Adds the finished runs of `other` (same diagram, made with [`Clone`] of this one or the same constructor) to
    /// this accumulator, as if they had been run here.
    pub fn absorb(&mut self, other: &Metrics) {
        debug_assert_eq!(
            self.err_sum.len(),
            other.err_sum.len(),
            "absorb: a series and a streaming accumulator"
        );
        for (s, o) in self.err_sum.iter_mut().zip(&other.err_sum) {
            if s.len() < o.len() {
                s.resize(o.len(), 0.0);
            }
            for (a, b) in s.iter_mut().zip(o) {
                *a += b;
            }
        }
        for (a, o) in self.all.iter_mut().zip(&other.all) {
            a.sum += o.sum;
            a.peak = a.peak.max(o.peak);
        }
        self.all_ticks += other.all_ticks;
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
        m.run.iter_mut().for_each(|r| *r = Running::default());
        m.all.iter_mut().for_each(|r| *r = Running::default());
        m.k = 0;
        m.all_ticks = 0;
        m.err_sum
            .iter_mut()
            .for_each(|s| s.iter_mut().for_each(|v| *v = 0.0));
        m.max_abs.iter_mut().for_each(|v| *v = 0.0);
        m.max_abs_all.iter_mut().for_each(|v| *v = 0.0);
        m.runs = 0;
        m
    }

    /// Metrics over all finished runs (S9: E(i) averaged over runs first; see [`Metrics::streaming`] for an
    /// accumulator without the series).
    pub fn aggregate(&self) -> Map<String, Value> {
        let n = f64::from(self.runs.max(1));
        if self.err_sum.is_empty() {
            let ticks = self.all_ticks;
            return self.summarise(
                |_, a: &Running| {
                    let mae = if ticks == 0 {
                        0.0
                    } else {
                        a.sum / ticks as f64
                    };
                    (mae, a.peak)
                },
                &self.all,
                &self.max_abs_all,
            );
        }
        // MAE and peak of the mean series E(i) = Σ_runs e(i) / n, computed as one pass over the sums.
        let firsts: Vec<usize> = self
            .kinds
            .iter()
            .filter_map(|k| match k {
                Kind::Tracking { first, .. } => Some(*first),
                _ => None,
            })
            .collect();
        self.summarise(
            |t, _| {
                let s = &self.err_sum[t];
                let mut sum = 0.0;
                let mut peak = 0.0f64;
                for (i, v) in s.iter().enumerate() {
                    let e = v / n;
                    sum += e;
                    if i >= firsts[t] {
                        peak = peak.max(e);
                    }
                }
                let mae = if s.is_empty() {
                    0.0
                } else {
                    sum / s.len() as f64
                };
                (mae, peak)
            },
            &self.all,
            &self.max_abs_all,
        )
    }

    /// The summary map: `tracking(t, running)` gives the t-th tracking metric's (MAE, peak).
    fn summarise(
        &self,
        tracking: impl Fn(usize, &Running) -> (f64, f64),
        running: &[Running],
        max_abs: &[f64],
    ) -> Map<String, Value> {
        let mut out = Map::new();
        let (mut t, mut m) = (0, 0);
        for k in &self.kinds {
            match k {
                Kind::Tracking { prefix, .. } => {
                    let (mae, peak) = tracking(t, &running[t]);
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
