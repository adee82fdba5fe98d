//! `Sine`: a vector-valued sine wave source.

use super::values::{common_shape, Array};
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use std::f64::consts::TAU;

ctrlgraph_core::params! {
    /// Parameters of [`Sine`]. Each is a number (used for every element) or a list (one entry per element).
    pub struct SineParams {
        /// Amplitude.
        amplitude: Array = Array::number(1.0),
        /// Frequency in hertz.
        frequency_hz: Array = Array::number(1.0),
        /// Phase in radians.
        phase: Array = Array::number(0.0),
        /// Offset added to the wave.
        bias: Array = Array::number(0.0),
    }
}

/// y_i = bias_i + amplitude_i · sin(2π · frequency_hz_i · t + phase_i).
#[derive(Clone, Debug)]
pub struct Sine {
    shape: Shape,
    amplitude: Vec<f64>,
    /// Angular frequency 2π·f, precomputed.
    omega: Vec<f64>,
    phase: Vec<f64>,
    bias: Vec<f64>,
}

impl Sine {
    /// Checks the parameters: lists must all have the same length, bare numbers are broadcast.
    pub fn new(p: SineParams) -> Result<Self, Vec<ParamError>> {
        let mut errs = Vec::new();
        let mut read = |name, a: &Array| a.dense(name, false).map_err(|e| errs.push(e)).ok();
        let (a, f, ph, b) = (
            read("amplitude", &p.amplitude),
            read("frequency_hz", &p.frequency_hz),
            read("phase", &p.phase),
            read("bias", &p.bias),
        );
        let (Some(a), Some(f), Some(ph), Some(b)) = (a, f, ph, b) else {
            return Err(errs);
        };
        let all = [
            ("amplitude", &a),
            ("frequency_hz", &f),
            ("phase", &ph),
            ("bias", &b),
        ];
        let shape = common_shape(&all)
            .map_err(|e| vec![e])?
            .unwrap_or(Shape::SCALAR);
        let n = shape.len();
        Ok(Sine {
            shape,
            amplitude: a.expand(n),
            omega: f.expand(n).iter().map(|f| TAU * f).collect(),
            phase: ph.expand(n),
            bias: b.expand(n),
        })
    }
}

/// Port indices (see [`crate::ports`]).
impl Sine {
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for Sine {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", self.shape)
                    .doc("bias + amplitude · sin(2π f t + phase)"),
            ],
        }
    }
    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.bias[i] + self.amplitude[i] * (self.omega[i] * tick.t + self.phase[i]).sin();
        }
    }
    /// `update` is the default no-op: the executor skips it.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `Sine`.
pub fn register(r: &mut Registry) {
    r.register::<SineParams, Sine, _>(
        "Sine",
        "generic",
        "A sine wave evaluated at the tick's time t: y_i = bias_i + amplitude_i · sin(2π · frequency_hz_i · t + \
         phase_i), phase in radians. Each parameter is a number or a list; all lists must have the same length n \
         (the output is [n]) and bare numbers are used for every element; with no list the output is [1]. No \
         inputs.",
        "amplitude: [1.0, 0.5], frequency_hz: 0.5, phase: [0.0, 1.5707963267948966]",
        |p, _| Sine::new(p),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn values_at_known_times() {
        // f = 25 Hz with a 0.01 s period: a quarter period per tick, so sin goes 0, 1, 0, -1.
        let mut h = Harness::new(
            "Sine",
            "amplitude: [2, 1], frequency_hz: 25, phase: [0, 1.5707963267948966], bias: [0, 10]",
            &[],
        );
        let y = h.run(&[], 4);
        let expect = [0.0, 11.0, 2.0, 10.0, 0.0, 9.0, -2.0, 10.0];
        for (a, e) in y[0].iter().zip(expect) {
            assert!((a - e).abs() < 1e-12, "{:?}", y[0]);
        }
        // Arbitrary time: t = 0.03, f = 2 Hz, phase 0.1: 3 + 1.5 sin(2π·2·0.03 + 0.1).
        let mut h = Harness::new(
            "Sine",
            "amplitude: 1.5, frequency_hz: 2, phase: 0.1, bias: 3",
            &[],
        );
        let y = h.run(&[], 4);
        let e = 3.0 + 1.5 * (std::f64::consts::TAU * 2.0 * 0.03 + 0.1_f64).sin();
        assert_close(&y[0][3..], &[e]);
    }

    #[test]
    fn rejects_lists_of_different_lengths() {
        let e = build_err("Sine", "amplitude: [1, 2], phase: [0, 0, 0]");
        assert!(
            e.contains("`phase` has shape [3] but `amplitude` has shape [2]"),
            "{e}"
        );
    }
}
