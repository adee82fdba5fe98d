//! The plan's boundary: the top level's `Io` blocks (bound to an I/O adapter), a part's pass-through boundary
//! blocks, and the probes.

use super::layout::shape_len;
use super::{IoBinding, Plan, Probe, ProbeColumn, TunableBound};
use crate::block::{Block, BlockSpec, Inputs, Outputs, PortSpec, Tick};
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::diagram::Endpoint;
use crate::flatten::{Flat, IoDecl};
use crate::shape::Shape;

/// The `Io` block of the top level: the adapter writes its outputs and reads its inputs.
#[derive(Clone)]
pub(super) struct IoBlock {
    pub(super) spec: BlockSpec,
}

impl Block for IoBlock {
    fn spec(&self) -> BlockSpec {
        self.spec.clone()
    }
    fn output(&mut self, _: &Tick, _: &Inputs, _: &mut Outputs) {}
    fn has_update(&self) -> bool {
        false
    }
    /// The adapter's values are exogenous: constant in a linear model unless perturbed by name.
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<crate::block::Jacobian> {
        let m = self.spec.inputs.iter().map(shape_len).sum();
        let p = self.spec.outputs.iter().map(shape_len).sum();
        Some(crate::block::Jacobian::zeros(0, m, p))
    }
}

/// The boundary of an inlined subsystem: each exposed port passes straight through.
#[derive(Clone)]
pub(super) struct Boundary {
    pub(super) spec: BlockSpec,
}

impl Block for Boundary {
    fn spec(&self) -> BlockSpec {
        self.spec.clone()
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        for i in 0..u.len() {
            y.set(i, u.get(i));
        }
    }
    fn has_update(&self) -> bool {
        false
    }
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<crate::block::Jacobian> {
        let m: usize = self.spec.inputs.iter().map(shape_len).sum();
        let mut j = crate::block::Jacobian::zeros(0, m, m);
        for i in 0..m {
            j.d[i * m + i] = 1.0;
        }
        Some(j)
    }
}

pub(super) fn io_block(io: &IoDecl) -> Box<dyn Block> {
    if io.boundary {
        let ports: Vec<&(String, Shape)> = io.outputs.iter().chain(io.inputs.iter()).collect();
        Box::new(Boundary {
            spec: BlockSpec {
                inputs: ports.iter().map(|(n, s)| PortSpec::input(n, *s)).collect(),
                outputs: ports.iter().map(|(n, s)| PortSpec::output(n, *s)).collect(),
            },
        })
    } else {
        Box::new(IoBlock {
            spec: BlockSpec {
                inputs: io
                    .inputs
                    .iter()
                    .map(|(n, s)| {
                        PortSpec::input(n, *s)
                            .no_feedthrough()
                            .doc("read by the I/O adapter")
                    })
                    .collect(),
                outputs: io
                    .outputs
                    .iter()
                    .map(|(n, s)| PortSpec::output(n, *s).doc("written by the I/O adapter"))
                    .collect(),
            },
        })
    }
}

impl Plan {
    /// The ports of each top-level `Io` block, for the I/O adapter.
    pub(super) fn bind_io(&mut self, flat: &Flat) {
        for (b, fb) in flat.blocks.iter().enumerate() {
            let Some(io) = &fb.io else { continue };
            if io.boundary {
                continue;
            }
            let s = &self.specs[b];
            let (r0, _) = self.in_range[b];
            let (o0, _) = self.out_range[b];
            let binding = IoBinding {
                block: fb.id.clone(),
                inputs: s
                    .inputs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.name.clone(), self.in_slots[r0 + i]))
                    .collect(),
                outputs: s
                    .outputs
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (p.name.clone(), self.out_abs[o0 + i]))
                    .collect(),
            };
            self.io.push(binding);
        }
    }

    /// One column per element of every probe; reports the probes that name no signal.
    /// The diagram's `tunable:` bounds: each names a tunable parameter, has its length (or one number), min ≤ max,
    /// and holds the parameter's value as built; then every change is checked against them.
    pub(super) fn bind_bounds(&mut self, flat: &Flat) -> Result<(), Vec<Diagnostic>> {
        let mut diags = vec![];
        for (name, b, o) in &flat.tunable {
            let bad = |msg: String, hint: &str| {
                flat.diag_at(Diagnostic::new(Code::BadParam, msg).hint(hint), *o)
            };
            let Some((_, value)) = self.tunable_value(name) else {
                let known: Vec<String> =
                    self.tunable_values().into_iter().map(|(n, _)| n).collect();
                diags.push(bad(
                    format!("`tunable:` bounds `{name}`, which is not a tunable parameter"),
                    &if known.is_empty() {
                        "the diagram has no tunable parameter (docs/tuning.md lists them)"
                            .to_string()
                    } else {
                        format!("tunable: {}", known.join(", "))
                    },
                ));
                continue;
            };
            let n = value.len();
            let (Some(min), Some(max)) = (b.min.expand(n), b.max.expand(n)) else {
                diags.push(bad(
                    format!(
                        "`tunable:` bounds of `{name}` have the wrong length: it has {n} element{}",
                        if n == 1 { "" } else { "s" }
                    ),
                    "give one number for every element, or a list of one per element",
                ));
                continue;
            };
            let problem = (0..n).find_map(|i| {
                if min[i].is_nan() || max[i].is_nan() || min[i] > max[i] {
                    Some(format!(
                        "min {} above max {} at element {i}",
                        min[i], max[i]
                    ))
                } else if !(min[i]..=max[i]).contains(&value[i]) {
                    Some(format!(
                        "element {i} is {} as the diagram builds it, outside [{}, {}]",
                        value[i], min[i], max[i]
                    ))
                } else {
                    None
                }
            });
            if let Some(p) = problem {
                diags.push(bad(
                    format!("`tunable:` bounds of `{name}`: {p}"),
                    "bounds must hold the parameter's own value, with min ≤ max",
                ));
                continue;
            }
            self.bounds.push(TunableBound {
                name: name.clone(),
                min,
                max,
            });
        }
        if diags.is_empty() {
            Ok(())
        } else {
            Err(diags)
        }
    }

    pub(super) fn bind_probes(&mut self, flat: &Flat) -> Result<(), Vec<Diagnostic>> {
        let mut diags = vec![];
        for (k, (p, o)) in flat.probes.iter().enumerate() {
            match self.probe_slot(p) {
                Ok(slot) => {
                    // Columns are named as the user wrote the probe (a part's port, not its pass-through block).
                    let shown = flat.probe_labels.get(k).unwrap_or(p);
                    let e = Endpoint::parse(shown)
                        .or_else(|_| Endpoint::parse(p))
                        .expect("parsed at flatten");
                    let first = e.sel.map_or(0, |s| s.0);
                    let base = format!("{}.{}", e.block, e.port);
                    self.probes.push(Probe {
                        name: p.clone(),
                        slot,
                        columns: (0..slot.len)
                            .map(|k| ProbeColumn {
                                name: format!("{base}[{}]", first + k),
                                offset: slot.offset + k,
                            })
                            .collect(),
                    });
                }
                Err(msg) => diags.push(
                    flat.diag_at(
                        Diagnostic::new(Code::UnknownPort, msg)
                            .hint("probe an output (`block.y`) or a connected input"),
                        *o,
                    ),
                ),
            }
        }
        if diags.is_empty() {
            Ok(())
        } else {
            Err(diags)
        }
    }
}
