//! Where every signal lives in the plan's one buffer.

use super::build::Resolved;
use crate::block::{BlockSpec, PortShape, PortSpec, Slot};
use crate::shape::Shape;
use std::collections::HashMap;

/// Where every signal lives in the plan's buffer: zeros first (read by unconnected optional inputs, and by the
/// output phase for an input wired from its own block), as wide as the widest input, then each block's outputs
/// contiguously, in block order; an input reads its driver's slot, or a selection of it.
pub(super) struct Layout {
    /// Length of the whole buffer.
    pub(super) len: usize,
    pub(super) out_region: Vec<(usize, usize)>,
    pub(super) out_range: Vec<(usize, usize)>,
    pub(super) out_rel: Vec<Slot>,
    pub(super) out_abs: Vec<Slot>,
    pub(super) in_range: Vec<(usize, usize)>,
    pub(super) in_slots: Vec<Slot>,
    pub(super) in_slots_out: Vec<Slot>,
}

impl Layout {
    pub(super) fn new(
        specs: &[BlockSpec],
        wires: &[Resolved],
        driver: &HashMap<(usize, usize), usize>,
    ) -> Layout {
        let zeros_len = specs
            .iter()
            .flat_map(|s| s.inputs.iter().map(shape_len))
            .max()
            .unwrap_or(0)
            .max(1);
        let mut l = Layout {
            len: zeros_len,
            out_region: vec![],
            out_range: vec![],
            out_rel: vec![],
            out_abs: vec![],
            in_range: vec![],
            in_slots: vec![],
            in_slots_out: vec![],
        };
        l.lay_out_outputs(specs);
        l.lay_out_inputs(specs, wires, driver);
        l
    }

    pub(super) fn lay_out_outputs(&mut self, specs: &[BlockSpec]) {
        for s in specs {
            let start = self.len;
            let r0 = self.out_rel.len();
            for p in &s.outputs {
                let len = shape_len(p);
                self.out_rel.push(Slot {
                    offset: self.len - start,
                    len,
                });
                self.out_abs.push(Slot {
                    offset: self.len,
                    len,
                });
                self.len += len;
            }
            self.out_region.push((start, self.len));
            self.out_range.push((r0, self.out_rel.len()));
        }
    }

    pub(super) fn lay_out_inputs(
        &mut self,
        specs: &[BlockSpec],
        wires: &[Resolved],
        driver: &HashMap<(usize, usize), usize>,
    ) {
        for (b, s) in specs.iter().enumerate() {
            let r0 = self.in_slots.len();
            for (i, p) in s.inputs.iter().enumerate() {
                let slot = match driver.get(&(b, i)) {
                    Some(&w) => {
                        let w = &wires[w];
                        let base = self.out_abs[self.out_range[w.src].0 + w.sp];
                        match w.sel {
                            Some((a, e)) => Slot {
                                offset: base.offset + a,
                                len: e - a,
                            },
                            None => base,
                        }
                    }
                    None => Slot {
                        offset: 0,
                        len: shape_len(p),
                    },
                };
                self.in_slots.push(slot);
                let (o0, o1) = self.out_region[b];
                let own = slot.offset < o1 && slot.offset + slot.len > o0;
                self.in_slots_out.push(if own {
                    Slot {
                        offset: 0,
                        len: slot.len,
                    }
                } else {
                    slot
                });
            }
            self.in_range.push((r0, self.in_slots.len()));
        }
    }
}

/// The shape a port declares, `None` while inferred.
pub(super) fn fixed(p: &PortSpec) -> Option<Shape> {
    match p.shape {
        PortShape::Fixed(s) => Some(s),
        PortShape::Inferred => None,
    }
}

/// Elements of a port as laid out (0 for an inferred one; every port is fixed by then).
pub(super) fn shape_len(p: &PortSpec) -> usize {
    fixed(p).map_or(0, |s| s.len())
}

/// Elements of a shape, saturating: sizes are checked against the limits before anything is multiplied for real.
pub(super) fn elements(s: Shape) -> usize {
    s.rows.saturating_mul(s.cols)
}

/// The shape a wire delivers: its source's, or that of the selection.
pub(super) fn sel_shape(s: Shape, sel: Option<(usize, usize)>) -> Shape {
    match sel {
        Some((a, b)) => Shape::vector(b - a),
        None => s,
    }
}

impl super::Plan {
    /// Checks the invariants the executor's unchecked views rely on (`exec::run_output`, `Inputs::from_raw`):
    /// every slot inside the buffer, every range inside its table, each block's relative output slots inside its
    /// region, no input slot of the output phase overlapping the reading block's own output region, and a
    /// schedule that agrees with the tables. Run after every plan is built in debug builds, and by the property
    /// tests; `Err` names the first broken invariant.
    pub fn check_layout(&self) -> Result<(), String> {
        let n = self.buf.len();
        let inside = |s: &Slot| s.offset.checked_add(s.len).is_some_and(|e| e <= n);
        let nb = self.blocks.len();
        let tables = [
            self.ids.len(),
            self.specs.len(),
            self.every.len(),
            self.in_range.len(),
            self.out_region.len(),
            self.out_range.len(),
        ];
        if tables.iter().any(|&l| l != nb) || self.order.len() != nb {
            return Err(format!(
                "per-block tables of lengths {tables:?}, order {}, for {nb} blocks",
                self.order.len()
            ));
        }
        if self.initial_buf.len() != n || self.in_slots.len() != self.in_slots_out.len() {
            return Err(
                "the initial buffer or the output phase's slot table differs in length".into(),
            );
        }
        for b in 0..nb {
            let id = &self.ids[b];
            let (r0, r1) = self.out_region[b];
            if r0 > r1 || r1 > n {
                return Err(format!(
                    "`{id}`: output region {r0}..{r1} outside the buffer of {n}"
                ));
            }
            let (o0, o1) = self.out_range[b];
            if o0 > o1 || o1 > self.out_rel.len() || o1 > self.out_abs.len() {
                return Err(format!(
                    "`{id}`: output range {o0}..{o1} outside the slot tables"
                ));
            }
            for k in o0..o1 {
                let (rel, abs) = (self.out_rel[k], self.out_abs[k]);
                if rel.offset + rel.len > r1 - r0
                    || abs.offset != r0 + rel.offset
                    || abs.len != rel.len
                {
                    return Err(format!(
                        "`{id}`: output slot {k} outside its region {r0}..{r1}"
                    ));
                }
            }
            let (i0, i1) = self.in_range[b];
            if i0 > i1 || i1 > self.in_slots.len() {
                return Err(format!(
                    "`{id}`: input range {i0}..{i1} outside the slot tables"
                ));
            }
            for k in i0..i1 {
                let (s, so) = (self.in_slots[k], self.in_slots_out[k]);
                if !inside(&s) || !inside(&so) {
                    return Err(format!("`{id}`: input slot {k} outside the buffer of {n}"));
                }
                if so.len > 0 && so.offset < r1 && r0 < so.offset + so.len {
                    return Err(format!(
                        "`{id}`: input slot {k} of the output phase overlaps the block's own outputs {r0}..{r1}"
                    ));
                }
            }
        }
        let steps = &self.schedule.output;
        if steps.len() != nb
            || steps
                .iter()
                .zip(&self.order)
                .any(|(s, &b)| s.block as usize != b)
        {
            return Err("the output schedule does not follow the order".into());
        }
        for s in steps.iter().chain(&self.schedule.update) {
            let b = s.block as usize;
            let ok = b < nb
                && (s.out_start as usize, s.out_end as usize) == self.out_region[b]
                && (s.in0 as usize, s.in1 as usize) == self.in_range[b]
                && (s.o0 as usize, s.o1 as usize) == self.out_range[b];
            if !ok {
                return Err(format!(
                    "schedule step of block {b} disagrees with the tables"
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::flatten::{self, Overrides};
    use crate::registry::Registry;
    use std::path::Path;

    fn two_io() -> super::super::Plan {
        let text = r#"Diagram(name: "l", period: 0.01, blocks: {
            "a": Io(outputs: {"y": 2}), "b": Io(inputs: {"u": 2}, outputs: {"v": 1})},
            wires: [("a.y", "b.u")])"#;
        let flat = flatten::load_str(Path::new("l.ron"), text, &Overrides::default()).unwrap();
        super::super::build(&flat, &Registry::new(), 0)
            .map_err(|d| d.len())
            .unwrap()
    }

    #[test]
    fn a_planned_layout_holds_and_a_broken_one_is_named() {
        let p = two_io();
        assert_eq!(p.check_layout(), Ok(()));
        let b = p.ids.iter().position(|i| i == "b").unwrap();
        let k = p.in_range[b].0;
        let mut q = p.clone();
        q.in_slots[k].offset = q.buf.len() - 1;
        assert_eq!(
            q.check_layout(),
            Err("`b`: input slot 0 outside the buffer of 5".into())
        );
        let mut q = p.clone();
        q.in_slots_out[k] = q.out_abs[q.out_range[b].0];
        assert!(q
            .check_layout()
            .unwrap_err()
            .contains("overlaps the block's own outputs"));
        let mut q = p.clone();
        q.out_rel[q.out_range[b].0].len = 5;
        assert!(q.check_layout().unwrap_err().contains("outside its region"));
        let mut q = p;
        q.schedule.output.swap(0, 1);
        assert_eq!(
            q.check_layout(),
            Err("the output schedule does not follow the order".into())
        );
    }
}
