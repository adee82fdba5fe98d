//! Flattening: load a diagram file and every subsystem it uses, substitute `$const` references and command-line
//! overrides, and inline subsystems into one flat list of blocks and wires with path ids (`dobc/kf`).
//!
//! A subsystem file exposes its boundary through its `Io` blocks: an `Io` output (a signal entering the subsystem)
//! is an input port of the `Subsystem` block, an `Io` input (a signal leaving it) is an output port. Inlined, each
//! such `Io` block becomes a pass-through, so shapes, units and algebraic loops are checked across the boundary.

mod check;
mod consts;
mod inline;
mod io;
mod limits;
mod part;

use consts::const_hint;
pub use consts::is_const_expr;
use inline::{inline, replace_block};
use limits::{bad_every, canonical, every_of};
pub use limits::{MAX_EVERY, MAX_PART_DEPTH, MAX_PERIOD, MIN_PERIOD};

use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::{Diagram, Endpoint, KindDecl, SolverDecl};
use crate::params::ParamMap;
use crate::shape::Shape;
use crate::source::{SourceFile, Span};
use crate::suggest;
use ron::Value;
use std::path::{Path, PathBuf};

/// Where something was written: file index into [`Flat::files`] and span.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Origin {
    /// Index into [`Flat::files`].
    pub file: usize,
    /// Span in that file.
    pub span: Span,
}

/// Declared ports of an `Io` block.
#[derive(Clone, Debug, PartialEq)]
pub struct IoDecl {
    /// Ports the diagram writes (consumed by the world).
    pub inputs: Vec<(String, Shape)>,
    /// Ports the world writes (read by the diagram).
    pub outputs: Vec<(String, Shape)>,
    /// True for the boundary of an inlined subsystem (a pass-through), false for the top level (an adapter binding).
    pub boundary: bool,
}

/// A block of the flattened diagram.
#[derive(Clone, Debug)]
pub struct FlatBlock {
    /// Full id (`dobc/kf`).
    pub id: String,
    /// Kind name.
    pub kind: String,
    /// Parameters after substitution (without `every`).
    pub params: ParamMap,
    /// Runs every `every` base ticks.
    pub every: u64,
    /// Where its id was written.
    pub origin: Origin,
    /// Folder of the file that declared it.
    pub dir: PathBuf,
    /// For `Io` blocks, their ports.
    pub io: Option<IoDecl>,
}

/// A wire of the flattened diagram.
#[derive(Clone, Debug)]
pub struct FlatWire {
    /// Producer end.
    pub src: Endpoint,
    /// Consumer end.
    pub dst: Endpoint,
    /// Where the source string was written.
    pub src_origin: Origin,
    /// Where the destination string was written.
    pub dst_origin: Origin,
}

/// A subsystem instance, for drawing clusters.
#[derive(Clone, Debug)]
pub struct SubsystemInfo {
    /// Id prefix of its blocks (`dobc`).
    pub prefix: String,
    /// The inner diagram's name.
    pub name: String,
    /// Its file.
    pub file: PathBuf,
}

/// The flattened diagram.
#[derive(Clone, Debug)]
pub struct Flat {
    /// Top-level diagram name.
    pub name: String,
    /// Base period in seconds.
    pub period: f64,
    /// All blocks.
    pub blocks: Vec<FlatBlock>,
    /// All wires.
    pub wires: Vec<FlatWire>,
    /// Probes of the top-level diagram (and of subsystems, with their prefix).
    pub probes: Vec<(String, Origin)>,
    /// For each probe, its name as the user wrote it (with the part's prefix inside a part): the log's column
    /// names, so a probe on a part's port `lp1.y` stays `lp1.y[0]` and not the inner pass-through block's name.
    pub probe_labels: Vec<String>,
    /// Metrics of the top-level diagram.
    pub metrics: Vec<KindDecl>,
    /// Bounds on tunable parameters (`tunable:` of every level, names with their part's prefix), and where each
    /// name was written.
    pub tunable: Vec<(String, crate::diagram::Bounds, Origin)>,
    /// Every file read, the top level first.
    pub files: Vec<SourceFile>,
    /// Where names appear in each of `files` (scanned once, reused by the planner's diagnostics).
    pub locations: Vec<crate::source::Locations>,
    /// Subsystem instances.
    pub subsystems: Vec<SubsystemInfo>,
    /// The top-level diagram's `solver` (parts cannot set one).
    pub solver: crate::diagram::SolverDecl,
    /// Where `solver` was written (the diagram's name when it was not).
    pub solver_origin: Origin,
    /// The solver came from `--set solver=…`, not from the file (its errors then point at no line).
    pub solver_from_set: bool,
}

impl Flat {
    /// Location as a file and span.
    pub fn locate(&self, o: Origin) -> (&SourceFile, Span) {
        (&self.files[o.file], o.span)
    }
    /// A diagnostic anchored at `o`.
    pub fn diag_at(&self, d: Diagnostic, o: Origin) -> Diagnostic {
        let f = &self.files[o.file];
        d.at(f, Some(o.span))
    }
}

/// Overrides from the command line (`--set id.param=value`, `--set const=value`, `--set 'id=Kind(…)'`).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// `(target, value)` pairs in order.
    pub entries: Vec<(String, Value)>,
    /// `--set 'id=Kind(param: value, …)'`: the block `id` replaced by another declaration, its wires kept (applied
    /// before the `id.param` entries, so those can refine it).
    pub blocks: Vec<(String, KindDecl)>,
    /// `--set 'solver=Dopri5(rtol: 1e-8)'`: the diagram's `solver:` field replaced (checked like the field).
    pub solver: Option<SolverDecl>,
}

impl Overrides {
    /// Parses `key=value` strings; values are RON (`0.3`, `[1, 2]`, `"eq4"`); a bare word is taken as a string.
    pub fn parse(items: &[String]) -> Result<Overrides, Diagnostic> {
        let mut o = Overrides::default();
        for it in items {
            let (k, v) = it.split_once('=').ok_or_else(|| {
                Diagnostic::new(Code::BadSet, format!("`--set {it}` has no `=`"))
                    .hint("write `--set block.param=value` or `--set const=value`")
            })?;
            let word = v.trim();
            // `solver=Rk4(step: …)`, `solver=Discrete`: the diagram's solver (a RON variant, capitalised).
            if k.trim() == "solver" && word.starts_with(|c: char| c.is_ascii_uppercase()) {
                let decl = ron::from_str::<SolverDecl>(word).map_err(|e| {
                    Diagnostic::new(
                        Code::BadSet,
                        format!("`--set {it}`: not a solver: {e}"),
                    )
                    .hint("e.g. `--set 'solver=Rk4(step: 0.0005)'`, `--set 'solver=Dopri5(rtol: 1e-8, atol: 1e-10)'` or `--set solver=Discrete`")
                })?;
                o.solver = Some(decl);
                continue;
            }
            // `Kind(…)`: a whole block declaration (a kind name starts with a capital letter, as in a diagram).
            if word.starts_with(|c: char| c.is_ascii_uppercase()) && word.contains('(') {
                let decl = ron::from_str::<KindDecl>(word).map_err(|e| {
                    Diagnostic::new(
                        Code::BadSet,
                        format!("`--set {it}`: the block declaration is not valid RON: {e}"),
                    )
                    .hint("write it as in a diagram, e.g. `--set 'traj=Lissajous(omega: [0.4, 0.8, 0.0])'`")
                })?;
                o.blocks.push((k.trim().to_string(), decl));
                continue;
            }
            let bare = word.starts_with(|c: char| c.is_alphabetic())
                && word.chars().all(|c| c.is_alphanumeric() || c == '_')
                && !["true", "false", "inf", "NaN"].contains(&word);
            let value = match ron::from_str::<Value>(word) {
                // A bare word (`--set ctrl.mode=eq4`) is a string, not a RON unit struct.
                _ if bare => Value::String(word.into()),
                Ok(v) => v,
                Err(e) => {
                    return Err(Diagnostic::new(
                        Code::BadSet,
                        format!("`--set {it}`: the value is not valid RON: {e}"),
                    )
                    .hint("numbers as `0.3`, lists as `[1, 2]`, strings as `\"eq4\"`"));
                }
            };
            o.entries.push((k.trim().to_string(), value));
        }
        Ok(o)
    }
}

struct Ctx {
    out: Flat,
    diags: Vec<Diagnostic>,
    stack: Vec<PathBuf>,
    /// `--set sub.CONST=value` overrides (key, value), applied to a part's constants when it is inlined.
    part_sets: Vec<(String, Value)>,
    /// Keys of `part_sets` that named a part's constant (the others are block parameters).
    used_part_sets: Vec<String>,
}

/// Loads `path` and every subsystem it uses into a flat diagram. Returns every problem found on the way.
pub fn load(path: &Path, overrides: &Overrides) -> Result<Flat, Vec<Diagnostic>> {
    let text = match crate::files::read_text(path) {
        Ok(t) => t,
        Err(e) => {
            return Err(vec![Diagnostic::new(
                Code::FileUnreadable,
                format!("cannot read diagram `{}`: {e}", path.display()),
            )
            .hint(
                "check the path; diagrams are `.ron` files, e.g. graphs/standalone/rlqr.ron",
            )]);
        }
    };
    load_str(path, &text, overrides)
}

/// Like [`load`], with the top-level text given (subsystem files are still read from disk, relative to `path`).
pub fn load_str(path: &Path, text: &str, overrides: &Overrides) -> Result<Flat, Vec<Diagnostic>> {
    let src = SourceFile::new(path, text);
    let mut d = Diagram::parse(src).map_err(|e| vec![e])?;
    if let Some(s) = overrides.solver {
        d.solver = s;
    }
    let mut cx = Ctx {
        out: Flat {
            name: d.name.clone(),
            period: d.period,
            blocks: vec![],
            wires: vec![],
            probes: vec![],
            probe_labels: vec![],
            metrics: d.metrics.clone(),
            tunable: vec![],
            files: vec![],
            locations: vec![],
            subsystems: vec![],
            solver: d.solver,
            solver_origin: Origin {
                file: 0,
                span: d
                    .locations
                    .field("solver")
                    .or(d.locations.field("name"))
                    .unwrap_or_default(),
            },
            solver_from_set: overrides.solver.is_some(),
        },
        diags: vec![],
        stack: vec![canonical(path)],
        part_sets: overrides
            .entries
            .iter()
            .filter(|(k, _)| k.contains('.'))
            .cloned()
            .collect(),
        used_part_sets: vec![],
    };
    check_header(&mut cx, &d);
    let consts = top_consts(&mut cx, &d, overrides);
    inline(&mut cx, d, consts, "", 1);
    for (id, decl) in &overrides.blocks {
        replace_block(&mut cx, id, decl);
    }
    set_block_params(&mut cx, overrides);
    if cx.diags.is_empty() {
        Ok(cx.out)
    } else {
        Err(cx.diags)
    }
}

/// The top level's `period` and `solver`, checked.
fn check_header(cx: &mut Ctx, d: &Diagram) {
    if !(d.period.is_finite() && (MIN_PERIOD..=MAX_PERIOD).contains(&d.period)) {
        cx.diags.push(
            Diagnostic::new(
                Code::BadPeriod,
                format!(
                    "`period` must be a positive number of seconds, got {} (accepted: {MIN_PERIOD} to {MAX_PERIOD} s)",
                    d.period
                ),
            )
            .hint("e.g. `period: 0.01` for 100 Hz")
            .at(&d.source, d.locations.field("period")),
        );
    }
    if let Err(m) = d.solver.check() {
        let d0 = Diagnostic::new(Code::BadSolver, format!("`solver`: {m}"))
            .hint("e.g. `solver: Rk4(step: 0.001)` or `solver: Dopri5(rtol: 1e-8, atol: 1e-10)`");
        cx.diags.push(if cx.out.solver_from_set {
            Diagnostic::new(Code::BadSolver, format!("`--set solver=…`: {m}"))
                .hint("e.g. `--set 'solver=Rk4(step: 0.001)'`")
        } else {
            d0.at(&d.source, d.locations.field("solver"))
        });
    }
}

/// The top level's constants with the `--set NAME=value` overrides (names without a dot) applied.
fn top_consts(cx: &mut Ctx, d: &Diagram, overrides: &Overrides) -> Vec<(String, Value)> {
    // Top-level consts with --set overrides of names without a dot.
    let mut consts = d.consts.clone();
    for (k, v) in &overrides.entries {
        if !k.contains('.') {
            match consts.iter_mut().find(|(n, _)| n == k) {
                Some(c) => c.1 = v.clone(),
                None => cx.diags.push(
                    Diagnostic::new(
                        Code::BadSet,
                        format!("`--set {k}=…`: the diagram has no constant `{k}`"),
                    )
                    .hint(if d.blocks.iter().any(|b| b.id == *k) {
                        format!("`{k}` is a block: set a parameter (`--set {k}.PARAM=…`) or replace it (`--set '{k}=Kind(…)'`)")
                    } else {
                        const_hint(k, &consts)
                    }),
                ),
            }
        }
    }
    consts
}

/// `--set id.param=value` on the flat blocks (those that set a part's constant were applied when it was inlined).
fn set_block_params(cx: &mut Ctx, overrides: &Overrides) {
    // Block parameter overrides `id.param=value`, on full flat ids (those that set a part's constant are done).
    for (k, v) in &overrides.entries {
        if cx.used_part_sets.contains(k) {
            continue;
        }
        if let Some((id, param)) = k.rsplit_once('.') {
            match cx.out.blocks.iter_mut().find(|b| b.id == id) {
                Some(b) if param == "every" => match every_of(v) {
                    Some(e) => b.every = e,
                    None => cx.diags.push(bad_every(&format!("`--set {k}`"), v)),
                },
                Some(b) => b.params.set(param, v.clone()),
                None if cx.out.subsystems.iter().any(|sub| sub.prefix == id) => {
                    cx.diags.push(
                        Diagnostic::new(
                            Code::BadSet,
                            format!("`--set {k}=…`: the part `{id}` has no constant `{param}`"),
                        )
                        .hint(format!(
                            "`--set {id}.NAME` sets one of the part's `consts`; `--set {id}/BLOCK.PARAM` a parameter of one of its blocks"
                        )),
                    );
                }
                None => {
                    let ids: Vec<&str> = cx.out.blocks.iter().map(|b| b.id.as_str()).collect();
                    let hint = match suggest::closest(id, ids.iter().copied()) {
                        Some(s) => format!("did you mean `{s}.{param}`?"),
                        None => "use a block id of the diagram (inner blocks as `sub/id`)".into(),
                    };
                    cx.diags.push(
                        Diagnostic::new(
                            Code::BadSet,
                            format!("`--set {k}=…`: the diagram has no block `{id}`"),
                        )
                        .hint(hint),
                    );
                }
            }
        }
    }
}
