//! Timed parameter changes: a `--changes` file read and checked against the plan, applied at tick boundaries by
//! an adapter that wraps the world ([`Tuned`]), and the record of what was applied (`changes.ron`, in the same
//! format with the tick of each change, so running it again as `--changes` reproduces the run bit for bit).
//!
//! The file (docs/tuning.md):
//!
//! ```ron
//! Changes([
//!     (t: 2.0, set: {"ctrl.kp": [0.5, 0.5, 3.0, 1.0]}),
//!     (t: 5.0, set: {"comp.alpha": 0.4, "sat.upper": [2.0]}),
//! ])
//! ```
//!
//! A change at time t applies before the output phase of the first tick k with k·T ≥ t (`tick:` pins k, as the
//! recorded file does). Every change goes through [`Plan::tune`]'s checks when the file is loaded (name, length,
//! finite values) and the block's own check when it applies; a refusal then is recorded and the run goes on with
//! the old value.

use crate::world::Adapter;
use ctrlgraph_core::source::{SourceFile, Span};
use ctrlgraph_core::{Code, Diagnostic, Plan, SourceFileExt};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A value as the file writes it: a number or a list (a matrix row after row, flattened).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Value {
    /// One element.
    Number(f64),
    /// Elements in order.
    List(Vec<f64>),
    /// A matrix's rows.
    Rows(Vec<Vec<f64>>),
}

impl Value {
    fn flat(&self) -> Vec<f64> {
        match self {
            Value::Number(v) => vec![*v],
            Value::List(v) => v.clone(),
            Value::Rows(r) => r.concat(),
        }
    }
}

/// One entry of the file: the parameters set at one time.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// When, in seconds of simulated time.
    pub t: f64,
    /// The tick, which wins over `t` when given (the recorded file gives it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick: Option<u64>,
    /// `block.param` → value.
    pub set: BTreeMap<String, Value>,
}

/// The file: `Changes([...])`.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct Changes(pub Vec<Entry>);

/// One change, checked against the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct Change {
    /// The tick before whose output phase it applies.
    pub tick: u64,
    /// `block.param`.
    pub name: String,
    /// The value, flattened.
    pub value: Vec<f64>,
}

/// What happened to a change when its tick came.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Applied; the parameter has this value from the change's tick on.
    Applied(Change),
    /// Refused by the block, with its reason; the old value stays.
    Refused(Change, String),
}

/// The first tick at or after `t` seconds (a change at 0.3 s with T = 0.1 s applies at tick 3, not at 2 because
/// 0.3/0.1 = 2.9999999999999996).
pub fn tick_at(t: f64, period: f64) -> u64 {
    let k = t / period;
    let r = k.round();
    if (k - r).abs() <= 1e-9 * r.max(1.0) {
        r as u64
    } else {
        k.ceil() as u64
    }
}

/// Reads and checks a changes file against `plan`, in the order the changes apply (by tick, then as written).
pub fn load(path: &Path, plan: &Plan) -> Result<Vec<Change>, Diagnostic> {
    let text = ctrlgraph_core::files::read_text(path).map_err(|e| {
        Diagnostic::new(
            Code::FileUnreadable,
            format!("cannot read changes file `{}`: {e}", path.display()),
        )
        .hint("give the path of a file of timed changes (docs/tuning.md)")
    })?;
    let src = SourceFile::new(path, text);
    let file: Changes = ron::Options::default()
        .with_recursion_limit(ctrlgraph_core::diag::MAX_RON_DEPTH)
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(&src.text)
        .map_err(|e| {
            src.ron_error(
                &e,
                "a changes file is `Changes([(t: 2.0, set: {\"block.param\": value}), ...])` (docs/tuning.md)",
            )
        })?;
    let mut out = Vec::new();
    for (i, e) in file.0.iter().enumerate() {
        let bad = |msg: String, span: Option<Span>| {
            Diagnostic::new(Code::BadChanges, msg)
                .at(&src, span)
                .hint("see `ctrlgraph blocks` or docs/tuning.md for the tunable parameters")
        };
        if !(e.t.is_finite() && e.t >= 0.0) {
            return Err(bad(
                format!("change {i}: `t` is {}; give a time ≥ 0 in seconds", e.t),
                None,
            ));
        }
        let tick = e.tick.unwrap_or_else(|| tick_at(e.t, plan.period()));
        for (name, v) in &e.set {
            let value = v.flat();
            if let Err(err) = plan.check_tune(name, &value) {
                return Err(bad(
                    format!("change {i} (t = {} s): {err}", e.t),
                    find(&src.text, name),
                ));
            }
            out.push(Change {
                tick,
                name: name.to_string(),
                value,
            });
        }
    }
    // Stable: changes of one tick keep the file's order.
    out.sort_by_key(|c| c.tick);
    Ok(out)
}

/// The first `"name"` in the text, to point at.
fn find(text: &str, name: &str) -> Option<Span> {
    let quoted = format!("\"{name}\"");
    text.find(&quoted).map(|offset| Span {
        offset,
        len: quoted.len(),
    })
}

/// The world, with the changes applied at the start of their ticks.
pub struct Tuned<'a, W: ?Sized> {
    /// The world.
    pub inner: &'a mut W,
    changes: &'a [Change],
    next: usize,
    /// What happened to each change whose tick came, in order.
    pub outcomes: Vec<Outcome>,
}

impl<'a, W: Adapter + ?Sized> Tuned<'a, W> {
    /// `changes` as [`load`] returns them.
    pub fn new(inner: &'a mut W, changes: &'a [Change]) -> Self {
        Tuned {
            inner,
            changes,
            next: 0,
            outcomes: Vec::new(),
        }
    }
}

impl<W: Adapter + ?Sized> Adapter for Tuned<'_, W> {
    fn sense(&mut self, plan: &mut Plan) {
        // One comparison per tick when nothing is due.
        let tick = plan.tick();
        if self.changes.get(self.next).is_none_or(|c| c.tick > tick) {
            self.inner.sense(plan);
            return;
        }
        let end = self.changes[self.next..]
            .iter()
            .position(|c| c.tick > tick)
            .map_or(self.changes.len(), |p| self.next + p);
        // Changes of one tick are applied together: one refused only because of another's old value (a lower
        // limit above the current upper one, raised in the same change) is tried again after the others.
        let mut pending: Vec<&Change> = self.changes[self.next..end].iter().collect();
        let mut refused = Vec::new();
        for _ in 0..2 {
            refused.clear();
            for c in pending.drain(..) {
                match plan.tune(&c.name, &c.value) {
                    Ok(()) => self.outcomes.push(Outcome::Applied(c.clone())),
                    Err(e) => refused.push((c, e.to_string())),
                }
            }
            pending = refused.iter().map(|(c, _)| *c).collect();
        }
        for (c, reason) in refused {
            self.outcomes.push(Outcome::Refused(c.clone(), reason));
        }
        self.next = end;
        self.inner.sense(plan);
    }
    fn act(&mut self, plan: &Plan) {
        self.inner.act(plan);
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
}

/// The applied changes as a changes file (with their ticks), refused ones as comments.
pub fn record(outcomes: &[Outcome], period: f64) -> String {
    let mut s = String::from(
        "// The parameter changes applied in this run, at the tick before whose output phase each took effect.\n\
         // `--changes` of this file with the same diagram, scenario and seed reproduces the run's log.\n",
    );
    let mut entries: Vec<Entry> = Vec::new();
    for o in outcomes {
        match o {
            Outcome::Applied(c) => {
                let value = match c.value.as_slice() {
                    [v] => Value::Number(*v),
                    v => Value::List(v.to_vec()),
                };
                match entries.last_mut() {
                    Some(e) if e.tick == Some(c.tick) => {
                        e.set.insert(c.name.clone(), value);
                    }
                    _ => entries.push(Entry {
                        t: c.tick as f64 * period,
                        tick: Some(c.tick),
                        set: BTreeMap::from([(c.name.clone(), value)]),
                    }),
                }
            }
            Outcome::Refused(c, reason) => {
                s += &format!("// refused at tick {}: {reason}\n", c.tick);
            }
        }
    }
    // One entry a line, as a user writes the file; `{:?}` of an f64 is the shortest text that reads back to the
    // same bits.
    s += "Changes([\n";
    for e in &entries {
        let set: Vec<String> = e
            .set
            .iter()
            .map(|(name, v)| match v {
                Value::Number(x) => format!("{name:?}: {x:?}"),
                other => format!("{name:?}: {:?}", other.flat()),
            })
            .collect();
        s += &format!(
            "    (t: {:?}, tick: {}, set: {{{}}}),\n",
            e.t,
            e.tick.unwrap_or(0),
            set.join(", ")
        );
    }
    s + "])\n"
}
