//! The report of an experiment (`ctrlgraph reproduce`): `report.md` with the paper's Tables 3–7 (ours beside the
//! printed values), one CSV per table, `results.csv` with every configuration × scenario, and the figures as PNG and
//! SVG. Tables are keyed by the architecture labels `standalone`, `arch1`, `arch2`, `arch12`; an experiment without
//! one of them simply lacks that table.

use crate::campaign::experiment::{improvement, Figure, Loaded, Results};
use crate::campaign::figures::{self, Series, Series3};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The paper's printed values (`graphs/experiments/paper_values.ron`): per metric, per architecture, one number per
/// controller in the order of `controllers`.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PaperValues {
    /// Where the numbers come from.
    pub source: String,
    /// Controller order of every list.
    pub controllers: Vec<String>,
    /// MAE (m).
    pub mae_m: BTreeMap<String, Vec<f64>>,
    /// Peak error (m).
    pub peak_m: BTreeMap<String, Vec<f64>>,
    /// I% (%).
    pub improvement_pct: BTreeMap<String, Vec<f64>>,
    /// u_dist share of the control signal (%).
    pub u_dist_share_pct: BTreeMap<String, Vec<f64>>,
    /// Mean loop time (s).
    pub loop_time_s: BTreeMap<String, Vec<f64>>,
}

impl PaperValues {
    fn get(
        map: &BTreeMap<String, Vec<f64>>,
        ctrls: &[String],
        arch: &str,
        ctrl: &str,
    ) -> Option<f64> {
        let i = ctrls.iter().position(|c| c == ctrl)?;
        map.get(arch)?.get(i).copied()
    }
}

/// Reads a paper-values file.
pub fn load_paper(path: &Path) -> Result<PaperValues, String> {
    let text = ctrlgraph_core::files::read_text(path)
        .map_err(|e| format!("cannot read paper values {}: {e}", path.display()))?;
    let src = ctrlgraph_core::source::SourceFile::new(path, text);
    ron::Options::default().from_str(&src.text).map_err(|e| {
        use ctrlgraph_core::SourceFileExt;
        src.ron_error(&e, "see graphs/experiments/paper_values.ron")
            .to_string()
    })
}

const ARCH_NAMES: &[(&str, &str)] = &[
    ("standalone", "standalone"),
    ("arch1", "Architecture 1 (DNN reference)"),
    ("arch2", "Architecture 2 (DNN DOBC)"),
    ("arch12", "Architecture 1+2"),
];

/// Two-line box plot labels need short architecture names.
fn short_arch(a: &str) -> &str {
    match a {
        "standalone" => "alone",
        "arch1" => "A1",
        "arch2" => "A2",
        "arch12" => "A1+2",
        other => other,
    }
}

fn arch_title(a: &str) -> String {
    ARCH_NAMES
        .iter()
        .find(|(k, _)| *k == a)
        .map_or(a.to_string(), |(_, v)| v.to_string())
}

fn num(m: &serde_json::Map<String, Value>, k: &str) -> Option<f64> {
    m.get(k).and_then(Value::as_f64)
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// Numbers in CSV: shortest round-trip form, empty when absent.
fn c(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:?}"))
}

/// What was written.
pub struct Written {
    /// `report.md`.
    pub report: PathBuf,
    /// Every CSV.
    pub csv: Vec<PathBuf>,
    /// Every figure file (PNG and SVG).
    pub figures: Vec<PathBuf>,
}

struct View<'a> {
    loaded: &'a Loaded,
    res: &'a Results,
    ctrls: Vec<String>,
    paper: Option<PaperValues>,
}

impl View<'_> {
    fn config(&self, ctrl: &str, arch: &str) -> Option<usize> {
        self.loaded
            .exp
            .configs
            .iter()
            .position(|c| c.controller == ctrl && c.arch == arch)
    }
    fn metric(&self, ctrl: &str, arch: &str, sc: usize, k: &str) -> Option<f64> {
        self.config(ctrl, arch)
            .and_then(|i| num(&self.res.cells[i][sc].metrics, k))
    }
    fn i_pct(&self, ctrl: &str, arch: &str, sc: usize) -> Option<f64> {
        let r = self.metric(ctrl, &self.loaded.exp.reference, sc, "mae_m")?;
        let v = self.metric(ctrl, arch, sc, "mae_m")?;
        Some(improvement(r, v))
    }
    fn paper(
        &self,
        which: fn(&PaperValues) -> &BTreeMap<String, Vec<f64>>,
        arch: &str,
        ctrl: &str,
    ) -> Option<f64> {
        let p = self.paper.as_ref()?;
        PaperValues::get(which(p), &p.controllers, arch, ctrl)
    }
    fn has_arch(&self, a: &str) -> bool {
        self.loaded.exp.configs.iter().any(|c| c.arch == a)
    }
}

/// `ctrlgraph reproduce`: loads the experiment, runs its full or quick campaign and writes the report into `out`.
/// Errors are ready to print (diagnostics rendered).
pub fn reproduce(
    experiment: &Path,
    out: &Path,
    quick: bool,
    threads: usize,
    command: &str,
) -> Result<Written, String> {
    let loaded = crate::campaign::experiment::load(experiment).map_err(|d| {
        let mut s = d.render(false);
        if !experiment.exists() {
            s.push_str("  hint: run from the repository root, or pass --experiment PATH\n");
        }
        s
    })?;
    let e = &loaded.exp;
    let campaign = if quick {
        crate::campaign::experiment::Campaign {
            scenarios: e.quick.scenarios.clone(),
            seeds: e.quick.seeds,
        }
    } else {
        crate::campaign::experiment::Campaign {
            scenarios: e.scenarios.clone(),
            seeds: e.seeds,
        }
    };
    let res = crate::campaign::experiment::run(&loaded, &campaign, threads)?;
    write(&loaded, &res, out, command)
}

/// Writes the report, CSVs and figures of `res` into `out`.
pub fn write(loaded: &Loaded, res: &Results, out: &Path, command: &str) -> Result<Written, String> {
    // `out` is the user's; `figures` is ours, so a link planted there is replaced rather than drawn through.
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    crate::record::create_dir_real(&out.join("figures"))?;
    let exp = &loaded.exp;
    let mut ctrls: Vec<String> = vec![];
    for c in &exp.configs {
        if !ctrls.contains(&c.controller) {
            ctrls.push(c.controller.clone());
        }
    }
    let paper = match &exp.paper {
        Some(p) => Some(load_paper(&loaded.dir().join(p))?),
        None => None,
    };
    let v = View {
        loaded,
        res,
        ctrls,
        paper,
    };
    let mut csv = vec![];
    let mut md = String::new();
    let scen = &res.campaign.scenarios;
    let _ = writeln!(md, "# {}: report\n", exp.name);
    if !exp.description.is_empty() {
        let _ = writeln!(md, "{}\n", exp.description);
    }
    let _ = writeln!(
        md,
        "Regenerate: `{command}`. Experiment file: `{}`. Scenarios: {}; seeds {}..{} ({} per configuration and \
         scenario); {} configurations, {} runs in {:.1} s on {} worker threads.\n",
        loaded.path.display(),
        scen.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", "),
        exp.first_seed,
        exp.first_seed + u64::from(res.campaign.seeds) - 1,
        res.campaign.seeds,
        exp.configs.len(),
        exp.configs.len() * scen.len() * res.campaign.seeds as usize,
        res.wall_s,
        res.threads
    );
    let _ = writeln!(
        md,
        "MAE and peak follow spec S9: the per-tick ℓ1 position error E(i) is averaged over the seeds first, then \
         MAE = mean of E, peak = max of E after 3 s. I% = 100 (MAE_ref − MAE) / MAE_ref against the `{}` \
         configuration of the same controller and scenario, computed from the MAEs in this report. The paper's \
         values (in parentheses) are real flights under wind gusts, ours are the simulated Bebop 2: compare \
         orderings and trends, not digits.\n",
        exp.reference
    );
    if let Some(p) = &v.paper {
        let _ = writeln!(md, "Paper values: {}.\n", p.source);
    }

    // results.csv: everything.
    let mut all = String::from(
        "controller,arch,scenario,seeds,mae_m,peak_m,i_pct,u_dist_share,max_abs_cmd\n",
    );
    for (ci, cfg) in exp.configs.iter().enumerate() {
        for (si, s) in scen.iter().enumerate() {
            let m = &res.cells[ci][si].metrics;
            let _ = writeln!(
                all,
                "{},{},{},{},{},{},{},{},{}",
                cfg.controller,
                cfg.arch,
                s,
                res.campaign.seeds,
                c(num(m, "mae_m")),
                c(num(m, "peak_m")),
                c(v.i_pct(&cfg.controller, &cfg.arch, si)),
                c(num(m, "u_dist_share")),
                c(num(m, "max_abs_cmd")),
            );
        }
    }
    csv.push(write_file(&out.join("results.csv"), &all)?);
    // per_run.csv: every seed (the box plot's data).
    let mut pr = String::from("controller,arch,scenario,seed,mae_m,peak_m\n");
    for (ci, cfg) in exp.configs.iter().enumerate() {
        for (si, s) in scen.iter().enumerate() {
            for m in &res.cells[ci][si].per_run {
                let _ = writeln!(
                    pr,
                    "{},{},{},{},{},{}",
                    cfg.controller,
                    cfg.arch,
                    s,
                    m.get("seed").and_then(Value::as_u64).unwrap_or(0),
                    c(num(m, "mae_m")),
                    c(num(m, "peak_m"))
                );
            }
        }
    }
    csv.push(write_file(&out.join("per_run.csv"), &pr)?);

    for (si, s) in scen.iter().enumerate() {
        let _ = writeln!(md, "## Scenario `{s}`\n");
        // Table 3.
        if v.has_arch("standalone") {
            let _ = writeln!(md, "### Table 3: standalone controllers\n");
            let _ = writeln!(
                md,
                "| controller | MAE (m) (paper) | peak (m) (paper) |\n|---|---|---|"
            );
            let mut t = String::from("controller,mae_m,peak_m,paper_mae_m,paper_peak_m\n");
            for k in &v.ctrls {
                let (mae, peak) = (
                    v.metric(k, "standalone", si, "mae_m"),
                    v.metric(k, "standalone", si, "peak_m"),
                );
                let (pm, pp) = (
                    v.paper(|p| &p.mae_m, "standalone", k),
                    v.paper(|p| &p.peak_m, "standalone", k),
                );
                let _ = writeln!(
                    md,
                    "| {k} | {} ({}) | {} ({}) |",
                    f(mae, 4),
                    f(pm, 4),
                    f(peak, 4),
                    f(pp, 4)
                );
                let _ = writeln!(t, "{k},{},{},{},{}", c(mae), c(peak), c(pm), c(pp));
            }
            md.push('\n');
            csv.push(write_file(
                &out.join(format!("table3_{}.csv", file_part(s))),
                &t,
            )?);
        }
        // Table 4.
        if v.has_arch("arch1") {
            let _ = writeln!(md, "### Table 4: Architecture 1 (DNN as reference)\n");
            let _ = writeln!(
                md,
                "| controller | MAE (m) (paper) | peak (m) (paper) | I% (paper) |\n|---|---|---|---|"
            );
            let mut t = String::from(
                "controller,mae_m,peak_m,i_pct,paper_mae_m,paper_peak_m,paper_i_pct\n",
            );
            for k in &v.ctrls {
                let (mae, peak, ip) = (
                    v.metric(k, "arch1", si, "mae_m"),
                    v.metric(k, "arch1", si, "peak_m"),
                    v.i_pct(k, "arch1", si),
                );
                let (pm, pp, pi) = (
                    v.paper(|p| &p.mae_m, "arch1", k),
                    v.paper(|p| &p.peak_m, "arch1", k),
                    v.paper(|p| &p.improvement_pct, "arch1", k),
                );
                let _ = writeln!(
                    md,
                    "| {k} | {} ({}) | {} ({}) | {} % ({} %) |",
                    f(mae, 4),
                    f(pm, 4),
                    f(peak, 4),
                    f(pp, 4),
                    f(ip, 1),
                    f(pi, 2)
                );
                let _ = writeln!(
                    t,
                    "{k},{},{},{},{},{},{}",
                    c(mae),
                    c(peak),
                    c(ip),
                    c(pm),
                    c(pp),
                    c(pi)
                );
            }
            md.push('\n');
            csv.push(write_file(
                &out.join(format!("table4_{}.csv", file_part(s))),
                &t,
            )?);
        }
        // Table 5.
        if v.has_arch("arch2") {
            let _ = writeln!(
                md,
                "### Table 5: Architecture 2 (DNN disturbance observer, DOBC)\n"
            );
            let _ = writeln!(
                md,
                "| controller | MAE (m) (paper) | u_ctrl / u_dist (%) (paper) | peak (m) (paper) | I% (paper) |\n|---|---|---|---|---|"
            );
            let mut t = String::from(
                "controller,mae_m,u_ctrl_pct,u_dist_pct,peak_m,i_pct,paper_mae_m,paper_u_dist_pct,paper_peak_m,paper_i_pct\n",
            );
            for k in &v.ctrls {
                let mae = v.metric(k, "arch2", si, "mae_m");
                let share = v.metric(k, "arch2", si, "u_dist_share").map(|x| 100.0 * x);
                let peak = v.metric(k, "arch2", si, "peak_m");
                let ip = v.i_pct(k, "arch2", si);
                let (pm, ps, pp, pi) = (
                    v.paper(|p| &p.mae_m, "arch2", k),
                    v.paper(|p| &p.u_dist_share_pct, "arch2", k),
                    v.paper(|p| &p.peak_m, "arch2", k),
                    v.paper(|p| &p.improvement_pct, "arch2", k),
                );
                let _ = writeln!(
                    md,
                    "| {k} | {} ({}) | {} / {} ({} / {}) | {} ({}) | {} % ({} %) |",
                    f(mae, 4),
                    f(pm, 4),
                    f(share.map(|s| 100.0 - s), 1),
                    f(share, 1),
                    f(ps.map(|s| 100.0 - s), 2),
                    f(ps, 2),
                    f(peak, 4),
                    f(pp, 4),
                    f(ip, 1),
                    f(pi, 2)
                );
                let _ = writeln!(
                    t,
                    "{k},{},{},{},{},{},{},{},{},{}",
                    c(mae),
                    c(share.map(|s| 100.0 - s)),
                    c(share),
                    c(peak),
                    c(ip),
                    c(pm),
                    c(ps),
                    c(pp),
                    c(pi)
                );
            }
            md.push('\n');
            csv.push(write_file(
                &out.join(format!("table5_{}.csv", file_part(s))),
                &t,
            )?);
        }
        // Table 6.
        let archs: Vec<&str> = ["arch1", "arch2", "arch12"]
            .into_iter()
            .filter(|a| v.has_arch(a))
            .collect();
        if !archs.is_empty() {
            let _ = writeln!(md, "### Table 6: I% of MAE per architecture (paper)\n");
            let _ = writeln!(
                md,
                "| architecture | {} |\n|---|{}",
                v.ctrls.join(" | "),
                "---|".repeat(v.ctrls.len())
            );
            let mut t = String::from("arch,controller,i_pct,paper_i_pct\n");
            for a in &archs {
                let cells: Vec<String> = v
                    .ctrls
                    .iter()
                    .map(|k| {
                        let ip = v.i_pct(k, a, si);
                        let pi = v.paper(|p| &p.improvement_pct, a, k);
                        let _ = writeln!(t, "{a},{k},{},{}", c(ip), c(pi));
                        format!(
                            "{} % ({})",
                            f(ip, 1),
                            pi.map_or("–".into(), |x| format!("{x:.2} %"))
                        )
                    })
                    .collect();
                let _ = writeln!(md, "| {} | {} |", arch_title(a), cells.join(" | "));
            }
            md.push('\n');
            csv.push(write_file(
                &out.join(format!("table6_{}.csv", file_part(s))),
                &t,
            )?);
        }
    }

    // Table 7: tick time (main scenario, all seeds).
    let archs: Vec<&str> = exp
        .configs
        .iter()
        .map(|c| c.arch.as_str())
        .fold(vec![], |mut a, x| {
            if !a.contains(&x) {
                a.push(x);
            }
            a
        });
    let _ = writeln!(
        md,
        "## Table 7: mean time of one control tick (µs), scenario `{}`\n",
        scen[0]
    );
    let _ = writeln!(
        md,
        "The diagram's share of a tick (output and update phases: trajectory, controller, estimator, network), not the \
         simulated world; measured during the runs above, {} worker threads on this machine, so it varies from run to \
         run. The paper's loop times (in parentheses, converted to µs) were measured in Python on its laptop.\n",
        res.threads
    );
    let _ = writeln!(
        md,
        "| architecture | {} |\n|---|{}",
        v.ctrls.join(" | "),
        "---|".repeat(v.ctrls.len())
    );
    let mut t = String::from("arch,controller,tick_us,paper_loop_us\n");
    for a in &archs {
        let cells: Vec<String> = v
            .ctrls
            .iter()
            .map(|k| {
                let us = v.config(k, a).map(|i| res.cells[i][0].tick_us);
                let pu = v.paper(|p| &p.loop_time_s, a, k).map(|s| s * 1e6);
                let _ = writeln!(t, "{a},{k},{},{}", c(us), c(pu));
                format!("{} ({})", f(us, 2), f(pu, 1))
            })
            .collect();
        let _ = writeln!(md, "| {} | {} |", arch_title(a), cells.join(" | "));
    }
    md.push('\n');
    csv.push(write_file(&out.join("table7.csv"), &t)?);

    // Figures.
    let figs = draw(&v, out)?;
    if !figs.is_empty() {
        let _ = writeln!(md, "## Figures\n");
        let _ = writeln!(
            md,
            "Seed {} of scenario `{}` (the box plot: every seed). Each figure is also in SVG beside the PNG.\n",
            exp.first_seed, scen[0]
        );
        for (title, png) in &figs {
            let rel = png.strip_prefix(out).unwrap_or(png);
            let _ = writeln!(md, "### {title}\n\n![{title}]({})\n", rel.display());
        }
    }
    let report = write_file(&out.join("report.md"), &md)?;
    let mut files = vec![];
    for (_, png) in &figs {
        files.push(png.clone());
        files.push(png.with_extension("svg"));
    }
    Ok(Written {
        report,
        csv,
        figures: files,
    })
}

fn file_part(s: &str) -> String {
    Path::new(s)
        .file_stem()
        .map_or(s.to_string(), |x| x.to_string_lossy().into_owned())
}

/// Writes a fresh `p` (a link planted there is replaced, not followed: [`crate::record::write_fresh`]).
fn write_file(p: &Path, text: &str) -> Result<PathBuf, String> {
    crate::record::write_fresh(p, text.as_bytes())?;
    Ok(p.to_path_buf())
}

/// Draws the experiment's figures; returns (title, PNG path) in order.
fn draw(v: &View, out: &Path) -> Result<Vec<(String, PathBuf)>, String> {
    let exp = &v.loaded.exp;
    let dir = out.join("figures");
    let mut made = vec![];
    // Configurations of one architecture that have a trace, in controller order.
    let of_arch = |a: &str| -> Vec<(String, &crate::campaign::experiment::TraceData)> {
        v.ctrls
            .iter()
            .filter_map(|k| {
                let i = v.config(k, a)?;
                v.res.traces[i].as_ref().map(|t| (k.clone(), t))
            })
            .collect()
    };
    for fig in &exp.figures {
        match fig {
            Figure::Trajectory3d { arch } => {
                let tr = of_arch(arch);
                if tr.is_empty() {
                    continue;
                }
                let mut series = vec![Series3 {
                    label: "reference".into(),
                    points: tr[0]
                        .1
                        .reference
                        .iter()
                        .map(|r| (r[0], r[1], r[2]))
                        .collect(),
                }];
                for (k, t) in &tr {
                    series.push(Series3 {
                        label: k.clone(),
                        points: t.pose.iter().map(|p| (p[0], p[1], p[2])).collect(),
                    });
                }
                let title = format!("3-D trajectory, {}", arch_title(arch));
                let [png, _] = figures::trajectory3d(
                    &dir.join(format!("trajectory3d_{arch}")),
                    &title,
                    &series,
                )?;
                made.push((title, png));
            }
            Figure::Signals { arch } => {
                let tr = of_arch(arch);
                if tr.is_empty() {
                    continue;
                }
                let names = ["x (m)", "y (m)", "z (m)", "ψ (rad)"];
                let panels: Vec<(String, Vec<Series>)> = (0..4)
                    .map(|j| {
                        let mut s = vec![Series {
                            label: "reference".into(),
                            points: tr[0]
                                .1
                                .t
                                .iter()
                                .zip(&tr[0].1.reference)
                                .map(|(t, r)| (*t, r[j]))
                                .collect(),
                        }];
                        for (k, t) in &tr {
                            s.push(Series {
                                label: k.clone(),
                                points: t.t.iter().zip(&t.pose).map(|(t, p)| (*t, p[j])).collect(),
                            });
                        }
                        (names[j].to_string(), s)
                    })
                    .collect();
                let title = format!("x, y, z, ψ against time, {}", arch_title(arch));
                let [png, _] = figures::panels(
                    &dir.join(format!("signals_{arch}")),
                    &title,
                    "t (s)",
                    &panels,
                )?;
                made.push((title, png));
            }
            Figure::ErrorL1 { arch } => {
                let tr = of_arch(arch);
                if tr.is_empty() {
                    continue;
                }
                let s: Vec<Series> = tr
                    .iter()
                    .map(|(k, t)| Series {
                        label: k.clone(),
                        points: t.t.iter().zip(&t.error).map(|(t, e)| (*t, *e)).collect(),
                    })
                    .collect();
                let title = format!("ℓ1 position error, {}", arch_title(arch));
                let [png, _] = figures::lines(
                    &dir.join(format!("error_l1_{arch}")),
                    &title,
                    "t (s)",
                    "ℓ1 error (m)",
                    &s,
                )?;
                made.push((title, png));
            }
            Figure::Composition { arch } => {
                let cats: Vec<String> = v
                    .ctrls
                    .iter()
                    .filter(|k| v.config(k, arch).is_some())
                    .cloned()
                    .collect();
                let dist: Vec<f64> = cats
                    .iter()
                    .map(|k| 100.0 * v.metric(k, arch, 0, "u_dist_share").unwrap_or(0.0))
                    .collect();
                if cats.is_empty() {
                    continue;
                }
                let ctrl: Vec<f64> = dist.iter().map(|d| 100.0 - d).collect();
                let title = format!("Control composition, {}", arch_title(arch));
                let [png, _] = figures::stacked_bars(
                    &dir.join(format!("composition_{arch}")),
                    &title,
                    "share of the control signal (%)",
                    &cats,
                    &[
                        ("u_ctrl (feedback law)".into(), ctrl),
                        ("u_dist (compensation)".into(), dist),
                    ],
                )?;
                made.push((title, png));
            }
            Figure::MaeBox => {
                let groups: Vec<(String, Vec<f64>)> = exp
                    .configs
                    .iter()
                    .enumerate()
                    .map(|(i, cfg)| {
                        (
                            format!("{}\n{}", cfg.controller, short_arch(&cfg.arch)),
                            v.res.cells[i][0]
                                .per_run
                                .iter()
                                .filter_map(|m| num(m, "mae_m"))
                                .collect(),
                        )
                    })
                    .collect();
                let title = format!("MAE per run, scenario {}", v.res.campaign.scenarios[0]);
                let [png, _] = figures::boxplot(&dir.join("mae_box"), &title, "MAE (m)", &groups)?;
                made.push((title, png));
            }
        }
    }
    Ok(made)
}
