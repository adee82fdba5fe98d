//! Quadrotor family: the Bebop 2 model math ([`model`]), the simulated world ([`world`]), and the blocks that
//! expose them in a diagram (`CircleTrajectory`, `BebopPlant`, `WindGusts`, `VelocityEstimator`).

pub mod bebop_plant;
pub mod circle_trajectory;
pub mod model;
pub mod velocity;
pub mod wind_gusts;
pub mod world;

use ctrlgraph_core::{ParamError, Registry};

/// Registers the family's kinds.
pub fn register(r: &mut Registry) {
    circle_trajectory::register(r);
    bebop_plant::register(r);
    wind_gusts::register(r);
    velocity::register(r);
}

/// Checks that parameter `name` has exactly `N` entries and copies it; records an error (and returns zeros)
/// otherwise, so that a constructor reports every bad parameter at once.
pub(crate) fn fixed<const N: usize>(name: &str, v: &[f64], errs: &mut Vec<ParamError>) -> [f64; N] {
    let mut a = [0.0; N];
    if v.len() == N {
        a.copy_from_slice(v);
    } else {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must have {N} entries, got {}", v.len()),
            )
            .hint(format!("write `{name}` as a list of {N} numbers")),
        );
    }
    a
}

/// Like [`fixed`], but a single entry is broadcast to all `N` (e.g. `r: [0.15]`).
pub(crate) fn fixed_or_scalar<const N: usize>(
    name: &str,
    v: &[f64],
    errs: &mut Vec<ParamError>,
) -> [f64; N] {
    if v.len() == 1 {
        [v[0]; N]
    } else if v.len() == N {
        fixed(name, v, errs)
    } else {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must have 1 or {N} entries, got {}", v.len()),
            )
            .hint(format!(
                "write `{name}` as [value] or a list of {N} numbers"
            )),
        );
        [0.0; N]
    }
}

/// Records an error unless `v > 0` (periods, masses, time constants that divide).
pub(crate) fn positive(name: &str, v: f64, errs: &mut Vec<ParamError>) {
    if !(v > 0.0 && v.is_finite()) {
        errs.push(ParamError::new(
            name,
            format!("`{name}` must be a positive number, got {v}"),
        ));
    }
}

/// Records an error unless `v ≥ 0`.
pub(crate) fn non_negative(name: &str, v: f64, errs: &mut Vec<ParamError>) {
    if !(v >= 0.0 && v.is_finite()) {
        errs.push(ParamError::new(
            name,
            format!("`{name}` must be zero or positive, got {v}"),
        ));
    }
}

/// Reads the γ parameter (8 entries, odd ones non-zero because Γ is inverted by eq 4 and eq 18).
pub(crate) fn gamma_param(name: &str, v: &[f64], errs: &mut Vec<ParamError>) -> [f64; 8] {
    let g: [f64; 8] = fixed(name, v, errs);
    if v.len() == 8 && (0..4).any(|i| g[2 * i] == 0.0) {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` has a zero command gain (entries 1, 3, 5, 7)"),
            )
            .hint("Γ must be invertible; use the identified values of S1"),
        );
    }
    g
}

/// Turns collected errors into the constructor's result.
pub(crate) fn finish<T>(
    errs: Vec<ParamError>,
    value: impl FnOnce() -> T,
) -> Result<T, Vec<ParamError>> {
    if errs.is_empty() {
        Ok(value())
    } else {
        Err(errs)
    }
}
