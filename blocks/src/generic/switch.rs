//! `Switch`: passes one of two inputs through, chosen by a control signal against a threshold.

use crate::ports::ports;
use crate::validate::number;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`Switch`].
    pub struct SwitchParams {
        /// Threshold the control input is compared with (ignored by `"!=0"`).
        threshold: f64 = 0.0,
        /// When `u1` passes: `">="` (ctrl ≥ threshold), `">"` (ctrl > threshold) or `"!=0"` (ctrl ≠ 0).
        criterion: String = ">=".to_string(),
    }
}

/// The test `ctrl` must pass for `u1` to be chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Criterion {
    /// ctrl ≥ threshold.
    AtLeast,
    /// ctrl > threshold.
    Above,
    /// ctrl ≠ 0.
    NonZero,
}

/// The spellings of [`Criterion`], for the message when another is written.
const CRITERIA: &str = "\">=\", \">\" or \"!=0\"";

/// y = u1 when `ctrl` passes the criterion, u2 otherwise.
#[derive(Clone, Debug)]
pub struct Switch {
    threshold: f64,
    criterion: Criterion,
    /// Shape of `u1`, `u2` and `y`, once inferred.
    shape: Option<Shape>,
}

impl Switch {
    /// Checks the parameters.
    pub fn new(p: SwitchParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        number(
            "threshold",
            p.threshold,
            false,
            "use a finite threshold",
            &mut errs,
        );
        let criterion = match p.criterion.as_str() {
            ">=" => Criterion::AtLeast,
            ">" => Criterion::Above,
            "!=0" => Criterion::NonZero,
            other => {
                errs.push(
                    ParamError::new("criterion", format!("unknown criterion `{other}`"))
                        .hint(format!("use {CRITERIA}")),
                );
                Criterion::AtLeast
            }
        };
        crate::validate::finish(errs, || Switch {
            threshold: p.threshold,
            criterion,
            shape: None,
        })
    }

    /// Whether `u1` is chosen for this value of `ctrl`.
    fn passes(&self, ctrl: f64) -> bool {
        match self.criterion {
            Criterion::AtLeast => ctrl >= self.threshold,
            Criterion::Above => ctrl > self.threshold,
            Criterion::NonZero => ctrl != 0.0,
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl Switch {
    /// Input `u1`, passed when the criterion holds.
    const IN_U1: usize = 0;
    /// Input `ctrl`, the scalar compared with the threshold.
    const IN_CTRL: usize = 1;
    /// Input `u2`, passed otherwise.
    const IN_U2: usize = 2;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Switch {
    fn spec(&self) -> BlockSpec {
        let port = |p: PortSpec| match self.shape {
            Some(_) => p,
            None => p.inferred(),
        };
        let s = self.shape.unwrap_or(Shape::SCALAR);
        BlockSpec {
            inputs: ports![
                Self::IN_U1 => port(PortSpec::input("u1", s)).doc("passed when `ctrl` meets the criterion"),
                Self::IN_CTRL => PortSpec::input("ctrl", Shape::SCALAR)
                    .doc("control signal compared with `threshold`"),
                Self::IN_U2 => port(PortSpec::input("u2", s)).doc("passed otherwise"),
            ],
            outputs: ports![Self::OUT_Y => port(PortSpec::output("y", s)).doc("u1 or u2")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let (a, b) = (inputs[Self::IN_U1], inputs[Self::IN_U2]);
        if a != b {
            return Err(format!(
                "inputs `u1` and `u2` must have the same shape: `u1` is {a} but `u2` is {b}"
            ));
        }
        self.shape = Some(a);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let pick = if self.passes(u.scalar(Self::IN_CTRL)) {
            Self::IN_U1
        } else {
            Self::IN_U2
        };
        y.set(Self::OUT_Y, u.get(pick));
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// y = u1 or u2: an identity block in D, nothing from `ctrl` (piecewise constant in it).
    fn jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let w = u.get(Self::IN_U1).len();
        let m = 2 * w + 1;
        let mut j = Jacobian::zeros(0, m, w);
        // Input elements in port order: u1 (0..w), ctrl (w), u2 (w + 1..).
        let first = if self.passes(u.scalar(Self::IN_CTRL)) {
            0
        } else {
            w + 1
        };
        for i in 0..w {
            j.d[i * m + first + i] = 1.0;
        }
        Some(j)
    }
    /// The output jumps where the criterion changes: ctrl − threshold (ctrl itself for `"!=0"`).
    fn surfaces(&self) -> usize {
        1
    }
    fn surface(&self, _tick: &Tick, u: &Inputs, g: &mut [f64]) {
        let c = u.scalar(Self::IN_CTRL);
        g[0] = match self.criterion {
            Criterion::NonZero => c,
            _ => c - self.threshold,
        };
    }
}

/// Registers `Switch`.
pub fn register(r: &mut Registry) {
    r.register::<SwitchParams, Switch, _>(
        "Switch",
        "generic",
        "Passes `u1` when the scalar `ctrl` meets the criterion and `u2` otherwise: `\">=\"` (ctrl ≥ \
         `threshold`, the default), `\">\"` (ctrl > `threshold`) or `\"!=0\"` (ctrl ≠ 0; `threshold` unused), as \
         Simulink's Switch. `u1` and `u2` have the same shape, inferred from the wires; all inputs feed through. \
         One zero-crossing surface, ctrl − threshold (ctrl for `\"!=0\"`), lets a continuous solver land on the \
         switching instant.",
        "threshold: 0.5, criterion: \">=\"",
        |p, _| Switch::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::{Inputs, Slot, Tick};

    const TICK: Tick = Tick {
        index: 0,
        t: 0.0,
        dt: DT,
    };

    #[test]
    fn picks_by_criterion() {
        // u1 = [1, 2], u2 = [-1, -2]; ctrl 0.4, 0.5, 0.6 against threshold 0.5.
        let u1 = [1.0, 2.0].repeat(3);
        let u2 = [-1.0, -2.0].repeat(3);
        let ctrl = [0.4, 0.5, 0.6];
        let mut h = Harness::new("Switch", "threshold: 0.5", &[v(2), v(1), v(2)]);
        assert!(h.feedthrough(0) && h.feedthrough(1) && h.feedthrough(2));
        let y = h.run(&[&u1, &ctrl, &u2], 3);
        assert_close(&y[0], &[-1.0, -2.0, 1.0, 2.0, 1.0, 2.0]);
        let mut h = Harness::new(
            "Switch",
            "threshold: 0.5, criterion: \">\"",
            &[v(2), v(1), v(2)],
        );
        let y = h.run(&[&u1, &ctrl, &u2], 3);
        assert_close(&y[0], &[-1.0, -2.0, -1.0, -2.0, 1.0, 2.0]);
        let mut h = Harness::new(
            "Switch",
            "threshold: 7, criterion: \"!=0\"",
            &[v(2), v(1), v(2)],
        );
        let y = h.run(&[&u1, &[0.0, -0.0, 1e-300], &u2], 3);
        assert_close(&y[0], &[-1.0, -2.0, -1.0, -2.0, 1.0, 2.0]);
    }

    #[test]
    fn surface_and_jacobian() {
        let slots = [
            Slot { offset: 0, len: 2 },
            Slot { offset: 2, len: 1 },
            Slot { offset: 3, len: 2 },
        ];
        let buf = [1.0, 2.0, 0.25, -1.0, -2.0];
        let u = Inputs::new(&buf, &slots);
        let mut g = [0.0];
        let h = Harness::new("Switch", "threshold: 0.75", &[v(2), v(1), v(2)]);
        assert_eq!(h.block.surfaces(), 1);
        h.block.surface(&TICK, &u, &mut g);
        assert_close(&g, &[-0.5]);
        // ctrl = 0.25 < 0.75: y = u2, the last two input elements.
        let j = h.block.jacobian(&TICK, &u).unwrap();
        assert_eq!(
            j.d,
            [[0.0, 0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0]].concat()
        );
        let h = Harness::new(
            "Switch",
            "threshold: 0.75, criterion: \"!=0\"",
            &[v(2), v(1), v(2)],
        );
        h.block.surface(&TICK, &u, &mut g);
        assert_close(&g, &[0.25]);
        let j = h.block.jacobian(&TICK, &u).unwrap();
        assert_eq!(
            j.d,
            [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0]].concat()
        );
    }

    #[test]
    fn rejects_bad_params_and_shapes() {
        let e = build_err("Switch", "criterion: \"<\"");
        assert!(e.contains("criterion: unknown criterion `<`"), "{e}");
        assert!(e.contains("\">=\", \">\" or \"!=0\""), "{e}");
        assert!(build_err("Switch", "threshold: NaN").contains("threshold: `threshold` is NaN"));
        let mut b = build("Switch", "").unwrap();
        let e = b.infer(&[v(2), v(1), v(3)]).unwrap_err();
        assert!(e.contains("`u1` is [2] but `u2` is [3]"), "{e}");
    }
}
