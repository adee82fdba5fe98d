//! The matrix exponential and the zero-order-hold discretisation built on it, at planning and analysis time
//! (never per tick): `TransferFunction(c2d: "zoh")` and the continuous part of a linearised diagram.
//!
//! Scaling and squaring with a diagonal Padé approximant of degree 6 (Moler & Van Loan, "Nineteen dubious ways",
//! method 3; MATLAB's `expmdemo1`): A is scaled by 2⁻ˢ until ‖A/2ˢ‖∞ ≤ ½, where the [6/6] approximant's relative
//! error is below 2^(3−2q)·(q!)²/((2q)!(2q+1)!) ≈ 3.4·10⁻¹⁶ for q = 6, and the result is squared s times.

use nalgebra::DMatrix;

/// Degree of the Padé approximant.
const Q: usize = 6;

/// e^A for a square matrix `a`; `None` when the result is not finite (A too large for f64, or not finite).
pub fn expm(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    assert!(a.is_square(), "expm of a non-square matrix");
    let n = a.nrows();
    if !a.iter().all(|x| x.is_finite()) {
        return None;
    }
    // ∞-norm: largest absolute row sum.
    let norm = a
        .row_iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    if s > 1000 {
        return None;
    }
    let x = a * 0.5f64.powi(s);
    // N = Σ c_k X^k, D = Σ (−1)^k c_k X^k with c_0 = 1, c_k = c_(k−1)·(q − k + 1)/(k(2q − k + 1)).
    let mut c = 1.0;
    let mut p = DMatrix::<f64>::identity(n, n);
    let mut num = DMatrix::<f64>::identity(n, n);
    let mut den = DMatrix::<f64>::identity(n, n);
    for k in 1..=Q {
        c *= (Q - k + 1) as f64 / (k * (2 * Q - k + 1)) as f64;
        p = &p * &x;
        num += &p * c;
        if k % 2 == 0 {
            den += &p * c;
        } else {
            den -= &p * c;
        }
    }
    let mut e = den.lu().solve(&num)?;
    for _ in 0..s {
        e = &e * &e;
    }
    e.iter().all(|v| v.is_finite()).then_some(e)
}

/// Zero-order-hold discretisation at period `t`: the top blocks of exp([[A, B], [0, 0]]·t) are A_d and B_d.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, t: f64) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * t));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * t));
    let e = expm(&aug)?;
    Some((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::expm;
    use nalgebra::DMatrix;

    #[track_caller]
    fn assert_rel(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
        let scale = b.amax().max(1.0);
        assert!(
            (a - b).amax() <= tol * scale,
            "\n  actual:   {a}\n  expected: {b}"
        );
    }

    #[test]
    fn diagonal_and_zero() {
        let d: [f64; 5] = [1.0, -2.0, 0.5, 0.0, 7.5];
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&d));
        let want = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            5,
            d.iter().map(|x: &f64| x.exp()),
        ));
        assert_rel(&expm(&a).unwrap(), &want, 1e-14);
        let z = DMatrix::<f64>::zeros(3, 3);
        assert_eq!(expm(&z).unwrap(), DMatrix::identity(3, 3));
    }

    #[test]
    fn rotation_generator_gives_a_rotation() {
        // exp([[0, −θ], [θ, 0]]) = [[cos θ, −sin θ], [sin θ, cos θ]]; θ = 10 needs several squarings.
        for theta in [0.3, 1.0, 10.0] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, -theta, theta, 0.0]);
            let (s, c) = f64::sin_cos(theta);
            let want = DMatrix::from_row_slice(2, 2, &[c, -s, s, c]);
            assert_rel(&expm(&a).unwrap(), &want, 1e-13);
        }
    }

    #[test]
    fn nilpotent_and_jordan_block() {
        // exp([[λ, 1], [0, λ]]) = e^λ [[1, 1], [0, 1]].
        for l in [0.0, -3.0, 2.0] {
            let a = DMatrix::from_row_slice(2, 2, &[l, 1.0, 0.0, l]);
            let e = f64::exp(l);
            let want = DMatrix::from_row_slice(2, 2, &[e, e, 0.0, e]);
            assert_rel(&expm(&a).unwrap(), &want, 1e-14);
        }
    }

    #[test]
    fn overflow_and_nan_are_none() {
        assert!(expm(&DMatrix::from_element(1, 1, 1000.0)).is_none());
        assert!(expm(&DMatrix::from_element(1, 1, f64::NAN)).is_none());
    }
}
