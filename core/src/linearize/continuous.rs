//! The continuous part of a linear model: the rows of x⁺ for the continuous states.
//!
//! Over one tick the solver integrates ẋ_c = f(x_c, u) from t to t + T with every signal outside the continuous
//! part held at its value of the output phase (a zero-order hold; see `plan::continuous`), while the blocks of the
//! continuous part are re-evaluated at every stage. Linearised, with ξ the continuous states inside the tick and
//! z the held signals, rows over [x₀; w] like every signal of the model (constant over the tick):
//!
//! ξ' = F ξ + G z, so ξ(t + T) = Φ ξ(t) + Γ z, with [[Φ, Γ], [0, I]] = exp([[F, G], [0, 0]]·T),
//!
//! the zero-order-hold discretisation (scipy's `cont2discrete(method="zoh")`), exact for the linear model; ξ(t)
//! is the continuous part of the state rows at the tick. F includes the loops closed inside the continuous part (a gain feeding an
//! integrator back on itself), which the held signals of a discrete model would miss.

use super::expm::expm;
use super::local::{axpy, state_row, Local};
use super::Entry;
use nalgebra::DMatrix;

/// Fills the rows of `xn` (over [x₀; w]) of the continuous states after the tick, from their rows `x` at the tick
/// and the output phase's signal rows `y`.
pub(super) fn discretise(m: &Local, y: &[f64], x: &[f64], xn: &mut [f64]) -> Result<(), String> {
    let plan = m.plan;
    let Some(c) = plan.cont.as_deref() else {
        return Ok(());
    };
    let nc = c.states.last().map_or(0, |s| s.x0 + s.n);
    let cols = m.cols();
    // Signal rows inside the tick over [ξ; x; w]: held signals are the output phase's rows.
    let wide = nc + cols;
    let mut yc = vec![0.0; plan.buf.len() * wide];
    for (row, held) in yc.chunks_mut(wide).zip(y.chunks(cols)) {
        row[nc..].copy_from_slice(held);
    }
    let mut xi = vec![usize::MAX; plan.blocks.len()];
    for s in &c.states {
        xi[s.block] = s.x0;
    }
    // The blocks the solver re-evaluates at each stage, in its order: rows over ξ instead of x.
    for &i in &c.eval {
        let b = plan.schedule.output[i].block as usize;
        let u = m.inputs(b, &yc, wide, nc + m.n);
        let (o0, o1) = plan.out_region[b];
        let j = &m.jac[b];
        let ns = plan.blocks[b].cont_len();
        let mu = u.len() / wide;
        for r in 0..o1 - o0 {
            let row = &mut yc[(o0 + r) * wide..(o0 + r + 1) * wide];
            row.fill(0.0);
            for s in 0..ns {
                row[xi[b] + s] += j.c[r * ns + s];
            }
            for (q, urow) in u.chunks(wide).enumerate().take(mu) {
                let d = j.d[r * mu + q];
                if d != 0.0 {
                    row.iter_mut().zip(urow).for_each(|(o, v)| *o += d * v);
                }
            }
        }
        for (w, e) in m.entries.iter().enumerate() {
            if let Entry::Output { offset } = *e {
                if (o0..o1).contains(&offset) {
                    yc[offset * wide + nc + m.n + w] += 1.0;
                }
            }
        }
    }
    // [[F, G], [0, 0]]·T.
    let dt = plan.base_period;
    let mut aug = DMatrix::<f64>::zeros(wide, wide);
    for s in &c.states {
        let u = m.inputs(s.block, &yc, wide, nc + m.n);
        let mu = u.len() / wide;
        let j = &m.jac[s.block];
        for r in 0..s.n {
            let i = s.x0 + r;
            for q in 0..s.n {
                aug[(i, s.x0 + q)] += j.a[r * s.n + q] * dt;
            }
            for (q, urow) in u.chunks(wide).enumerate().take(mu) {
                let bq = j.b[r * mu + q];
                if bq != 0.0 {
                    for (col, v) in urow.iter().enumerate() {
                        aug[(i, col)] += bq * v * dt;
                    }
                }
            }
        }
    }
    let e = expm(&aug).ok_or_else(|| {
        format!(
            "the continuous part's linear model over one tick of {dt} s has no finite matrix exponential (a \
             pole faster than f64 can hold over a tick, or a non-finite Jacobian); shorten the period"
        )
    })?;
    // ξ(t + T) = Φ ξ(t) + Γ z, with ξ(t) the continuous states' rows at the tick.
    for s in &c.states {
        for r in 0..s.n {
            let i = s.x0 + r;
            let at = m.xo[s.block] + r;
            let mut row: Vec<f64> = (0..cols).map(|col| e[(i, nc + col)]).collect();
            for s2 in &c.states {
                for q in 0..s2.n {
                    axpy(
                        &mut row,
                        e[(i, s2.x0 + q)],
                        state_row(x, m.xo[s2.block] + q, cols),
                    );
                }
            }
            xn[at * cols..(at + 1) * cols].copy_from_slice(&row);
        }
    }
    Ok(())
}
