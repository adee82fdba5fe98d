//! Flattening: load a diagram file and every subsystem it uses, substitute `$const` references and command-line
//! overrides, and inline subsystems into one flat list of blocks and wires with path ids (`dobc/kf`).
//!
//! A subsystem file exposes its boundary through its `Io` blocks: an `Io` output (a signal entering the subsystem)
//! is an input port of the `Subsystem` block, an `Io` input (a signal leaving it) is an output port. Inlined, each
//! such `Io` block becomes a pass-through, so shapes, units and algebraic loops are checked across the boundary.

use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::{Diagram, KindDecl};
use crate::params::ParamMap;
use crate::shape::Shape;
use crate::source::{Locations, SourceFile, Span};
use crate::suggest;
use ron::Value;
use std::path::{Path, PathBuf};

/// A wire end: `block.port`, optionally with an element selection `[i]` or `[a..b]` (sources only).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    /// Full block id.
    pub block: String,
    /// Port name.
    pub port: String,
    /// Selected element range `start..end`, if any.
    pub sel: Option<(usize, usize)>,
}

impl Endpoint {
    /// Parses `block.port`, `block.port[i]` or `block.port[a..b]`.
    pub fn parse(s: &str) -> Result<Endpoint, String> {
        let (base, sel) = match s.find('[') {
            Some(i) => {
                let inner = s[i..]
                    .strip_prefix('[')
                    .and_then(|r| r.strip_suffix(']'))
                    .ok_or_else(|| {
                        format!("`{s}`: an element selection is written `[i]` or `[a..b]`")
                    })?;
                let sel = if let Some((a, b)) = inner.split_once("..") {
                    if b.trim().is_empty() || a.trim().is_empty() {
                        return Err(format!(
                            "`{s}`: the range needs a start and an end, e.g. `[0..2]` (end exclusive)"
                        ));
                    }
                    let a: usize = a
                        .trim()
                        .parse()
                        .map_err(|_| format!("`{s}`: bad start index `{a}`"))?;
                    let b: usize = b
                        .trim()
                        .parse()
                        .map_err(|_| format!("`{s}`: bad end index `{b}`"))?;
                    if b <= a {
                        return Err(format!(
                            "`{s}`: the range `{a}..{b}` is empty (the end is exclusive)"
                        ));
                    }
                    (a, b)
                } else {
                    let a: usize = inner
                        .trim()
                        .parse()
                        .map_err(|_| format!("`{s}`: bad index `{inner}`"))?;
                    (a, a + 1)
                };
                (&s[..i], Some(sel))
            }
            None => (s, None),
        };
        let (block, port) = base
            .rsplit_once('.')
            .ok_or_else(|| format!("`{s}` is not of the form `block.port`"))?;
        if block.is_empty() || port.is_empty() {
            return Err(format!("`{s}` is not of the form `block.port`"));
        }
        Ok(Endpoint {
            block: block.to_string(),
            port: port.to_string(),
            sel,
        })
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.block, self.port)?;
        match self.sel {
            Some((a, b)) if b == a + 1 => write!(f, "[{a}]"),
            Some((a, b)) => write!(f, "[{a}..{b}]"),
            None => Ok(()),
        }
    }
}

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
    /// Every file read, the top level first.
    pub files: Vec<SourceFile>,
    /// Where names appear in each of `files` (scanned once, reused by the planner's diagnostics).
    pub locations: Vec<crate::source::Locations>,
    /// Subsystem instances.
    pub subsystems: Vec<SubsystemInfo>,
    /// The top-level diagram's `solver` (parts cannot set one).
    pub solver: crate::solver::SolverDecl,
    /// Where `solver` was written (the diagram's name when it was not).
    pub solver_origin: Origin,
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
    let d = Diagram::parse(src).map_err(|e| vec![e])?;
    let mut cx = Ctx {
        out: Flat {
            name: d.name.clone(),
            period: d.period,
            blocks: vec![],
            wires: vec![],
            probes: vec![],
            probe_labels: vec![],
            metrics: d.metrics.clone(),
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
        cx.diags.push(
            Diagnostic::new(Code::BadSolver, format!("`solver`: {m}"))
                .hint(
                    "e.g. `solver: Rk4(step: 0.001)` or `solver: Dopri5(rtol: 1e-8, atol: 1e-10)`",
                )
                .at(&d.source, d.locations.field("solver")),
        );
    }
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
    inline(&mut cx, d, consts, "", 1);
    for (id, decl) in &overrides.blocks {
        replace_block(&mut cx, id, decl);
    }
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
    if cx.diags.is_empty() {
        Ok(cx.out)
    } else {
        Err(cx.diags)
    }
}

/// `--set 'id=Kind(…)'`: gives the flat block `id` another kind and parameters; its wires, probes and `every` stay
/// (an `every` among the new parameters replaces it). The planner then checks the new block against its wires like
/// any other, so a replacement without the ports the wires use is a located error there.
fn replace_block(cx: &mut Ctx, id: &str, decl: &KindDecl) {
    let set = format!("--set {id}={}(…)", decl.kind);
    let refuse =
        |msg: String, hint: &str| Diagnostic::new(Code::BadSet, msg).hint(hint.to_string());
    if matches!(decl.kind.as_str(), "Subsystem" | "Io") {
        cx.diags.push(refuse(
            format!("`{set}`: a `{}` cannot be put in from the command line", decl.kind),
            "replace a block by another block kind; to swap a part, give the diagram a constant for its `file` and `--set` that",
        ));
        return;
    }
    let Some(b) = cx.out.blocks.iter_mut().find(|b| b.id == id) else {
        let hint = if cx.out.subsystems.iter().any(|sub| sub.prefix == id) {
            "this is a part: replace one of its blocks (`--set 'part/block=Kind(…)'`)".to_string()
        } else {
            let ids: Vec<&str> = cx.out.blocks.iter().map(|b| b.id.as_str()).collect();
            match suggest::closest(id, ids.iter().copied()) {
                Some(s) => format!("did you mean `{s}`?"),
                None => "use a block id of the diagram (inner blocks as `sub/id`)".into(),
            }
        };
        cx.diags.push(refuse(
            format!("`{set}`: the diagram has no block `{id}`"),
            &hint,
        ));
        return;
    };
    if b.io.is_some() {
        cx.diags.push(refuse(
            format!("`{set}`: `{id}` is an `Io` block, the diagram's boundary"),
            "the boundary is chosen with `--io`; replace a computing block",
        ));
        return;
    }
    let mut params = decl.params.clone();
    if let Some(v) = params.remove("every") {
        match every_of(&v) {
            Some(e) => b.every = e,
            None => {
                cx.diags.push(bad_every(&format!("`{set}`"), &v));
                return;
            }
        }
    }
    b.kind = decl.kind.clone();
    b.params = params;
}

/// Deepest nesting of parts accepted (the flattener recurses once per level; thousands would overflow the stack).
pub const MAX_PART_DEPTH: usize = 64;

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

fn const_hint(name: &str, consts: &[(String, Value)]) -> String {
    let names: Vec<&str> = consts.iter().map(|(n, _)| n.as_str()).collect();
    match suggest::closest(name, names.iter().copied()) {
        Some(s) => format!(
            "did you mean `{s}`? declared constants: {}",
            names.join(", ")
        ),
        None if names.is_empty() => "declare it in `consts: { \"name\": value }`".into(),
        None => format!("declared constants: {}", names.join(", ")),
    }
}

/// Largest accepted `every`, in base ticks (a part's `every` times its blocks' own included): a run has at most 10⁹
/// ticks (the runtime's `MAX_TICKS`), so a block slowed down further would never run after its first tick.
pub const MAX_EVERY: u64 = 999_999_999;

/// The largest `every` and why, as the messages state it.
fn every_limit() -> String {
    format!(
        "the largest is {MAX_EVERY}: a run has at most 10⁹ ticks, so a block slowed down further would run only on the first tick"
    )
}

/// "`what`: `every` must be a positive integer, got `v` (the limit)": the one wording of a bad `every`, in a
/// diagram or from the command line.
fn bad_every(what: &str, v: &Value) -> Diagnostic {
    Diagnostic::new(
        Code::BadEvery,
        format!(
            "{what}: `every` must be a positive integer, got `{}` ({})",
            show(v),
            every_limit()
        ),
    )
}

fn every_of(v: &Value) -> Option<u64> {
    match v {
        Value::Number(n) => {
            let f = n.into_f64();
            (f.fract() == 0.0 && (1.0..=MAX_EVERY as f64).contains(&f)).then_some(f as u64)
        }
        _ => None,
    }
}

/// Smallest accepted base period (1 µs): below it a run of any useful length has more ticks than memory.
pub const MIN_PERIOD: f64 = 1e-6;
/// Largest accepted base period (1 h): the simulated world integrates in 1 ms steps within a period.
pub const MAX_PERIOD: f64 = 3600.0;

/// Parameters where ±inf means "no limit" (saturation and integrator bounds); NaN is still caught by the block.
const ALLOWS_INFINITE: &[&str] = &["lower", "upper"];

fn join(prefix: &str, id: &str) -> String {
    if prefix.is_empty() {
        id.to_string()
    } else {
        format!("{prefix}/{id}")
    }
}

/// Replaces `"$name"` strings by constants, reporting undefined ones; also reports non-finite numbers.
fn substitute(
    v: &mut Value,
    consts: &[(String, Value)],
    undefined: &mut Vec<String>,
    nonfinite: &mut bool,
) {
    match v {
        Value::String(s) if s.starts_with('$') => match consts.iter().find(|(n, _)| n == &s[1..]) {
            Some((_, c)) => *v = c.clone(),
            None => undefined.push(s.clone()),
        },
        Value::Number(n) if !n.into_f64().is_finite() => *nonfinite = true,
        Value::Seq(items) => items
            .iter_mut()
            .for_each(|i| substitute(i, consts, undefined, nonfinite)),
        Value::Map(m) => {
            for (_, i) in m.iter_mut() {
                substitute(i, consts, undefined, nonfinite);
            }
        }
        Value::Option(Some(b)) => substitute(b, consts, undefined, nonfinite),
        _ => {}
    }
}

/// Whether string constant `s` is an expression (`"2*sqrt($kp)"`, `"-$m"`): it refers to a constant (`$` then a
/// letter or `_`) and is not a bare reference `"$name"` (which keeps its value, a list included). Any other string
/// stays a string: a file path, a trajectory name or a date is never read as arithmetic, and a string that looks
/// like an expression but is broken is reported rather than kept as text.
pub fn is_const_expr(s: &str) -> bool {
    let refers = s.char_indices().any(|(i, c)| {
        c == '$' && s[i + 1..].starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
    });
    let bare = s.strip_prefix('$').is_some_and(crate::expr::is_name);
    refers && !bare
}

/// The value of expression constant `name` = `src` over the numeric constants `before` it, once at load; a
/// `bad-expr` diagnostic located at the offending character of the string when it does not evaluate (the value
/// is then NaN, so the load fails whatever uses it).
fn const_expr(
    cx: &mut Ctx,
    d: &Diagram,
    name: &str,
    src: &str,
    before: &[(String, Value)],
) -> Value {
    let numbers: std::collections::BTreeMap<String, f64> = before
        .iter()
        .filter_map(|(n, v)| match v {
            Value::Number(x) => Some((format!("${n}"), x.into_f64())),
            _ => None,
        })
        .collect();
    let e = match crate::expr::eval_const(src, &numbers) {
        Ok(x) => return Value::Number(ron::Number::F64(x.into())),
        Err(e) => e,
    };
    let mut message = e.message;
    // A constant that exists but is not a number (a list, a string) is not "unknown".
    if let Some(n) = message
        .strip_prefix("unknown constant `$")
        .and_then(|m| m.strip_suffix('`'))
    {
        if before.iter().any(|(k, _)| k == n) {
            message = format!("constant `${n}` is not a single number");
        }
    }
    let literal = d.locations.konst_string(name, src);
    // The character itself when the literal is written without escapes (its bytes are the value's), else the string.
    let span = literal.map(|l| {
        let text = d.source.text.get(l.offset + 1..l.offset + l.len - 1);
        if text == Some(src) {
            let at = src
                .char_indices()
                .nth(e.col - 1)
                .map_or(src.len(), |(i, _)| i);
            Span {
                offset: l.offset + 1 + at,
                len: src[at..].chars().next().map_or(0, char::len_utf8),
            }
        } else {
            l
        }
    });
    cx.diags.push(
        Diagnostic::new(
            Code::BadExpr,
            format!(
                "constant `{name}`, column {}: {message}{}",
                e.col,
                crate::expr::caret(src, e.col)
            ),
        )
        .hint(format!(
            "{}; an expression constant may use the numeric constants declared before it",
            e.hint
        ))
        .at(&d.source, span.or(d.locations.konst(name))),
    );
    Value::Number(ron::Number::F64(f64::NAN.into()))
}

fn inline(
    cx: &mut Ctx,
    mut d: Diagram,
    consts: Vec<(String, Value)>,
    prefix: &str,
    every_mult: u64,
) {
    let file = cx.out.files.len();
    cx.out.files.push(d.source.clone());
    // Filled at the end (moved, not cloned): subsystems inlined meanwhile take the next indices.
    cx.out.locations.push(Locations::default());
    let dir = d
        .source
        .path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let origin_of = |span: Option<Span>| Origin {
        file,
        span: span.unwrap_or_default(),
    };
    // Consts may themselves refer to earlier consts.
    let mut resolved: Vec<(String, Value)> = Vec::new();
    for (name, v) in consts {
        let mut v = v;
        if let Value::String(src) = &v {
            if is_const_expr(src) {
                let v = const_expr(cx, &d, &name, src, &resolved);
                resolved.push((name, v));
                continue;
            }
        }
        let mut undef = vec![];
        let mut nf = false;
        substitute(&mut v, &resolved, &mut undef, &mut nf);
        for u in undef {
            cx.diags.push(
                Diagnostic::new(
                    Code::UndefinedConst,
                    format!("constant `{name}` refers to undefined constant `{u}`"),
                )
                .hint(const_hint(&u[1..], &resolved))
                .at(&d.source, d.locations.konst(&name)),
            );
        }
        resolved.push((name, v));
    }
    let mut seen: std::collections::HashSet<&str> = std::collections::HashSet::new();
    let mut subsystem_ids: Vec<String> = Vec::new();
    let mut boundary_ids: Vec<String> = Vec::new();
    // The declarations are moved into the flat blocks, not cloned (one parameter map per block).
    let (ids, decls): (Vec<String>, Vec<crate::diagram::KindDecl>) = std::mem::take(&mut d.blocks)
        .into_iter()
        .map(|b| (b.id, b.decl))
        .unzip();
    for (b_id, decl) in ids.iter().zip(decls) {
        let span = d.block_span(b_id);
        if seen.contains(b_id.as_str()) {
            cx.diags.push(
                Diagnostic::new(
                    Code::DuplicateBlock,
                    format!("block id `{}` is declared twice", b_id),
                )
                .hint("block ids must be unique within a diagram; rename one of them")
                .at(&d.source, nth_block_span(&d, b_id, 2)),
            );
            continue;
        }
        seen.insert(b_id);
        if b_id.is_empty() || b_id.contains(['.', '/', '[', ']', ' ', ':']) {
            cx.diags.push(
                Diagnostic::new(
                    Code::BadBlockId,
                    format!("block id `{}` is not usable in wires", b_id),
                )
                .hint("use letters, digits, `_` and `-` only (no `.`, `/`, `[`, spaces)")
                .at(&d.source, span),
            );
            continue;
        }
        let mut params = decl.params;
        let mut undef = vec![];
        let mut nonfinite_params = vec![];
        for (k, v) in params.entries.iter_mut() {
            let mut nonfinite = false;
            substitute(v, &resolved, &mut undef, &mut nonfinite);
            if nonfinite {
                nonfinite_params.push(k.clone());
            }
        }
        for u in &undef {
            cx.diags.push(
                Diagnostic::new(
                    Code::UndefinedConst,
                    format!("block `{}` uses undefined constant `{u}`", b_id),
                )
                .hint(const_hint(&u[1..], &resolved))
                .at(&d.source, d.locations.string_in_block(b_id, u).or(span)),
            );
        }
        for k in nonfinite_params
            .iter()
            .filter(|k| !ALLOWS_INFINITE.contains(&k.as_str()))
        {
            cx.diags.push(
                Diagnostic::new(
                    Code::NonFiniteParam,
                    format!(
                        "block `{}`: parameter `{k}` contains NaN or an infinite number",
                        b_id
                    ),
                )
                .hint("parameters must be finite numbers")
                .at(&d.source, d.locations.param(b_id, k)),
            );
        }
        let own = match params.remove("every") {
            None => 1,
            Some(v) => match every_of(&v) {
                Some(e) => e,
                None => {
                    cx.diags.push(
                        bad_every(&format!("block `{b_id}`"), &v)
                        .hint("`every: N` runs the block on every N-th base tick and holds its outputs in between")
                        .at(&d.source, d.locations.param(b_id, "every")),
                    );
                    1
                }
            },
        };
        // Inside parts each `every` multiplies the part's: the product has the same limit (and cannot overflow).
        let every = match own.checked_mul(every_mult).filter(|&e| e <= MAX_EVERY) {
            Some(e) => e,
            None => {
                cx.diags.push(
                    Diagnostic::new(
                        Code::BadEvery,
                        format!(
                            "block `{b_id}`: `every: {own}` in a part that runs every {every_mult} base ticks is every {} base ticks ({})",
                            u128::from(own) * u128::from(every_mult),
                            every_limit()
                        ),
                    )
                    .hint("lower this block's `every` or the `every` of the part that contains it")
                    .at(&d.source, d.locations.param(b_id, "every")),
                );
                every_mult
            }
        };
        let id = join(prefix, b_id);
        match decl.kind.as_str() {
            "Subsystem" => {
                subsystem_ids.push(b_id.clone());
                inline_subsystem(cx, &d, b_id, &id, params, every, file);
            }
            "Io" if !prefix.is_empty() => match io_decl(&params, false) {
                // A part's boundary: one pass-through per port (`sub/io:u`), so that the algebraic-loop check sees
                // each exposed signal on its own and no false loop closes through the boundary.
                Ok(io) => {
                    boundary_ids.push(id.clone());
                    let ports = io
                        .outputs
                        .iter()
                        .map(|p| (false, p))
                        .chain(io.inputs.iter().map(|p| (true, p)));
                    for (leaving, (name, shape)) in ports {
                        let one = vec![(name.clone(), *shape)];
                        cx.out.blocks.push(FlatBlock {
                            id: format!("{id}:{name}"),
                            kind: "Io".into(),
                            params: ParamMap::default(),
                            every: 1,
                            origin: origin_of(span),
                            dir: dir.clone(),
                            io: Some(IoDecl {
                                inputs: if leaving { one.clone() } else { vec![] },
                                outputs: if leaving { vec![] } else { one },
                                boundary: true,
                            }),
                        });
                    }
                }
                Err(e) => cx
                    .diags
                    .push(e.at(&d.source, d.locations.block(b_id).map(|l| l.body).or(span))),
            },
            "Io" => match io_decl(&params, prefix.is_empty()) {
                Ok(io) => cx.out.blocks.push(FlatBlock {
                    id,
                    kind: "Io".into(),
                    params: ParamMap::default(),
                    every: 1,
                    origin: origin_of(span),
                    dir: dir.clone(),
                    io: Some(io),
                }),
                Err(e) => cx
                    .diags
                    .push(e.at(&d.source, d.locations.block(b_id).map(|l| l.body).or(span))),
            },
            kind => cx.out.blocks.push(FlatBlock {
                id,
                kind: kind.to_string(),
                params,
                every,
                origin: origin_of(span),
                dir: dir.clone(),
                io: None,
            }),
        }
    }
    for (k, (s, t)) in d.wires.iter().enumerate() {
        let (ss, ts) = d.locations.wires.get(k).copied().unwrap_or_default();
        let so = origin_of(Some(ss));
        let to = origin_of(Some(ts));
        let src = Endpoint::parse(s);
        let dst = Endpoint::parse(t);
        match (src, dst) {
            (Ok(mut src), Ok(mut dst)) => {
                if dst.sel.is_some() {
                    cx.diags.push(
                        Diagnostic::new(
                            Code::BadEndpoint,
                            format!("`{t}`: element selection is only allowed on the source"),
                        )
                        .hint("select on the producer (`a.y[0..2]`) and wire it to a whole input")
                        .at(&d.source, Some(ts)),
                    );
                    continue;
                }
                resolve_subsystem_end(&mut src, &subsystem_ids, prefix, &cx.out);
                resolve_subsystem_end(&mut dst, &subsystem_ids, prefix, &cx.out);
                for e in [&mut src, &mut dst] {
                    if boundary_ids.contains(&e.block) {
                        e.block = format!("{}:{}", e.block, e.port);
                    }
                }
                cx.out.wires.push(FlatWire {
                    src,
                    dst,
                    src_origin: so,
                    dst_origin: to,
                });
            }
            (a, b) => {
                for (e, sp) in [(a.err(), ss), (b.err(), ts)] {
                    if let Some(e) = e {
                        cx.diags.push(
                            Diagnostic::new(Code::BadEndpoint, e)
                                .hint("wires are written `(\"source_block.output\", \"dest_block.input\")`")
                                .at(&d.source, Some(sp)),
                        );
                    }
                }
            }
        }
    }
    for (k, p) in d.probes.iter().enumerate() {
        let sp = d.locations.probes.get(k).copied();
        match Endpoint::parse(p) {
            Ok(mut e) => {
                let label = if prefix.is_empty() {
                    p.clone()
                } else {
                    format!("{prefix}/{p}")
                };
                cx.out.probe_labels.push(label);
                resolve_subsystem_end(&mut e, &subsystem_ids, prefix, &cx.out);
                if boundary_ids.contains(&e.block) {
                    e.block = format!("{}:{}", e.block, e.port);
                }
                cx.out.probes.push((e.to_string(), origin_of(sp)));
            }
            Err(e) => cx.diags.push(
                Diagnostic::new(Code::BadEndpoint, e)
                    .hint("probes are written `\"block.port\"`, optionally with `[i]` or `[a..b]`")
                    .at(&d.source, sp),
            ),
        }
    }
    cx.out.locations[file] = d.locations;
}

/// Rewrites `sub.port` (a subsystem's exposed port) to the inlined boundary block `sub/io.port`, and prefixes ids.
fn resolve_subsystem_end(e: &mut Endpoint, subsystems: &[String], prefix: &str, out: &Flat) {
    if subsystems.contains(&e.block) {
        let inner = join(prefix, &e.block);
        let found = out.blocks.iter().find(|b| {
            b.id.starts_with(&format!("{inner}/"))
                && !b.id[inner.len() + 1..].contains('/')
                && b.io.as_ref().is_some_and(|io| {
                    io.inputs
                        .iter()
                        .chain(io.outputs.iter())
                        .any(|(n, _)| n == &e.port)
                })
        });
        e.block = match found {
            Some(b) => b.id.clone(),
            // Left pointing at the subsystem itself; the planner reports the unknown port with the exposed list.
            None => inner,
        };
    } else {
        e.block = join(prefix, &e.block);
    }
}

fn nth_block_span(d: &Diagram, id: &str, n: usize) -> Option<Span> {
    d.locations
        .blocks
        .iter()
        .filter(|b| b.id == id)
        .nth(n - 1)
        .map(|b| b.id_span)
}

fn show(v: &Value) -> String {
    ron::to_string(v).unwrap_or_else(|_| "?".into())
}

fn io_decl(p: &ParamMap, top: bool) -> Result<IoDecl, Diagnostic> {
    let mut io = IoDecl {
        inputs: vec![],
        outputs: vec![],
        boundary: !top,
    };
    for (k, v) in &p.entries {
        let list = match k.as_str() {
            "inputs" => &mut io.inputs,
            "outputs" => &mut io.outputs,
            other => {
                return Err(Diagnostic::new(
                    Code::UnknownParam,
                    format!("unknown parameter `{other}` of `Io`"),
                )
                .hint("`Io` takes `inputs: {\"name\": size}` and `outputs: {\"name\": size}`"));
            }
        };
        let Value::Map(m) = v else {
            return Err(Diagnostic::new(
                Code::BadParam,
                format!("`Io.{k}` must be a map `{{\"name\": size}}`"),
            )
            .hint("e.g. `outputs: {\"pose\": 4, \"vel\": 4}`"));
        };
        for (name, size) in m.iter() {
            let Value::String(name) = name else {
                return Err(Diagnostic::new(
                    Code::BadParam,
                    format!("`Io.{k}`: port names must be strings"),
                ));
            };
            let shape = match size {
                Value::Number(n)
                    if n.into_f64() >= 1.0
                        && n.into_f64().fract() == 0.0
                        && n.into_f64() <= crate::block::MAX_WIDTH as f64 =>
                {
                    Shape::vector(n.into_f64() as usize)
                }
                Value::Seq(rc) if rc.len() == 2 => match (&rc[0], &rc[1]) {
                    (Value::Number(r), Value::Number(c))
                        if r.into_f64() >= 1.0
                            && c.into_f64() >= 1.0
                            && r.into_f64().fract() == 0.0
                            && c.into_f64().fract() == 0.0
                            && r.into_f64() * c.into_f64() <= crate::block::MAX_WIDTH as f64 =>
                    {
                        Shape::matrix(r.into_f64() as usize, c.into_f64() as usize)
                    }
                    _ => return Err(bad_size(k, name)),
                },
                _ => return Err(bad_size(k, name)),
            };
            list.push((name.clone(), shape));
        }
    }
    Ok(io)
}

fn bad_size(k: &str, name: &str) -> Diagnostic {
    Diagnostic::new(
        Code::BadParam,
        format!(
            "`Io.{k}`: the size of `{name}` must be a positive integer or [rows, cols], at most {} elements",
            crate::block::MAX_WIDTH
        ),
    )
    .hint("e.g. `\"pose\": 4`")
}

fn inline_subsystem(
    cx: &mut Ctx,
    d: &Diagram,
    local_id: &str,
    id: &str,
    mut p: ParamMap,
    every: u64,
    file: usize,
) {
    let span = d.block_span(local_id);
    let Some(Value::String(rel)) = p.remove("file") else {
        cx.diags.push(
            Diagnostic::new(
                Code::BadParam,
                format!("subsystem `{local_id}` needs `file: \"path/to/part.ron\"`"),
            )
            .hint("the path is relative to this diagram's folder")
            .at(&d.source, span),
        );
        return;
    };
    let inner_params = match p.remove("params") {
        None => vec![],
        Some(Value::Map(m)) => m
            .into_iter()
            .filter_map(|(k, v)| match k {
                Value::String(k) => Some((k, v)),
                _ => None,
            })
            .collect(),
        Some(_) => {
            cx.diags.push(
                Diagnostic::new(
                    Code::BadParam,
                    format!("subsystem `{local_id}`: `params` must be a map"),
                )
                .hint("e.g. `params: {\"alpha\": 0.25}` overrides the part's constants")
                .at(&d.source, d.locations.param(local_id, "params")),
            );
            vec![]
        }
    };
    for (k, _) in &p.entries {
        cx.diags.push(
            Diagnostic::new(
                Code::UnknownParam,
                format!("unknown parameter `{k}` of subsystem `{local_id}`"),
            )
            .hint("`Subsystem` takes `file`, `params` and `every`")
            .at(&d.source, d.locations.param(local_id, k)),
        );
    }
    let dir = d
        .source
        .path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let path = dir.join(&rel);
    let canon = canonical(&path);
    let file_span = d.locations.string_in_block(local_id, &rel).or(span);
    if cx.stack.len() > MAX_PART_DEPTH {
        cx.diags.push(
            Diagnostic::new(
                Code::SubsystemDepth,
                format!(
                    "subsystem `{local_id}` is nested {} parts deep, more than the limit of {MAX_PART_DEPTH}",
                    cx.stack.len()
                ),
            )
            .hint("flatten the chain of parts: a part may use parts, up to 64 levels")
            .at(&d.source, file_span),
        );
        return;
    }
    if cx.stack.contains(&canon) {
        let chain: Vec<String> = cx
            .stack
            .iter()
            .chain(std::iter::once(&canon))
            .map(|p| {
                p.file_name()
                    .map_or_else(|| p.display().to_string(), |f| f.to_string_lossy().into())
            })
            .collect();
        cx.diags.push(
            Diagnostic::new(
                Code::SubsystemCycle,
                format!(
                    "subsystem `{local_id}` includes itself: {}",
                    chain.join(" → ")
                ),
            )
            .hint("a part cannot contain itself, directly or through other parts")
            .at(&d.source, file_span),
        );
        return;
    }
    let text = match crate::files::read_text(&path) {
        Ok(t) => t,
        Err(e) => {
            cx.diags.push(
                Diagnostic::new(
                    Code::SubsystemFile,
                    format!(
                        "subsystem `{local_id}`: cannot read `{}`: {e}",
                        path.display()
                    ),
                )
                .hint("the path is relative to the folder of the diagram that uses it")
                .at(&d.source, file_span),
            );
            return;
        }
    };
    let inner = match Diagram::parse(SourceFile::new(&path, text)) {
        Ok(i) => i,
        // Not a diagram's text at all (no location, see `Diagram::parse`): point at the line that names the file.
        Err(e) if e.at.is_none() => {
            cx.diags.push(
                Diagnostic::new(
                    Code::SubsystemFile,
                    format!("subsystem `{local_id}`: {}", e.message),
                )
                .hint("`file` names a part's diagram (a `.ron` file that begins with `Diagram(`), relative to the folder of the diagram that uses it")
                .at(&d.source, file_span),
            );
            return;
        }
        Err(e) => {
            cx.diags.push(e);
            return;
        }
    };
    if (inner.period - cx.out.period).abs() > 1e-12 * cx.out.period.abs() {
        cx.diags.push(
            Diagnostic::new(
                Code::PeriodMismatch,
                format!(
                    "subsystem `{local_id}` has period {} s but the diagram has {} s",
                    inner.period, cx.out.period
                ),
            )
            .hint("give the part the same base period; slow parts down with `every: N`")
            .at(&d.source, span),
        );
    }
    if inner.solver != crate::solver::SolverDecl::Auto {
        cx.diags.push(
            Diagnostic::new(
                Code::BadSolver,
                format!("part `{local_id}` sets `solver`, but only the top-level diagram chooses the solver"),
            )
            .hint("remove `solver` from the part and set it in the diagram that uses it; one solver integrates every continuous state")
            .at(&inner.source, inner.locations.field("solver")),
        );
    }
    // Subsystem params override the part's consts; they may refer to the outer consts.
    let mut consts = inner.consts.clone();
    let outer: Vec<(String, Value)> = d.consts.clone();
    for (k, mut v) in inner_params {
        let mut undef = vec![];
        let mut nf = false;
        substitute(&mut v, &outer, &mut undef, &mut nf);
        // Inside the part, "2*$ki" would be computed from the part's own `ki`, not this diagram's: refused, not
        // silently misread.
        if let Value::String(src) = &v {
            if is_const_expr(src) {
                cx.diags.push(
                    Diagnostic::new(
                        Code::BadExpr,
                        format!("subsystem `{local_id}`: parameter `{k}` is an expression, `{src}`"),
                    )
                    .hint(format!(
                        "a part's parameter takes a value: compute it as a constant of this diagram, e.g. \
                         consts: {{ \"{k}\": \"{src}\" }}, and pass `\"{k}\": \"${k}\"`"
                    ))
                    .at(&d.source, d.locations.string_in_block(local_id, src).or(span)),
                );
                continue;
            }
        }
        for u in undef {
            cx.diags.push(
                Diagnostic::new(
                    Code::UndefinedConst,
                    format!("subsystem `{local_id}` uses undefined constant `{u}`"),
                )
                .hint(const_hint(&u[1..], &outer))
                .at(
                    &d.source,
                    d.locations.string_in_block(local_id, &u).or(span),
                ),
            );
        }
        match consts.iter_mut().find(|(n, _)| n == &k) {
            Some(c) => c.1 = v,
            None => cx.diags.push(
                Diagnostic::new(
                    Code::UnknownParam,
                    format!("subsystem `{local_id}`: part `{rel}` has no constant `{k}`"),
                )
                .hint(const_hint(&k, &inner.consts))
                .at(
                    &d.source,
                    d.locations.string_in_block(local_id, &k).or(span),
                ),
            ),
        }
    }
    // `--set part.CONST=value` on the command line sets the part's own constant, after its `params`.
    for (k, v) in &cx.part_sets {
        if let Some((sub, name)) = k.rsplit_once('.') {
            if sub == id {
                if let Some(c) = consts.iter_mut().find(|(n, _)| n == name) {
                    c.1 = v.clone();
                    cx.used_part_sets.push(k.clone());
                }
            }
        }
    }
    cx.out.subsystems.push(SubsystemInfo {
        prefix: id.to_string(),
        name: inner.name.clone(),
        file: path.clone(),
    });
    let _ = file;
    cx.stack.push(canon);
    inline(cx, inner, consts, id, every);
    cx.stack.pop();
}
