//! Diagnostic codes: the stable, machine-readable name of every kind of problem ctrlgraph reports
//! (`error[unknown-kind]: …`).
//!
//! Scripts and tests match on the strings, so a code's string never changes once published. The table of
//! `docs/diagram-language.md` is generated from this list ([`Code::markdown_table`]), which is why each variant
//! carries its one-line description and where it is tested.

use std::fmt;

/// Declares [`Code`]: per variant, its `///` line (the table's "what"), its string, and where it is tested.
macro_rules! codes {
    ($( #[doc = $doc:literal] $variant:ident = $s:literal, tested: $tested:literal; )*) => {
        /// The kind of a [`Diagnostic`](crate::Diagnostic): one per problem a diagram, a command line or another
        /// input file can have.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Code {
            $( #[doc = $doc] $variant, )*
        }

        impl Code {
            /// Every code, in the order of the documentation table.
            pub const ALL: &'static [Code] = &[$(Code::$variant),*];

            /// The kebab-case string shown as `error[…]` and matched by tests and scripts.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $(Code::$variant => $s,)*
                }
            }

            /// One line on what the code means.
            pub const fn doc(self) -> &'static str {
                match self {
                    $(Code::$variant => $doc.trim_ascii(),)*
                }
            }

            /// Where a must-fail case of the code is tested (a fixture in `tests/fixtures/invalid/`, or a test).
            pub const fn tested_by(self) -> &'static str {
                match self {
                    $(Code::$variant => $tested,)*
                }
            }
        }
    };
}

codes! {
    /// RON syntax, unknown or missing diagram field, truncated file
    Syntax = "syntax", tested: "`syntax_*.ron`, `unknown_diagram_field.ron`, `missing_diagram_field.ron`";
    /// block kind not in the library (with "did you mean")
    UnknownKind = "unknown-kind", tested: "`unknown_kind.ron`";
    /// parameter not accepted by the kind
    UnknownParam = "unknown-param", tested: "`unknown_param.ron`";
    /// required parameter missing
    MissingParam = "missing-param", tested: "`missing_param.ron`";
    /// ill-typed or inconsistent parameter
    BadParam = "bad-param", tested: "`ill_typed_param.ron`, `io_bad_size.ron`";
    /// NaN or infinity in a parameter
    NonFiniteParam = "non-finite-param", tested: "`nan_param.ron`";
    /// an expression (a block's or a constant's) that does not parse or check, located to the column inside its string
    BadExpr = "bad-expr", tested: "`bad_expr_unknown_function.ron`, `bad_const_expr.ron`";
    /// block id declared twice
    DuplicateBlock = "duplicate-block", tested: "`duplicate_block.ron`";
    /// id with `.`, `/`, `:`, `[`, spaces
    BadBlockId = "bad-block-id", tested: "`bad_block_id.ron`";
    /// wire to or from a block that does not exist
    UnknownBlock = "unknown-block", tested: "`unknown_block_in_wire.ron`";
    /// no such output/input (the block's ports are listed), wire from an input or to an output, unknown probe
    UnknownPort = "unknown-port", tested: "`unknown_*_port.ron`, `wire_*.ron`, `probe_unknown_port.ron`";
    /// wire end not `block.port`, selection on a destination, empty range
    BadEndpoint = "bad-endpoint", tested: "`bad_endpoint_*.ron`";
    /// two wires into one input
    InputDrivenTwice = "input-driven-twice", tested: "`input_driven_twice.ron`";
    /// required input without a wire
    UnconnectedInput = "unconnected-input", tested: "`unconnected_input.ron`";
    /// shapes disagree (both shown)
    ShapeMismatch = "shape-mismatch", tested: "`shape_mismatch*.ron`";
    /// shapes that only depend on each other
    ShapeUnresolved = "shape-unresolved", tested: "`shape_unresolved.ron`";
    /// a signal above 2²⁰ elements (`MAX_WIDTH`), e.g. a size with extra digits
    SignalTooLarge = "signal-too-large", tested: "`tests/tests/mutation.rs`";
    /// all signals together above 2²⁶ elements (`MAX_BUFFER`)
    PlanTooLarge = "plan-too-large", tested: "(none: needs ~70 large blocks)";
    /// selection past the end of a signal
    BadSelection = "bad-selection", tested: "`bad_selection.ron`";
    /// quantity tags disagree
    UnitMismatch = "unit-mismatch", tested: "`unit_mismatch.ron`";
    /// `"$name"` without a constant
    UndefinedConst = "undefined-const", tested: "`undefined_const.ron`";
    /// part file missing or unreadable
    SubsystemFile = "subsystem-file", tested: "`subsystem_missing_file.ron`";
    /// part includes itself
    SubsystemCycle = "subsystem-cycle", tested: "`subsystem_cycle.ron`";
    /// parts nested deeper than 64 levels
    SubsystemDepth = "subsystem-depth", tested: "`tests/tests/limits.rs` (a chain of 100 parts)";
    /// part with another base period
    PeriodMismatch = "period-mismatch", tested: "`subsystem_period_mismatch.ron`";
    /// `every` not a positive integer
    BadEvery = "bad-every", tested: "`every_zero.ron`, `every_fraction.ron`";
    /// `period` not positive
    BadPeriod = "bad-period", tested: "`bad_period_*.ron`";
    /// bad `solver` setting, a continuous block under `solver: Discrete`, or a part that sets a solver
    BadSolver = "bad-solver", tested: "`bad_solver_*.ron`";
    /// cycle of feedthrough inputs, with its path
    AlgebraicLoop = "algebraic-loop", tested: "`algebraic_loop_*.ron`, `algebraic_self_loop.ron`";
    /// `--set` target or value invalid
    BadSet = "bad-set", tested: "(CLI test)";
    /// `Io` ports the world cannot provide, or a `--scenario` for a diagram without `Io`
    IoBinding = "io-binding", tested: "(CLI test)";
    /// `--duration` not positive, or more ticks than a run may have
    BadDuration = "bad-duration", tested: "`runtime/tests/codes.rs` (`--duration=-1`, 0, inf, NaN; 10⁹ + 1 ticks)";
    /// a diagram's metric of an unknown kind, with bad parameters, or on signals that do not fit
    BadMetric = "bad-metric", tested: "`tests/tests/limits.rs` (`TrackingError` norm `l3`)";
    /// `--scenario` names neither a shipped scenario nor a file (with "did you mean")
    UnknownScenario = "unknown-scenario", tested: "(CLI test)";
    /// a diagram, scenario, sweep or experiment file that cannot be read
    FileUnreadable = "file-unreadable", tested: "(CLI test)";
    /// a sweep without scenarios or seeds, a grid parameter without values, a range that is not finite or too wide to sample, seeds past 2⁶⁴, or more than 10⁶ jobs (a parameter the diagram lacks is `unknown-param`)
    BadSweep = "bad-sweep", tested: "`runtime/tests/codes.rs` on `tests/fixtures/codes/sweep_*.ron`";
    /// an optimisation file with empty, inverted, non-finite or non-positive log bounds, no training or held-out seeds, held-out seeds among the training seeds, a budget of 0, or an unknown metric (a parameter the diagram lacks is `unknown-param` or `bad-set`)
    BadOptimize = "bad-optimize", tested: "`runtime/tests/codes.rs` on `tests/fixtures/codes/optimize_*.ron`";
    /// an experiment file without configurations, scenarios or seeds, or with a configuration twice
    BadExperiment = "bad-experiment", tested: "`runtime/tests/codes.rs` on `tests/fixtures/codes/experiment_*.ron`";
    /// a `--changes` file whose change names no tunable parameter, has the wrong length, a non-finite value or a negative time
    BadChanges = "bad-changes", tested: "`runtime/tests/codes.rs` on `tests/fixtures/codes/changes_*.ron`";
    /// a scenario's injected fault with invalid settings
    BadFault = "bad-fault", tested: "`runtime/tests/codes.rs` on `tests/fixtures/codes/scenario_fault_*.ron`";
    /// a signal became NaN or infinite during a run: names `block.port[i]` and the tick; the log up to it is kept
    NonFinite = "non-finite", tested: "(run-time)";
    /// a flight stopped by the safety state machine (lost pose, NaN, link loss, stop signal); zero command, then land
    Failsafe = "failsafe", tested: "(simulated-flight and ROS tests)";
    /// the ROS master is unreachable
    RosMaster = "ros-master", tested: "(ROS test)";
    /// the ROS node cannot be started
    RosInit = "ros-init", tested: "`runtime/tests/codes.rs` (`adapter_bad_node_name.ron`, a stand-in master; no ROS needed)";
    /// a ROS 2 adapter file with an unknown message type, a topic or node name ROS 2 rejects, or a QoS value out of range
    BadAdapter = "bad-adapter", tested: "`runtime/tests/codes.rs` on `tests/fixtures/codes/ros2_*.ron`";
    /// a ROS 2 pose topic that cannot deliver: a QoS mismatch, a publisher of another type, no pose within the start-up timeout
    Ros2Topic = "ros2-topic", tested: "`tests/ros2/run.sh` (against Cyclone DDS)";
}

impl Code {
    /// The code spelt `s`, if any.
    pub fn from_name(s: &str) -> Option<Code> {
        Code::ALL.iter().copied().find(|c| c.as_str() == s)
    }

    /// The Markdown table of every code (code, what, where tested), as in `docs/diagram-language.md`.
    pub fn markdown_table() -> String {
        let mut s = String::from("| code | what | tested by |\n|---|---|---|\n");
        for c in Code::ALL {
            s.push_str(&format!(
                "| `{}` | {} | {} |\n",
                c.as_str(),
                c.doc(),
                c.tested_by()
            ));
        }
        s
    }
}

/// The marker lines around the generated table in `docs/diagram-language.md`.
pub const DOC_MARKERS: (&str, &str) = ("<!-- codes:begin -->\n", "<!-- codes:end -->");

/// The table between the [`DOC_MARKERS`] of a document, `None` without both markers.
pub fn doc_table(doc: &str) -> Option<&str> {
    table_range(doc).map(|r| &doc[r])
}

/// The document with `table` in place of the one between its [`DOC_MARKERS`].
pub fn with_doc_table(doc: &str, table: &str) -> Option<String> {
    let r = table_range(doc)?;
    Some(format!("{}{table}{}", &doc[..r.start], &doc[r.end..]))
}

fn table_range(doc: &str) -> Option<std::ops::Range<usize>> {
    let (begin, end) = DOC_MARKERS;
    let start = doc.find(begin)? + begin.len();
    let len = doc[start..].find(end)?;
    Some(start..start + len)
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Lets tests keep comparing `d.code == "algebraic-loop"`.
impl PartialEq<&str> for Code {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<str> for Code {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<String> for Code {
    fn eq(&self, other: &String) -> bool {
        self.as_str() == other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_are_unique_kebab_case_and_documented() {
        let mut seen = std::collections::HashSet::new();
        for c in Code::ALL {
            let s = c.as_str();
            assert!(seen.insert(s), "`{s}` twice");
            assert!(
                !s.is_empty()
                    && s.chars()
                        .all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '-'),
                "`{s}` is not kebab-case"
            );
            assert!(
                !c.doc().is_empty() && !c.doc().contains('|'),
                "`{s}`: doc line"
            );
            assert_eq!(Code::from_name(s), Some(*c));
            assert_eq!(c.to_string(), s);
        }
        assert_eq!(Code::from_name("no-such-code"), None);
    }

    #[test]
    fn doc_table_is_replaced_between_the_markers() {
        let doc = "intro\n<!-- codes:begin -->\n| old |\n<!-- codes:end -->\nrest\n";
        assert_eq!(doc_table(doc), Some("| old |\n"));
        let new = with_doc_table(doc, "| new |\n").unwrap();
        assert_eq!(
            new,
            "intro\n<!-- codes:begin -->\n| new |\n<!-- codes:end -->\nrest\n"
        );
        assert_eq!(doc_table("no markers"), None);
    }
}
