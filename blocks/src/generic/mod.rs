//! The `generic` family: domain-free building blocks every diagram needs.
//!
//! - sources: [`Constant`](constant::Constant), [`Step`](step::Step), [`Sine`](sine::Sine), [`Clock`](clock::Clock),
//!   [`TimeSeries`](time_series::TimeSeries);
//! - math: [`Gain`](gain::Gain), [`Sum`](sum::Sum), [`Product`](product::Product),
//!   [`Saturation`](saturation::Saturation), [`MathFunction`](math_function::MathFunction),
//!   [`Expr`](expr::Expr) (outputs written as expressions), [`Lookup1D`](lookup1d::Lookup1D),
//!   [`DeadZone`](dead_zone::DeadZone);
//! - routing: [`Concat`](concat::Concat), [`Select`](select::Select), [`Split`](split::Split),
//!   [`Switch`](switch::Switch);
//! - discrete dynamics: [`UnitDelay`](unit_delay::UnitDelay), [`ZeroOrderHold`](zero_order_hold::ZeroOrderHold),
//!   [`DiscreteStateSpace`](state_space::DiscreteStateSpace),
//!   [`DiscreteIntegrator`](integrator::DiscreteIntegrator), [`RateLimiter`](rate_limiter::RateLimiter);
//! - sinks: [`Probe`](probe::Probe).
//!
//! One file per kind, each with its parameters, its block, its `register` function and its tests. Shapes follow one
//! rule throughout (see [`values`]): a parameter written as a bare number broadcasts and leaves the shape to be
//! inferred from the input; a list or a matrix fixes it. Blocks with state or no feedthrough (delays,
//! integrators, strictly proper systems) fix their shapes from parameters whenever they can, because they are the
//! blocks that close feedback loops, where shapes cannot be inferred by following the wires.

pub mod clock;
pub mod concat;
pub mod constant;
pub mod dead_zone;
pub mod expr;
pub mod gain;
pub mod gaussian_noise;
pub mod integrator;
pub mod lookup1d;
mod mat;
pub mod math_function;
mod nary;
pub mod probe;
pub mod product;
pub mod rate_limiter;
pub mod saturation;
pub mod select;
pub mod sine;
pub mod split;
pub mod state_space;
pub mod step;
pub mod sum;
pub mod switch;
pub mod time_series;
pub mod unit_delay;
pub mod values;
pub mod zero_order_hold;

#[cfg(test)]
pub(crate) mod testutil;

use ctrlgraph_core::Registry;

/// Registers every generic kind.
pub fn register(r: &mut Registry) {
    constant::register(r);
    step::register(r);
    sine::register(r);
    clock::register(r);
    gain::register(r);
    sum::register(r);
    product::register(r);
    saturation::register(r);
    concat::register(r);
    select::register(r);
    split::register(r);
    unit_delay::register(r);
    zero_order_hold::register(r);
    state_space::register(r);
    integrator::register(r);
    math_function::register(r);
    expr::register(r);
    probe::register(r);
    gaussian_noise::register(r);
    time_series::register(r);
    switch::register(r);
    lookup1d::register(r);
    rate_limiter::register(r);
    dead_zone::register(r);
}

#[cfg(test)]
mod tests {
    use ctrlgraph_core::{PortShape, Shape};

    /// Every kind's catalog example builds, and once its inferred inputs are given shapes (taken from the
    /// example's own fixed ports where it has them, [4] otherwise) every port is fixed and two ticks run.
    #[test]
    fn every_example_builds_and_resolves() {
        let r = super::testutil::registry();
        assert_eq!(r.kinds().filter(|k| k.family == "generic").count(), 24);
        for k in r.kinds().filter(|k| k.family == "generic") {
            assert!(
                !k.doc.is_empty() && (k.params)().iter().all(|p| !p.doc.is_empty()),
                "{}",
                k.name
            );
            let spec = k
                .example_spec()
                .unwrap_or_else(|e| panic!("{} example: {e}", k.name));
            let shapes: Vec<Shape> = spec
                .inputs
                .iter()
                .map(|p| match p.shape {
                    PortShape::Fixed(s) => s,
                    PortShape::Inferred => Shape::vector(4),
                })
                .collect();
            let b = super::testutil::build(k.name, k.example).unwrap();
            let mut h = super::testutil::Harness::from_block(b, &shapes)
                .unwrap_or_else(|e| panic!("{} example: {e}", k.name));
            assert!(
                h.spec
                    .inputs
                    .iter()
                    .chain(&h.spec.outputs)
                    .all(|p| p.shape != PortShape::Inferred),
                "{}: a port is still inferred",
                k.name
            );
            let ones: Vec<Vec<f64>> = shapes.iter().map(|s| vec![1.0; 2 * s.len()]).collect();
            let ins: Vec<&[f64]> = ones.iter().map(|v| v.as_slice()).collect();
            let y = h.run(&ins, 2);
            assert!(
                y.iter().flatten().all(|x| x.is_finite()),
                "{}: {y:?}",
                k.name
            );
        }
    }
}
