//! Dense linear algebra of run-time size for design and analysis, on `faer`: Riccati equations (discrete by the
//! structured doubling algorithm, continuous by the matrix sign function with a Newton refinement), eigenvalues,
//! and pole placement for small systems. Plan-time and analysis code only: everything here allocates.

pub use faer;

use faer::linalg::solvers::{DenseSolveCore, Solve, SolveLstsq};
use faer::{c64, Mat};

/// A dense matrix (column-major).
pub type M = Mat<f64>;

/// A matrix from a list of rows (every row the same length, checked by the caller).
pub fn from_rows(rows: &[Vec<f64>]) -> M {
    let c = rows.first().map_or(0, Vec::len);
    M::from_fn(rows.len(), c, |i, j| rows[i][j])
}

/// The rows of a matrix.
pub fn to_rows(m: &M) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// A matrix from column-major data (the layout of a signal).
pub fn from_col_major(rows: usize, cols: usize, data: &[f64]) -> M {
    M::from_fn(rows, cols, |i, j| data[j * rows + i])
}

/// The matrix as column-major data.
pub fn col_major(m: &M) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for j in 0..m.ncols() {
        v.extend((0..m.nrows()).map(|i| m[(i, j)]));
    }
    v
}

/// The identity.
pub fn eye(n: usize) -> M {
    M::identity(n, n)
}

/// a⁻¹ b by LU with partial pivoting.
pub fn solve(a: &M, b: &M) -> M {
    a.partial_piv_lu().solve(b)
}

/// a⁻¹.
pub fn inv(a: &M) -> M {
    a.partial_piv_lu().inverse()
}

/// Frobenius norm.
pub fn norm(a: &M) -> f64 {
    a.norm_l2()
}

/// (a + aᵀ)/2.
pub fn sym(a: &M) -> M {
    M::from_fn(a.nrows(), a.ncols(), |i, j| 0.5 * (a[(i, j)] + a[(j, i)]))
}

/// Whether every entry is finite.
pub fn finite(a: &M) -> bool {
    (0..a.ncols()).all(|j| (0..a.nrows()).all(|i| a[(i, j)].is_finite()))
}

/// Eigenvalues of a square real matrix, as (re, im), sorted by decreasing modulus then by real and imaginary part
/// (a stable order for reports and comparisons).
pub fn eigenvalues(a: &M) -> Result<Vec<(f64, f64)>, String> {
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    if !finite(a) {
        return Err("the matrix has a NaN or infinite entry".into());
    }
    let ev: Vec<c64> = a
        .eigenvalues()
        .map_err(|e| format!("the eigenvalue iteration did not converge ({e:?})"))?;
    let mut v: Vec<(f64, f64)> = ev.iter().map(|z| (z.re, z.im)).collect();
    v.sort_by(|x, y| {
        let (mx, my) = (x.0.hypot(x.1), y.0.hypot(y.1));
        my.total_cmp(&mx)
            .then(y.0.total_cmp(&x.0))
            .then(y.1.total_cmp(&x.1))
    });
    Ok(v)
}

/// Largest eigenvalue modulus.
pub fn spectral_radius(a: &M) -> Result<f64, String> {
    Ok(eigenvalues(a)?
        .iter()
        .map(|(r, i)| r.hypot(*i))
        .fold(0.0, f64::max))
}

/// Largest real part of the eigenvalues.
pub fn spectral_abscissa(a: &M) -> Result<f64, String> {
    Ok(eigenvalues(a)?
        .iter()
        .map(|(r, _)| *r)
        .fold(f64::NEG_INFINITY, f64::max))
}

/// Checks that `r` is symmetric positive definite (a Cholesky factorisation exists).
pub fn positive_definite(r: &M) -> bool {
    let s = norm(r).max(1.0);
    let symmetric =
        (0..r.nrows()).all(|i| (0..i).all(|j| (r[(i, j)] - r[(j, i)]).abs() <= 1e-12 * s));
    symmetric && r.llt(faer::Side::Lower).is_ok()
}

/// The solution X of a Riccati equation and the gain K of the feedback u = −K x it gives.
#[derive(Clone, Debug)]
pub struct Riccati {
    /// The stabilising solution.
    pub x: M,
    /// The gain.
    pub k: M,
    /// The closed-loop eigenvalues (of A − B K), as (re, im).
    pub poles: Vec<(f64, f64)>,
}

/// Folds the cross weight S of x'Qx + 2x'Su + u'Ru into A and Q: A − B R⁻¹ Sᵀ and Q − S R⁻¹ Sᵀ.
fn without_cross(a: &M, b: &M, q: &M, r: &M, s: Option<&M>) -> (M, M) {
    match s {
        Some(s) => {
            let rst = solve(r, &s.transpose().to_owned());
            (a - b * &rst, q - s * &rst)
        }
        None => (a.clone(), q.clone()),
    }
}

/// The stabilising solution of the discrete algebraic Riccati equation
/// AᵀXA − X − (AᵀXB + S)(R + BᵀXB)⁻¹(BᵀXA + Sᵀ) + Q = 0 and K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ), by the structured doubling
/// algorithm (Chu, Fan and Lin 2005: quadratic convergence, inverses of I + GH only). Fails, saying why, when no
/// stabilising solution exists.
pub fn dare(a: &M, b: &M, q: &M, r: &M, s: Option<&M>) -> Result<Riccati, String> {
    let n = a.nrows();
    let (mut ak, mut hk) = without_cross(a, b, q, r, s);
    let mut gk = b * solve(r, &b.transpose().to_owned());
    let mut converged = false;
    for _ in 0..200 {
        let w = eye(n) + &gk * &hk;
        let lu = w.partial_piv_lu();
        let wa = lu.solve(&ak);
        let wg = lu.solve(&gk);
        let a1 = &ak * &wa;
        let g1 = sym(&(&gk + &ak * &wg * ak.transpose())); // G + A W⁻¹ G Aᵀ
        let h1 = sym(&(&hk + ak.transpose() * &hk * &wa)); // H + Aᵀ H W⁻¹ A
        if !finite(&h1) || !finite(&a1) || !finite(&g1) {
            break;
        }
        let step = norm(&(&h1 - &hk));
        (ak, gk, hk) = (a1, g1, h1);
        if step <= 1e-14 * norm(&hk).max(f64::MIN_POSITIVE) {
            converged = true;
            break;
        }
    }
    let x = hk;
    let bt = b.transpose().to_owned();
    let mut rhs = &bt * &x * a;
    if let Some(s) = s {
        rhs += s.transpose();
    }
    let k = solve(&(r + &bt * &x * b), &rhs);
    let closed = a - b * &k;
    let poles = eigenvalues(&closed).unwrap_or_default();
    let rho = poles
        .iter()
        .map(|(re, im)| re.hypot(*im))
        .fold(0.0, f64::max);
    if !converged || !finite(&x) || !finite(&k) || poles.is_empty() && n > 0 || rho >= 1.0 {
        return Err(format!(
            "the discrete Riccati equation has no stabilising solution (closed-loop spectral radius {}): (A, B) is \
             not stabilisable, or (A, Q) has an unobservable mode on the unit circle; check that every unstable \
             mode of A is reachable from B and weighted by Q",
            if rho.is_finite() && !poles.is_empty() { format!("{rho:.6}") } else { "undefined".into() }
        ));
    }
    Ok(Riccati { x, k, poles })
}

/// The stabilising solution of the continuous algebraic Riccati equation
/// AᵀX + XA − (XB + S)R⁻¹(BᵀX + Sᵀ) + Q = 0 and K = R⁻¹(BᵀX + Sᵀ): the matrix sign function of the Hamiltonian
/// (Newton's iteration with Frobenius-norm scaling), then Newton–Kleinman refinement steps on the residual.
pub fn care(a: &M, b: &M, q: &M, r: &M, s: Option<&M>) -> Result<Riccati, String> {
    let n = a.nrows();
    let (a0, q0) = without_cross(a, b, q, r, s);
    let g = b * solve(r, &b.transpose().to_owned());
    let mut z = M::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => a0[(i, j)],
        (true, false) => -g[(i, j - n)],
        (false, true) => -q0[(i - n, j)],
        (false, false) => -a0[(j - n, i - n)],
    });
    let mut converged = false;
    for it in 0..200 {
        let zi = inv(&z);
        if !finite(&zi) {
            break;
        }
        // Scaling speeds the first steps; the last ones are unscaled so the fixed point is exact.
        let c = if it < 30 {
            (norm(&zi) / norm(&z)).sqrt()
        } else {
            1.0
        };
        let z1 = (&z * c + &zi * (1.0 / c)) * 0.5;
        let step = norm(&(&z1 - &z));
        z = z1;
        if step <= 1e-13 * norm(&z) {
            converged = true;
            break;
        }
    }
    let fail = |why: &str| {
        format!(
            "the continuous Riccati equation has no stabilising solution ({why}): (A, B) is not stabilisable, or \
             (A, Q) has an unobservable mode on the imaginary axis; check that every unstable mode of A is \
             reachable from B and weighted by Q"
        )
    };
    if !converged {
        return Err(fail("the sign iteration did not converge"));
    }
    // (sign(H) + I)[I; X] = 0: [W12; W22 + I] X = −[W11 + I; W21], solved in the least-squares sense.
    let lhs = M::from_fn(2 * n, n, |i, j| {
        if i < n {
            z[(i, n + j)]
        } else {
            z[(i, n + j)] + if i - n == j { 1.0 } else { 0.0 }
        }
    });
    let rhs = M::from_fn(2 * n, n, |i, j| {
        -(z[(i, j)] + if i == j { 1.0 } else { 0.0 })
    });
    let mut x = sym(&lhs.qr().solve_lstsq(&rhs));
    // Newton–Kleinman: (A − G X)ᵀ Δ + Δ (A − G X) = −Res(X); two steps take X to working precision.
    if n <= 40 {
        for _ in 0..2 {
            let ac = &a0 - &g * &x;
            let res = a0.transpose() * &x + &x * &a0 - &x * &g * &x + &q0;
            let d = lyapunov(&ac.transpose().to_owned(), &(-&res));
            if !finite(&d) {
                break;
            }
            x = sym(&(&x + &d));
        }
    }
    let bt = b.transpose().to_owned();
    let mut rhs = &bt * &x;
    if let Some(s) = s {
        rhs += s.transpose();
    }
    let k = solve(r, &rhs);
    let closed = a - b * &k;
    let poles = eigenvalues(&closed).unwrap_or_default();
    let alpha = poles.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    if !finite(&x) || !finite(&k) || poles.is_empty() && n > 0 || alpha >= 0.0 {
        return Err(fail(&format!(
            "closed-loop spectral abscissa {}",
            if alpha.is_finite() {
                format!("{alpha:.6}")
            } else {
                "undefined".into()
            }
        )));
    }
    Ok(Riccati { x, k, poles })
}

/// X with F X + X Fᵀ = C (continuous Lyapunov form), by the Kronecker form (small n only: n² unknowns).
pub fn lyapunov(f: &M, c: &M) -> M {
    let n = f.nrows();
    // vec(F X + X Fᵀ) = (I ⊗ F + F ⊗ I) vec(X), column-major vec.
    let k = M::from_fn(n * n, n * n, |r, s| {
        let (i, j) = (r % n, r / n);
        let (p, q) = (s % n, s / n);
        let mut v = 0.0;
        if q == j {
            v += f[(i, p)];
        }
        if p == i {
            v += f[(j, q)];
        }
        v
    });
    let rhs = M::from_fn(n * n, 1, |r, _| c[(r % n, r / n)]);
    let v = solve(&k, &rhs);
    M::from_fn(n, n, |i, j| v[(j * n + i, 0)])
}

/// A gain K with eig(A − B K) = `poles` (given as (re, im); complex ones in conjugate pairs), by Ackermann's
/// formula on one input direction: for several inputs, u = f v with the first of f = (1, …, 1), e₁, …, e_m that
/// leaves (A, B f) controllable. For small systems (the controllability matrix's conditioning grows fast with n).
pub fn place(a: &M, b: &M, poles: &[(f64, f64)]) -> Result<M, String> {
    let n = a.nrows();
    let m = b.ncols();
    if poles.len() != n {
        return Err(format!(
            "{} poles for a system of {n} states: give exactly {n}",
            poles.len()
        ));
    }
    check_conjugate_pairs(poles)?;
    let phi = char_poly_of(a, poles);
    let mut directions = vec![M::from_fn(m, 1, |_, _| 1.0)];
    directions.extend((0..m).map(|k| M::from_fn(m, 1, |i, _| if i == k { 1.0 } else { 0.0 })));
    // The singular values of the best-conditioned direction's controllability matrix, for the error.
    let mut best: Option<Vec<f64>> = None;
    for f in directions {
        let ctrb = controllability(a, &(b * &f));
        let sv = ctrb
            .singular_values()
            .map_err(|e| format!("SVD failed: {e:?}"))?;
        let (smax, smin) = (
            sv.first().copied().unwrap_or(0.0),
            sv.last().copied().unwrap_or(0.0),
        );
        if best.as_ref().is_none_or(|b| ratio(&sv) > ratio(b)) {
            best = Some(sv.clone());
        }
        if smax == 0.0 || smin <= PLACE_RTOL * smax {
            continue;
        }
        // k = e_nᵀ C⁻¹ φ(A): the last row of C⁻¹ φ(A).
        let sol = solve(&ctrb, &phi);
        let k1 = M::from_fn(1, n, |_, j| sol[(n - 1, j)]);
        let k = &f * &k1;
        if finite(&k) {
            return Ok(k);
        }
    }
    Err(rank_deficient(n, &best.unwrap_or_default()))
}

/// Ackermann's formula solves with the controllability matrix C: below σ_min/σ_max = 1e-12 the gain's error
/// (about cond(C)·ε relative) is no longer small, so the poles would not be where asked.
const PLACE_RTOL: f64 = 1e-12;

/// σ_min/σ_max of singular values sorted largest first (0 for none or all zero).
fn ratio(sv: &[f64]) -> f64 {
    match (sv.first(), sv.last()) {
        (Some(&hi), Some(&lo)) if hi > 0.0 => lo / hi,
        _ => 0.0,
    }
}

/// [b, Ab, …, Aⁿ⁻¹b] of one input column `bf`.
fn controllability(a: &M, bf: &M) -> M {
    let n = a.nrows();
    let mut ctrb = M::zeros(n, n);
    let mut col = bf.clone();
    for j in 0..n {
        for i in 0..n {
            ctrb[(i, j)] = col[(i, 0)];
        }
        col = a * &col;
    }
    ctrb
}

/// Why no direction was usable, in numbers: the numerical rank of the controllability matrix at the tolerance
/// Ackermann needs, and whether it still has full rank above rounding (n·ε·σ_max, numpy's `matrix_rank`): a
/// pair such as 13 distinct real modes driven by one input is controllable, only too ill-conditioned here.
fn rank_deficient(n: usize, sv: &[f64]) -> String {
    let smax = sv.first().copied().unwrap_or(0.0);
    let smin = sv.last().copied().unwrap_or(0.0);
    let tol = PLACE_RTOL * smax;
    let round = n as f64 * f64::EPSILON * smax;
    let rank = |t: f64| sv.iter().filter(|&&s| s > t).count();
    let cond = if smin > 0.0 {
        format!("{:.3e}", smax / smin)
    } else {
        "infinite".to_string()
    };
    let numbers = format!(
        "the controllability matrix [b, Ab, …, Aⁿ⁻¹b] (best input direction) is numerically rank-deficient: \
         numerical rank {} of {n} at the tolerance 1e-12·σ_max = {tol:.3e} (singular values σ_max = {smax:.3e} \
         to σ_min = {smin:.3e}, condition {cond})",
        rank(tol)
    );
    if smax > 0.0 && rank(round) == n {
        format!(
            "{numbers}; above rounding (n·ε·σ_max = {round:.3e}) it has full rank {n}, so (A, B) is controllable \
             but too ill-conditioned for Ackermann's formula to place the poles accurately: use a smaller model \
             (n ≲ 10), rescale the states, or design the gain with Dlqr"
        )
    } else {
        format!(
            "{numbers}; its rank above rounding (n·ε·σ_max = {round:.3e}) is {} of {n}: (A, B) is not \
             controllable, or so ill-conditioned that rounding hides a mode; no input direction reaches every \
             state, so the poles cannot all be placed",
            rank(round)
        )
    }
}

fn check_conjugate_pairs(poles: &[(f64, f64)]) -> Result<(), String> {
    for (i, p) in poles.iter().enumerate() {
        if !p.0.is_finite() || !p.1.is_finite() {
            return Err(format!("pole {i} is not finite"));
        }
        if p.1 != 0.0 {
            let pairs_with = |q: &(f64, f64)| q.0 == p.0 && q.1 == -p.1;
            let same = poles.iter().filter(|q| **q == *p).count();
            let conj = poles.iter().filter(|q| pairs_with(q)).count();
            if same != conj {
                return Err(format!(
                    "pole {i} ({} {} {}i) has no conjugate: complex poles must come in pairs, e.g. [0.9, 0.1] and \
                     [0.9, -0.1]",
                    p.0,
                    if p.1 < 0.0 { '-' } else { '+' },
                    p.1.abs()
                ));
            }
        }
    }
    Ok(())
}

/// φ(A) = Π (A − pᵢ I), with the conjugate pairs multiplied as real quadratics.
fn char_poly_of(a: &M, poles: &[(f64, f64)]) -> M {
    let n = a.nrows();
    let mut phi = eye(n);
    let mut used = vec![false; poles.len()];
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let (re, im) = poles[i];
        if im == 0.0 {
            phi = &phi * (a - eye(n) * re);
        } else {
            if let Some(j) = (0..poles.len()).find(|&j| !used[j] && poles[j] == (re, -im)) {
                used[j] = true;
            }
            // (A − pI)(A − p̄I) = A² − 2 re A + |p|² I.
            let quad = a * a - a * (2.0 * re) + eye(n) * (re * re + im * im);
            phi = &phi * quad;
        }
    }
    phi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dare_of_a_scalar_system_is_the_golden_ratio() {
        // x⁺ = x + u, Q = R = 1: X² − X − 1 = 0 → X = φ, K = X/(1 + X) = 1/φ.
        let one = from_rows(&[vec![1.0]]);
        let s = dare(&one, &one, &one, &one, None).unwrap();
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        assert!((s.x[(0, 0)] - phi).abs() < 1e-14, "{:?}", s.x);
        assert!((s.k[(0, 0)] - 1.0 / phi).abs() < 1e-14);
    }

    #[test]
    fn care_of_a_scalar_system() {
        // ẋ = x + u, Q = R = 1: 2X − X² + 1 = 0 → X = 1 + √2.
        let one = from_rows(&[vec![1.0]]);
        let s = care(&one, &one, &one, &one, None).unwrap();
        assert!(
            (s.x[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-13,
            "{:?}",
            s.x
        );
    }

    #[test]
    fn unstabilisable_pairs_are_refused() {
        // An unstable mode (2) that B does not reach.
        let a = from_rows(&[vec![2.0, 0.0], vec![0.0, 0.5]]);
        let b = from_rows(&[vec![0.0], vec![1.0]]);
        let q = eye(2);
        let r = eye(1);
        let e = dare(&a, &b, &q, &r, None).unwrap_err();
        assert!(e.contains("not stabilisable"), "{e}");
        let e = care(&a, &b, &q, &r, None).unwrap_err();
        assert!(e.contains("not stabilisable"), "{e}");
    }

    #[test]
    fn place_puts_the_poles_where_asked() {
        let a = from_rows(&[vec![1.0, 0.1], vec![0.0, 1.0]]);
        let b = from_rows(&[vec![0.005], vec![0.1]]);
        let k = place(&a, &b, &[(0.9, 0.1), (0.9, -0.1)]).unwrap();
        let ev = eigenvalues(&(&a - &b * &k)).unwrap();
        for (re, im) in ev {
            assert!(
                (re - 0.9).abs() < 1e-12 && (im.abs() - 0.1).abs() < 1e-12,
                "{re} {im}"
            );
        }
        assert!(place(&a, &b, &[(0.9, 0.1), (0.9, 0.1)])
            .unwrap_err()
            .contains("no conjugate"));
    }
}
