//! What the desired-trajectory blocks (`CircleTrajectory`, `Lissajous`) share: the same four outputs, so that one
//! replaces the other in a diagram (`--set 'traj=Lissajous(…)'`), and the hold that reproduces a slower trajectory
//! topic (S2.4 `traj_hold_steps`).

use crate::ports::ports;
use ctrlgraph_core::{BlockSpec, Outputs, PortSpec, Shape, Tick};

/// Output `qd`.
pub(crate) const OUT_QD: usize = 0;
/// Output `dqd`.
pub(crate) const OUT_DQD: usize = 1;
/// Output `ddqd`.
pub(crate) const OUT_DDQD: usize = 2;
/// Output `qd_exact`.
pub(crate) const OUT_QD_EXACT: usize = 3;

/// No inputs; the (held) reference, its velocity and acceleration, and the never-held reference.
pub(crate) fn spec() -> BlockSpec {
    BlockSpec {
        inputs: vec![],
        outputs: ports![
            OUT_QD => PortSpec::output("qd", Shape::vector(4))
                .unit("pose")
                .doc("desired pose qᵈ (held)"),
            OUT_DQD => PortSpec::output("dqd", Shape::vector(4))
                .unit("twist")
                .doc("desired velocity q̇ᵈ (held)"),
            OUT_DDQD => PortSpec::output("ddqd", Shape::vector(4))
                .unit("accel")
                .doc("desired acceleration q̈ᵈ (held)"),
            OUT_QD_EXACT => PortSpec::output("qd_exact", Shape::vector(4))
                .unit("pose")
                .doc("qᵈ at tick.t, never held (metrics)"),
        ],
    }
}

/// Writes the outputs of the path `eval(t) = [qᵈ, q̇ᵈ, q̈ᵈ]`: the first three at the start of the current hold
/// (`hold` base ticks of `base_period`; 1 = no hold), `qd_exact` at `tick.t` (evaluated again only when held).
pub(crate) fn write(
    tick: &Tick,
    hold: u64,
    base_period: f64,
    y: &mut Outputs,
    eval: impl Fn(f64) -> [[f64; 4]; 3],
) {
    let held = hold > 1;
    let th = if held {
        (tick.index - tick.index % hold) as f64 * base_period
    } else {
        tick.t
    };
    let [qd, dqd, ddqd] = eval(th);
    y.set(OUT_QD, &qd);
    y.set(OUT_DQD, &dqd);
    y.set(OUT_DDQD, &ddqd);
    let exact = if held { eval(tick.t)[0] } else { qd };
    y.set(OUT_QD_EXACT, &exact);
}
