//! `GaussianNoise`: adds independent zero-mean Gaussian noise to its input, `y = u + σ n`, `n ~ N(0, 1)` per element
//! and per tick, from a ChaCha8 stream seeded by the block seed (run seed mixed with the block id), so a run is
//! reproducible on every platform. Fed with the simulated world's true force and σ = 0.05 N it is the "oracle"
//! DNN stand-in of S7.5.

use super::values::{check_input_shape, Array, Dense};
use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

ctrlgraph_core::params! {
    /// Parameters of [`GaussianNoise`].
    pub struct GaussianNoiseParams {
        /// Standard deviation: a number (every element; shape inferred from the input) or a list (one per element,
        /// fixes the shape). Zero or positive.
        sigma: Array,
    }
}

/// y = u + σ ⊙ n, n ~ N(0, I), a fresh sample every tick.
#[derive(Clone, Debug)]
pub struct GaussianNoise {
    sigma: Dense,
    shape: Option<Shape>,
    /// σ expanded to the port length.
    sig: Vec<f64>,
    seed: u64,
    rng: ChaCha8Rng,
    /// This tick's noise σ ⊙ n (drawn ahead, so that `output` is a pure function of the state and the input).
    noise: Vec<f64>,
}

impl GaussianNoise {
    /// Checks the parameters; `seed` is the block's own seed (`BuildCtx::block_seed`).
    pub fn new(p: GaussianNoiseParams, seed: u64) -> Result<Self, Vec<ParamError>> {
        let sigma = p.sigma.dense("sigma", false).map_err(|e| vec![e])?;
        if sigma.data.iter().any(|&s| s < 0.0) {
            return Err(vec![ParamError::new(
                "sigma",
                "`sigma` must be zero or positive",
            )
            .hint("a standard deviation, e.g. 0.05")]);
        }
        let mut b = GaussianNoise {
            shape: None,
            sig: Vec::new(),
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise: Vec::new(),
            sigma,
        };
        if let Some(s) = b.sigma.shape {
            b.resize(s);
        }
        Ok(b)
    }

    fn resize(&mut self, s: Shape) {
        self.shape = Some(s);
        self.sig = self.sigma.expand(s.len());
        self.noise = vec![0.0; s.len()];
        self.restart();
    }

    /// Restarts the stream and draws the first tick's sample.
    fn restart(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.draw();
    }

    #[inline]
    fn draw(&mut self) {
        for (n, s) in self.noise.iter_mut().zip(&self.sig) {
            let z: f64 = self.rng.sample(StandardNormal);
            *n = s * z;
        }
    }
}

/// Port indices (see [`crate::ports`]).
impl GaussianNoise {
    /// Input `u`.
    const IN_U: usize = 0;
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for GaussianNoise {
    fn spec(&self) -> BlockSpec {
        let s = self.shape.unwrap_or(Shape::SCALAR);
        let (mut u, mut y) = (PortSpec::input("u", s), PortSpec::output("y", s));
        if self.shape.is_none() {
            (u, y) = (u.inferred(), y.inferred());
        }
        BlockSpec {
            inputs: ports![Self::IN_U => u.doc("clean signal")],
            outputs: ports![Self::OUT_Y => y.doc("u + N(0, σ²) per element")],
        }
    }

    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let s = check_input_shape(self.sigma.shape, "u", inputs[Self::IN_U])?;
        if self.shape != Some(s) {
            self.resize(s);
        }
        Ok(())
    }

    fn output(&mut self, _tick: &Tick, u: &Inputs, y: &mut Outputs) {
        let out = y.get(Self::OUT_Y);
        for ((o, u), n) in out.iter_mut().zip(u.get(Self::IN_U)).zip(&self.noise) {
            *o = u + n;
        }
    }

    fn update(&mut self, _tick: &Tick, _u: &Inputs) {
        self.draw();
    }

    fn reset(&mut self) {
        if self.shape.is_some() {
            self.restart();
        }
    }
}

/// Registers `GaussianNoise`.
pub fn register(r: &mut Registry) {
    r.register::<GaussianNoiseParams, GaussianNoise, _>(
        "GaussianNoise",
        "generic",
        "Adds zero-mean Gaussian noise: y = u + σ·n, n ~ N(0, 1) independent per element and tick, from a ChaCha8 \
         stream seeded by the run seed and the block id (reproducible). `sigma` a number (shape inferred from `u`) \
         or a list (fixes the shape). With the world's true force and σ = 0.05 it is the oracle DNN of S7.5.",
        "sigma: 0.05",
        |p, ctx| GaussianNoise::new(p, ctx.block_seed()),
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::*;

    fn build_seeded(params: &str, seed: u64) -> Box<dyn Block> {
        let r = registry();
        let p = ctrlgraph_core::registry::parse_param_text(params).unwrap();
        let mut ctx = ctrlgraph_core::BuildCtx::for_tests(DT);
        ctx.seed = seed;
        r.get("GaussianNoise")
            .unwrap()
            .build(&p, &ctx)
            .ok()
            .unwrap()
    }

    /// Mean and standard deviation of the added noise match σ (50 000 samples: 4 standard errors); the clean signal
    /// passes through; independent elements.
    #[test]
    fn statistics() {
        let n = 25_000;
        let mut h = Harness::new("GaussianNoise", "sigma: [0.05, 2.0]", &[v(2)]);
        assert!(h.feedthrough(0));
        let u: Vec<f64> = (0..n).flat_map(|k| [k as f64, 1.0]).collect();
        let y = &h.run(&[&u], n)[0];
        for (j, sigma) in [(0usize, 0.05), (1, 2.0)] {
            let e: Vec<f64> = (0..n).map(|k| y[2 * k + j] - u[2 * k + j]).collect();
            let mean = e.iter().sum::<f64>() / n as f64;
            let std = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
            assert!(
                mean.abs() < 4.0 * sigma / (n as f64).sqrt(),
                "{j}: mean {mean}"
            );
            assert!(
                (std / sigma - 1.0).abs() < 4.0 / (2.0 * n as f64).sqrt(),
                "{j}: std {std}"
            );
        }
        let c: f64 = (0..n)
            .map(|k| (y[2 * k] - u[2 * k]) / 0.05 * (y[2 * k + 1] - u[2 * k + 1]) / 2.0)
            .sum::<f64>()
            / n as f64;
        assert!(c.abs() < 4.0 / (n as f64).sqrt(), "correlation {c}");
    }

    /// Same seed, same numbers (also after reset); another seed or another block id, other numbers; σ = 0 is
    /// the identity; the bare-number σ is broadcast to the inferred shape.
    #[test]
    fn deterministic_per_seed() {
        let run = |b: Box<dyn Block>| {
            let mut h = Harness::from_block(b, &[v(3)]).unwrap();
            let a = h.run(&[&[0.0; 30]], 10)[0].clone();
            h.reset();
            let b = h.run(&[&[0.0; 30]], 10)[0].clone();
            assert_eq!(a, b);
            a
        };
        let a = run(build_seeded("sigma: 1.0", 7));
        assert_eq!(a, run(build_seeded("sigma: 1.0", 7)));
        assert_ne!(a, run(build_seeded("sigma: 1.0", 8)));
        assert!(a.iter().all(|x| x.is_finite() && *x != 0.0));
        let mut h = Harness::new("GaussianNoise", "sigma: 0", &[v(3)]);
        assert_close(&h.run(&[&[1.0, 2.0, 3.0]], 1)[0], &[1.0, 2.0, 3.0]);
    }

    #[test]
    fn bad_sigma() {
        let e = build_err("GaussianNoise", "sigma: [0.1, -1]");
        assert!(e.contains("zero or positive"), "{e}");
        let e = build_err("GaussianNoise", "");
        assert!(e.contains("missing parameter `sigma`"), "{e}");
        let mut b = build("GaussianNoise", "sigma: [1, 1]").ok().unwrap();
        assert!(b.infer(&[v(3)]).is_err());
    }
}
