//! `DeadZone`: zero output inside a band, the input shifted by the band's edge outside it.

use super::values::same_shape_ports;
use crate::ports::ports;
use crate::validate::number;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Jacobian, Outputs, ParamError, Registry, Shape, Tick,
};

ctrlgraph_core::params! {
    /// Parameters of [`DeadZone`].
    pub struct DeadZoneParams {
        /// Lower edge of the dead zone (≤ `end`).
        start: f64,
        /// Upper edge of the dead zone.
        end: f64,
    }
}

/// y = 0 on [start, end], u − end above, u − start below (Simulink's Dead Zone).
#[derive(Clone, Debug)]
pub struct DeadZone {
    start: f64,
    end: f64,
    shape: Option<Shape>,
}

impl DeadZone {
    /// Checks the parameters.
    pub fn new(p: DeadZoneParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let hint = "use a finite edge";
        number("start", p.start, false, hint, &mut errs);
        number("end", p.end, false, hint, &mut errs);
        if errs.is_empty() && p.start > p.end {
            errs.push(
                ParamError::block(format!("`start` ({}) is above `end` ({})", p.start, p.end))
                    .hint("`start` is the lower edge of the zone: swap the two"),
            );
        }
        crate::validate::finish(errs, || DeadZone {
            start: p.start,
            end: p.end,
            shape: None,
        })
    }

    #[inline]
    fn eval(&self, x: f64) -> f64 {
        if x > self.end {
            x - self.end
        } else if x < self.start {
            x - self.start
        } else if x.is_nan() {
            // NaN fails both comparisons; passed on rather than hidden as a 0.
            x
        } else {
            0.0
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl DeadZone {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for DeadZone {
    fn spec(&self) -> BlockSpec {
        let (u, y) = same_shape_ports(self.shape);
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("signal")],
            outputs: ports![
                Self::OUT_Y => y.doc("0 on [start, end], u − end above, u − start below"),
            ],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        self.shape = Some(inputs[Self::IN_U]);
        Ok(())
    }
    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        for (o, x) in y.get(Self::OUT_Y).iter_mut().zip(u.get(Self::IN_U)) {
            *o = self.eval(*x);
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
    /// Diagonal D: 1 outside the zone, 0 inside (and on its edges).
    fn jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let u = u.get(Self::IN_U);
        let w = u.len();
        let mut j = Jacobian::zeros(0, w, w);
        for (i, x) in u.iter().enumerate() {
            if *x > self.end || *x < self.start {
                j.d[i * w + i] = 1.0;
            }
        }
        Some(j)
    }
    /// Two kinks per element: u_i − start and u_i − end, in that order, element after element.
    fn surfaces(&self) -> usize {
        2 * self.shape.map_or(0, |s| s.len())
    }
    fn surface(&self, _tick: &Tick, u: &Inputs, g: &mut [f64]) {
        for (g, x) in g.chunks_exact_mut(2).zip(u.get(Self::IN_U)) {
            g[0] = x - self.start;
            g[1] = x - self.end;
        }
    }
}

/// Registers `DeadZone`.
pub fn register(r: &mut Registry) {
    r.register::<DeadZoneParams, DeadZone, _>(
        "DeadZone",
        "generic",
        "A dead zone, element-wise (Simulink's Dead Zone): y = 0 for `start` ≤ u ≤ `end`, y = u − `end` above \
         and y = u − `start` below, so the output is continuous. `start` ≤ `end` is required. The shape is \
         inferred from the input, which feeds through. Two zero-crossing surfaces per element (u − start, \
         u − end) let a continuous solver land on the edges.",
        "start: -0.5, end: 0.5",
        |p, _| DeadZone::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use ctrlgraph_core::{Inputs, Slot, Tick};

    #[test]
    fn zero_inside_shifted_outside() {
        let mut h = Harness::new("DeadZone", "start: -1, end: 2", &[v(7)]);
        let u = [-3.0, -1.0, -0.5, 0.0, 2.0, 2.5, 10.0];
        let y = h.run(&[&u], 1);
        assert_close(&y[0], &[-2.0, 0.0, 0.0, 0.0, 0.0, 0.5, 8.0]);
    }

    #[test]
    fn surfaces_and_jacobian() {
        let h = Harness::new("DeadZone", "start: -1, end: 2", &[v(2)]);
        assert_eq!(h.block.surfaces(), 4);
        let slots = [Slot { offset: 0, len: 2 }];
        let buf = [0.5, 3.0];
        let u = Inputs::new(&buf, &slots);
        let tick = Tick {
            index: 0,
            t: 0.0,
            dt: DT,
        };
        let mut g = [0.0; 4];
        h.block.surface(&tick, &u, &mut g);
        assert_close(&g, &[1.5, -1.5, 4.0, 1.0]);
        let j = h.block.jacobian(&tick, &u).unwrap();
        assert_eq!(j.d, [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn rejects_bad_edges() {
        let e = build_err("DeadZone", "start: 1, end: -1");
        assert!(e.contains("-: `start` (1) is above `end` (-1)"), "{e}");
        let e = build_err("DeadZone", "start: NaN, end: inf");
        assert!(e.contains("start: `start` is NaN"), "{e}");
        assert!(e.contains("end: `end` is inf"), "{e}");
        // A zero-width zone is the identity.
        let mut h = Harness::new("DeadZone", "start: 0, end: 0", &[v(3)]);
        assert_close(&h.run(&[&[-1.0, 0.0, 2.0]], 1)[0], &[-1.0, 0.0, 2.0]);
    }
}
