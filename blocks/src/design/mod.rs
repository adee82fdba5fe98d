//! Design family: blocks whose outputs are a controller or estimator *design*, computed once when the diagram is
//! planned from the model written in it (`Dlqr`, `LqrDesign`, `KalmanDesign`, `PolePlacement`), and the `Lqr`
//! state feedback that flies such a gain. The diagram carries the design, not its result: change Q and the gain
//! follows. Gains follow python-control's sign, u = −K x.
//!
//! A design that has no answer (an unstabilisable pair, R not positive definite, mismatched sizes) is a located
//! parameter error at load, never a gain that is silently wrong.

pub mod linalg;

use crate::generic::values::Array;
use crate::ports::ports;
use crate::quad::model::{a_matrix, b_matrix, discretise, Disc, GAMMA};
use ctrlgraph_core::{
    Block, BlockSpec, BuildCtx, Inputs, Jacobian, Outputs, ParamError, PortSpec, Registry, Shape,
    Tick,
};
use linalg::{col_major, from_rows, M};

/// A matrix parameter, or `None` with its error pushed.
fn matrix_param(name: &str, rows: &[Vec<f64>], errs: &mut Vec<ParamError>) -> Option<M> {
    match crate::generic::values::matrix(name, rows) {
        Ok(_) => Some(from_rows(rows)),
        Err(e) => {
            errs.push(e);
            None
        }
    }
}

/// A weight or covariance of size `n`: a number (that times I), a list (the diagonal) or a matrix.
fn weight(name: &str, w: &Array, n: usize, errs: &mut Vec<ParamError>) -> Option<M> {
    let d = match w.dense(name, false) {
        Ok(d) => d,
        Err(e) => {
            errs.push(e);
            return None;
        }
    };
    let m = match w {
        Array::Number(x) => M::from_fn(n, n, |i, j| if i == j { *x } else { 0.0 }),
        Array::List(v) if v.len() == n => M::from_fn(n, n, |i, j| if i == j { v[i] } else { 0.0 }),
        Array::Rows(r) if r.len() == n && r[0].len() == n => from_rows(r),
        _ => {
            let got = d.shape.map_or("a number".to_string(), |s| s.to_string());
            errs.push(
                ParamError::new(
                    name,
                    format!("`{name}` is {got} but the model needs {n}×{n}"),
                )
                .hint(format!(
                    "write a number (times I), a list of {n} (the diagonal) or a {n}×{n} matrix"
                )),
            );
            return None;
        }
    };
    Some(m)
}

/// Checks that `m` is `rows × cols` (either may be `None`: any).
fn dims(
    name: &str,
    m: &M,
    rows: Option<usize>,
    cols: Option<usize>,
    why: &str,
    errs: &mut Vec<ParamError>,
) -> bool {
    let ok = rows.is_none_or(|r| m.nrows() == r) && cols.is_none_or(|c| m.ncols() == c);
    if !ok {
        errs.push(ParamError::new(
            name,
            format!(
                "`{name}` is {}×{} but {why} ({}×{})",
                m.nrows(),
                m.ncols(),
                rows.map_or("any".into(), |r| r.to_string()),
                cols.map_or("any".into(), |c| c.to_string())
            ),
        ));
    }
    ok
}

/// The [`PlantChoice`] of a parameter struct with `plant`, `psi` and `discretisation`.
macro_rules! plant_of {
    ($p:expr) => {
        PlantChoice {
            name: &$p.plant,
            psi: $p.psi,
            discretisation: &$p.discretisation,
        }
    };
}

/// The library models a design may name instead of writing `a` and `b`.
const PLANTS: [&str; 1] = ["bebop_error"];

/// (A, B) of a design: from `plant`, or the `a` and `b` parameters (continuous, or discrete with period `t`).
fn model(
    plant: &PlantChoice,
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    discrete: Option<f64>,
    errs: &mut Vec<ParamError>,
) -> Option<(M, M)> {
    if plant.name.is_empty() {
        if a.is_empty() {
            errs.push(
                ParamError::missing("a").hint(
                    "give the model: `a` and `b` as lists of rows, or `plant: \"bebop_error\"`",
                ),
            );
            return None;
        }
        let am = matrix_param("a", a, errs)?;
        let bm = matrix_param("b", b, errs)?;
        let n = am.nrows();
        let ok = dims("a", &am, Some(n), Some(n), "A must be square", errs)
            & dims(
                "b",
                &bm,
                Some(n),
                None,
                "B needs one row per state of A",
                errs,
            );
        return ok.then_some((am, bm));
    }
    if plant.name != PLANTS[0] {
        let hint = match ctrlgraph_core::suggest::closest(plant.name, PLANTS) {
            Some(s) => format!("did you mean \"{s}\"? known models: {}", PLANTS.join(", ")),
            None => format!("known models: {}", PLANTS.join(", ")),
        };
        errs.push(ParamError::new("plant", format!("unknown model \"{}\"", plant.name)).hint(hint));
        return None;
    }
    if !a.is_empty() || !b.is_empty() {
        errs.push(ParamError::new(
            "plant",
            "`plant` and `a`/`b` both give the model: keep one",
        ));
        return None;
    }
    if !plant.psi.is_finite() {
        errs.push(ParamError::new("psi", "`psi` must be finite"));
        return None;
    }
    let to = |m: &[f64], r: usize, c: usize| M::from_fn(r, c, |i, j| m[j * r + i]);
    match discrete {
        None => Some((
            to(a_matrix(plant.psi, &GAMMA).as_slice(), 8, 8),
            to(b_matrix().as_slice(), 8, 4),
        )),
        Some(t) => {
            let disc = Disc::parse(plant.discretisation).or_else(|| {
                errs.push(
                    ParamError::new(
                        "discretisation",
                        format!("unknown discretisation \"{}\"", plant.discretisation),
                    )
                    .hint("use \"euler\" (the paper's eq 5) or \"zoh\""),
                );
                None
            })?;
            let (f, g) = discretise(plant.psi, &GAMMA, t, disc);
            Some((to(f.as_slice(), 8, 8), to(g.as_slice(), 8, 4)))
        }
    }
}

/// The `plant`, `psi` and `discretisation` parameters of a design block.
struct PlantChoice<'a> {
    name: &'a str,
    psi: f64,
    discretisation: &'a str,
}

fn positive_definite(name: &str, m: &M, errs: &mut Vec<ParamError>) -> bool {
    let ok = linalg::positive_definite(m);
    if !ok {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must be symmetric positive definite"),
            )
            .hint("use positive diagonal entries, e.g. a number > 0"),
        );
    }
    ok
}

fn symmetric_psd(name: &str, m: &M, errs: &mut Vec<ParamError>) -> bool {
    let ok = linalg::eigenvalues(&linalg::sym(m))
        .map(|ev| {
            ev.iter()
                .all(|(re, _)| *re >= -1e-12 * linalg::norm(m).max(1.0))
        })
        .unwrap_or(false)
        && linalg::norm(&(m - m.transpose())) <= 1e-12 * linalg::norm(m).max(1.0);
    if !ok {
        errs.push(
            ParamError::new(
                name,
                format!("`{name}` must be symmetric positive semidefinite"),
            )
            .hint("use zero or positive diagonal entries"),
        );
    }
    ok
}

/// A block that outputs constant matrices computed at planning time.
#[derive(Clone, Debug)]
pub struct Design {
    /// Port name, doc and value of each output (column-major, the signal layout).
    outputs: Vec<(&'static str, &'static str, Shape, Vec<f64>)>,
}

impl Design {
    fn new(outputs: Vec<(&'static str, &'static str, &M)>) -> Design {
        Design {
            outputs: outputs
                .into_iter()
                .map(|(n, d, m)| (n, d, Shape::matrix(m.nrows(), m.ncols()), col_major(m)))
                .collect(),
        }
    }
}

impl Block for Design {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: self
                .outputs
                .iter()
                .map(|(n, d, s, _)| PortSpec::output(n, *s).doc(d))
                .collect(),
        }
    }
    fn output(&mut self, _: &Tick, _: &Inputs, y: &mut Outputs) {
        for (i, (_, _, _, v)) in self.outputs.iter().enumerate() {
            y.set(i, v);
        }
    }
    fn has_update(&self) -> bool {
        false
    }
    /// Constant outputs: zero Jacobians.
    fn jacobian(&self, _: &Tick, _: &Inputs) -> Option<Jacobian> {
        Some(Jacobian::zeros(
            0,
            0,
            self.outputs.iter().map(|o| o.2.len()).sum(),
        ))
    }
}

ctrlgraph_core::params! {
    /// Parameters of `Dlqr` and `LqrDesign`.
    pub struct LqrDesignParams {
        /// State matrix A (n × n) as rows; leave out with `plant`.
        a: Vec<Vec<f64>> = Vec::new(),
        /// Input matrix B (n × m) as rows; leave out with `plant`.
        b: Vec<Vec<f64>> = Vec::new(),
        /// A model of the library instead of `a` and `b`: `"bebop_error"`, the paper's error model (x = [q̇ − q̇ᵈ;
        /// q − qᵈ], u at acceleration level), discretised with the block's period for `Dlqr`.
        plant: String = String::new(),
        /// With `plant`: the yaw ψ of the operating point, rad.
        psi: f64 = 0.0,
        /// With `plant` in a discrete design: `"euler"` (F = I + T A, G = T B, the paper's eq 5) or `"zoh"`.
        discretisation: String = "euler".to_string(),
        /// State weight Q ⪰ 0: a number (times I), the diagonal, or n × n.
        q: Array,
        /// Input weight R ≻ 0: a number (times I), the diagonal, or m × m.
        r: Array,
        /// Cross weight N (n × m) of 2xᵀN u; `[]` (the default) for none.
        n: Vec<Vec<f64>> = Vec::new(),
        /// `Dlqr` only: a diagram file (relative to this one, e.g. the part flown as the plant) whose linear
        /// model is the design model, as `ctrlgraph linearize FILE --input INPUT --open` gives it at t = 0: A over
        /// its states, B from `input`. Instead of `a`/`b`/`plant`.
        from: String = String::new(),
        /// With `from`: the input port (`block.port`) that u drives.
        input: String = String::new(),
    }
}

/// (A, B) of `Dlqr(from: FILE, input: PORT)`: the linear model of another diagram, planned and linearised now.
fn linearised(p: &LqrDesignParams, ctx: &BuildCtx) -> Result<(M, M), ParamError> {
    let path = ctx.dir.join(&p.from);
    if p.input.is_empty() {
        return Err(ParamError::missing("input")
            .hint("name the port that u drives in that diagram, e.g. input: \"plant.u\""));
    }
    if !p.a.is_empty() || !p.b.is_empty() || !p.plant.is_empty() {
        return Err(ParamError::new(
            "from",
            "`from` and `a`/`b`/`plant` both give the model: keep one",
        ));
    }
    // A diagram that designs from itself (directly or through another file) would recurse for ever, and k such
    // blocks per file would load k^depth diagrams before a depth bound stopped them: the files being loaded are
    // kept on a stack, and the first revisit is the error.
    thread_local!(static LOADING: std::cell::RefCell<Vec<std::path::PathBuf>> = const { std::cell::RefCell::new(Vec::new()) });
    let canon = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
    let cycle = LOADING.with_borrow(|stack| {
        stack.iter().position(|f| *f == canon).map(|k| {
            let names: Vec<String> = stack[k..]
                .iter()
                .chain(std::iter::once(&canon))
                .map(|f| {
                    f.file_name()
                        .map_or_else(|| f.display().to_string(), |n| n.to_string_lossy().into())
                })
                .collect();
            names.join(" → ")
        })
    });
    if let Some(chain) = cycle {
        return Err(ParamError::new(
            "from",
            format!("`{}` designs from itself ({chain}): its model would need its own design first", p.from),
        )
        .hint("design from the plant's diagram (a part without the controller), e.g. from: \"../parts/plant.ron\""));
    }
    if LOADING.with_borrow(|s| s.len()) >= 8 {
        return Err(ParamError::new(
            "from",
            format!(
                "`{}`: designs from linearised diagrams nest more than 8 deep",
                p.from
            ),
        ));
    }
    LOADING.with_borrow_mut(|s| s.push(canon));
    let loaded =
        ctrlgraph_core::load_plan(&path, &crate::registry(), &Default::default(), ctx.seed);
    LOADING.with_borrow_mut(|s| s.pop());
    let plan = loaded.map_err(|d| {
        ParamError::new(
            "from",
            format!("`{}` did not load:\n{}", path.display(), d.render(false)),
        )
    })?;
    // The linearised diagram and everything it is made of are part of this diagram's fingerprint.
    for input in plan.inputs() {
        ctx.inputs.record(input.clone());
    }
    let lin = ctrlgraph_core::linearize::linearize(
        &plan,
        &ctrlgraph_core::linearize::Request {
            inputs: vec![p.input.clone()],
            outputs: vec![],
            open: true,
            label: "",
        },
    )
    .map_err(|e| ParamError::new("input", format!("linearising `{}`: {e}", p.from)))?;
    // A multi-rate model is lifted over the period of its rates: its step is what the design's period must be.
    if (lin.dt - ctx.period).abs() > 1e-12 * ctx.period {
        return Err(ParamError::new(
            "from",
            format!(
                "`{}` has a model step of {} s{} but this block runs every {} s: a discrete design needs the \
                 model at its own period",
                p.from,
                lin.dt,
                if lin.ticks > 1 {
                    format!(" ({} ticks of its multi-rate diagram)", lin.ticks)
                } else {
                    String::new()
                },
                ctx.period
            ),
        ));
    }
    let to = |m: &ctrlgraph_core::linearize::Matrix| M::from_fn(m.rows, m.cols, |i, j| m.get(i, j));
    if lin.a.rows == 0 {
        return Err(ParamError::new(
            "from",
            format!(
                "`{}` shows no state to linearise: the design needs a model with states",
                p.from
            ),
        ));
    }
    Ok((to(&lin.a), to(&lin.b)))
}

/// Dlqr (discrete, `period` Some) or LqrDesign (continuous).
fn lqr_design(
    p: &LqrDesignParams,
    period: Option<f64>,
    ctx: &BuildCtx,
) -> Result<Design, Vec<ParamError>> {
    let mut errs = Vec::new();
    let ab = if p.from.is_empty() {
        model(&plant_of!(p), &p.a, &p.b, period, &mut errs)
    } else if period.is_none() {
        errs.push(
            ParamError::new("from", "a linearised diagram is a discrete model")
                .hint("use `Dlqr` for a design from `from`"),
        );
        None
    } else {
        linearised(p, ctx).map_err(|e| errs.push(e)).ok()
    };
    let Some((a, b)) = ab else {
        return Err(errs);
    };
    let (n, m) = (a.nrows(), b.ncols());
    let q = weight("q", &p.q, n, &mut errs);
    let r = weight("r", &p.r, m, &mut errs);
    let s = if p.n.is_empty() {
        None
    } else {
        matrix_param("n", &p.n, &mut errs)
            .filter(|s| dims("n", s, Some(n), Some(m), "N is n × m", &mut errs))
    };
    let (Some(q), Some(r)) = (q, r) else {
        return Err(errs);
    };
    if !(symmetric_psd("q", &q, &mut errs) & positive_definite("r", &r, &mut errs))
        || !errs.is_empty()
    {
        return Err(errs);
    }
    let sol = match period {
        Some(_) => linalg::dare(&a, &b, &q, &r, s.as_ref()),
        None => linalg::care(&a, &b, &q, &r, s.as_ref()),
    }
    .map_err(|e| vec![ParamError::block(e)])?;
    Ok(Design::new(vec![
        ("k", "the gain K of u = −K x (m × n)", &sol.k),
        ("p", "the Riccati solution P (n × n)", &sol.x),
    ]))
}

ctrlgraph_core::params! {
    /// Parameters of `KalmanDesign`.
    pub struct KalmanDesignParams {
        /// State matrix A (n × n) as rows.
        a: Vec<Vec<f64>>,
        /// Measurement matrix C (p × n) as rows.
        c: Vec<Vec<f64>>,
        /// Process-noise input G (n × k) as rows; `[]` (the default) means I (noise on every state).
        g: Vec<Vec<f64>> = Vec::new(),
        /// Process-noise covariance Q ⪰ 0 (k × k; a number, the diagonal or a matrix).
        q: Array,
        /// Measurement-noise covariance R ≻ 0 (p × p).
        r: Array,
    }
}

fn kalman_design(p: &KalmanDesignParams) -> Result<Design, Vec<ParamError>> {
    let mut errs = Vec::new();
    let a = matrix_param("a", &p.a, &mut errs);
    let c = matrix_param("c", &p.c, &mut errs);
    let (Some(a), Some(c)) = (a, c) else {
        return Err(errs);
    };
    let n = a.nrows();
    let square = dims("a", &a, Some(n), Some(n), "A must be square", &mut errs);
    let cols = dims(
        "c",
        &c,
        None,
        Some(n),
        "C needs one column per state of A",
        &mut errs,
    );
    let g = if p.g.is_empty() {
        Some(linalg::eye(n))
    } else {
        matrix_param("g", &p.g, &mut errs).filter(|g| {
            dims(
                "g",
                g,
                Some(n),
                None,
                "G needs one row per state",
                &mut errs,
            )
        })
    };
    if !(square && cols) {
        return Err(errs);
    }
    let Some(g) = g else { return Err(errs) };
    let q = weight("q", &p.q, g.ncols(), &mut errs);
    let r = weight("r", &p.r, c.nrows(), &mut errs);
    let (Some(q), Some(r)) = (q, r) else {
        return Err(errs);
    };
    if !(symmetric_psd("q", &q, &mut errs) & positive_definite("r", &r, &mut errs))
        || !errs.is_empty()
    {
        return Err(errs);
    }
    // The dual regulator: DARE of (Aᵀ, Cᵀ, G Q Gᵀ, R); P is the steady a-priori covariance.
    let at = a.transpose().to_owned();
    let ct = c.transpose().to_owned();
    let sol = linalg::dare(&at, &ct, &(&g * &q * g.transpose()), &r, None).map_err(|e| {
        vec![ParamError::block(
            e.replace("(A, B) is not stabilisable", "(A, C) is not detectable")
                .replace(
                    "(A, Q) has an unobservable mode",
                    "(A, G Q Gᵀ) has an unreachable mode",
                )
                .replace(
                    "reachable from B and weighted by Q",
                    "seen by C and excited by the noise",
                ),
        )]
    })?;
    let pm = sol.x;
    let s = &c * &pm * &ct + &r;
    // M = P Cᵀ S⁻¹ (measurement update), L = A M (the predictor gain of python-control's `dlqe`).
    let mgain = linalg::solve(&s, &(&c * &pm)).transpose().to_owned();
    let l = &a * &mgain;
    Ok(Design::new(vec![
        ("l", "predictor gain L = A P Cᵀ (C P Cᵀ + R)⁻¹ (n × p)", &l),
        (
            "m",
            "measurement-update gain M = P Cᵀ (C P Cᵀ + R)⁻¹ (n × p)",
            &mgain,
        ),
        ("p", "steady a-priori error covariance P (n × n)", &pm),
    ]))
}

ctrlgraph_core::params! {
    /// Parameters of `PolePlacement`.
    pub struct PolePlacementParams {
        /// State matrix A (n × n) as rows; leave out with `plant`.
        a: Vec<Vec<f64>> = Vec::new(),
        /// Input matrix B (n × m) as rows; leave out with `plant`.
        b: Vec<Vec<f64>> = Vec::new(),
        /// A model of the library instead of `a` and `b`: `"bebop_error"` (discretised with the block's period).
        plant: String = String::new(),
        /// With `plant`: the yaw ψ of the operating point, rad.
        psi: f64 = 0.0,
        /// With `plant`: `"euler"` or `"zoh"`.
        discretisation: String = "euler".to_string(),
        /// The n poles of A − B K: a list of real poles, or rows `[re, im]` (complex ones in conjugate pairs).
        poles: Array,
    }
}

fn pole_placement(p: &PolePlacementParams, period: f64) -> Result<Design, Vec<ParamError>> {
    let mut errs = Vec::new();
    let Some((a, b)) = model(&plant_of!(p), &p.a, &p.b, Some(period), &mut errs) else {
        return Err(errs);
    };
    let poles: Vec<(f64, f64)> = match &p.poles {
        Array::List(v) => v.iter().map(|&re| (re, 0.0)).collect(),
        Array::Rows(r) if r.iter().all(|p| p.len() == 2 || p.len() == 1) => r
            .iter()
            .map(|p| (p[0], p.get(1).copied().unwrap_or(0.0)))
            .collect(),
        Array::Number(x) => vec![(*x, 0.0)],
        Array::Rows(_) => {
            return Err(vec![ParamError::new(
                "poles",
                "each pole is written [re] or [re, im]",
            )
            .hint("e.g. poles: [[0.9, 0.1], [0.9, -0.1]] or poles: [0.8, 0.7]")])
        }
    };
    let k = linalg::place(&a, &b, &poles).map_err(|e| vec![ParamError::new("poles", e)])?;
    Ok(Design::new(vec![(
        "k",
        "the gain K of u = −K x (m × n)",
        &k,
    )]))
}

/// `Lqr`: the state feedback u = −K x with K on an input (from a design block, or any signal).
#[derive(Clone, Debug, Default)]
pub struct Lqr {
    /// (n, m), once inferred.
    dims: Option<(usize, usize)>,
    /// The shape of the `k` wire (m × n, or [n] for one input).
    k_shape: Option<Shape>,
}

impl Lqr {
    const IN_X: usize = 0;
    const IN_K: usize = 1;
    const OUT_U: usize = 0;
}

impl Block for Lqr {
    fn spec(&self) -> BlockSpec {
        let (x, k, u) = match self.dims {
            Some((n, m)) => (
                PortSpec::input("x", Shape::vector(n)),
                PortSpec::input("k", self.k_shape.unwrap_or(Shape::matrix(m, n))),
                PortSpec::output("u", Shape::vector(m)),
            ),
            None => (
                PortSpec::input("x", Shape::SCALAR).inferred(),
                PortSpec::input("k", Shape::SCALAR).inferred(),
                PortSpec::output("u", Shape::SCALAR).inferred(),
            ),
        };
        BlockSpec {
            inputs: ports![
                Self::IN_X => x.doc("state (or error state) x"),
                Self::IN_K => k.doc("gain K (m × n), e.g. from `Dlqr.k`"),
            ],
            outputs: ports![Self::OUT_U => u.doc("u = −K x")],
        }
    }
    fn infer(&mut self, inputs: &[Shape]) -> Result<(), String> {
        let (x, k) = (inputs[Self::IN_X], inputs[Self::IN_K]);
        if x.cols != 1 {
            return Err(format!("input `x` must be a vector, got {x}"));
        }
        // K is m × n column-major; a vector of n elements is the 1 × n gain of a single input.
        let shaped = k.cols == x.rows || (k.cols == 1 && k.rows == x.rows);
        if !shaped || x.rows == 0 {
            return Err(format!(
                "input `k` is {}×{} but `x` has {} elements: K must be m × n with one column per state",
                k.rows, k.cols, x.rows
            ));
        }
        self.dims = Some((x.rows, k.len() / x.rows));
        self.k_shape = Some(k);
        Ok(())
    }
    fn output(&mut self, _: &Tick, u: &Inputs, y: &mut Outputs) {
        let (x, k) = (u.get(Self::IN_X), u.get(Self::IN_K));
        let out = y.get(Self::OUT_U);
        let m = out.len();
        out.fill(0.0);
        // K column-major: column j scales x_j.
        for (j, xj) in x.iter().enumerate() {
            for (o, kij) in out.iter_mut().zip(&k[j * m..(j + 1) * m]) {
                *o -= kij * xj;
            }
        }
    }
    fn has_update(&self) -> bool {
        false
    }
    /// du = −K dx − dK x: exact (the map is bilinear).
    fn jacobian(&self, _: &Tick, u: &Inputs) -> Option<Jacobian> {
        let (x, k) = (u.get(Self::IN_X), u.get(Self::IN_K));
        let (n, m) = (x.len(), k.len() / x.len().max(1));
        let cols = n + m * n;
        let mut j = Jacobian::zeros(0, cols, m);
        for i in 0..m {
            for c in 0..n {
                j.d[i * cols + c] = -k[c * m + i];
                j.d[i * cols + n + c * m + i] = -x[c];
            }
        }
        Some(j)
    }
}

/// Registers the family's kinds.
pub fn register(r: &mut Registry) {
    r.register::<LqrDesignParams, Design, _>(
        "Dlqr",
        "design",
        "Discrete LQR design at planning time: the gain K of u = −K x minimising Σ xᵀQx + uᵀRu (+ 2xᵀNu) for \
         x⁺ = A x + B u, from the stabilising solution P of the discrete Riccati equation (python-control's \
         `dlqr`). The model is `a`, `b`, or `plant: \"bebop_error\"`, the paper's error model (spec S2.3) discretised \
         with this block's period, or `from: \"part.ron\", input: \"plant.u\"`, the linear model of another \
         diagram (`ctrlgraph linearize`). Outputs `k` (m × n) and `p`; wire `k` to an `Lqr` block. An \
         unstabilisable model is an error at load.",
        "plant: \"bebop_error\", q: [1.2, 1.2, 1, 1, 1, 1, 5, 5], r: 0.15",
        |p, ctx| lqr_design(&p, Some(ctx.period), ctx),
    );
    r.register::<LqrDesignParams, Design, _>(
        "LqrDesign",
        "design",
        "Continuous LQR design at planning time: K of u = −K x minimising ∫ xᵀQx + uᵀRu (+ 2xᵀNu) for \
         ẋ = A x + B u, from the continuous Riccati equation (python-control's `lqr`). Same parameters and \
         outputs as `Dlqr`; `plant: \"bebop_error\"` gives the continuous error model A(ψ), B.",
        "a: [[0, 1], [0, 0]], b: [[0], [1]], q: [1, 0.1], r: 0.01",
        |p, ctx| lqr_design(&p, None, ctx),
    );
    r.register::<KalmanDesignParams, Design, _>(
        "KalmanDesign",
        "design",
        "Steady-state discrete Kalman filter design at planning time for x⁺ = A x + G w, y = C x + v with \
         cov(w) = Q, cov(v) = R: the predictor gain `l` (python-control's `dlqe`), the measurement-update gain `m` \
         and the a-priori covariance `p`, from the dual Riccati equation. An undetectable model is an error at \
         load.",
        "a: [[1, 0.01], [0, 1]], c: [[1, 0]], q: [1e-6, 1e-4], r: 1e-4",
        |p, _| kalman_design(&p),
    );
    r.register::<PolePlacementParams, Design, _>(
        "PolePlacement",
        "design",
        "Pole placement at planning time: K with eig(A − B K) = `poles` (Ackermann's formula along one input \
         direction; for small systems, n ≲ 10). Poles are a list of reals or rows [re, im] in conjugate pairs. \
         Output `k` for an `Lqr` block.",
        "a: [[1, 0.01], [0, 1]], b: [[0.00005], [0.01]], poles: [[0.95, 0.03], [0.95, -0.03]]",
        |p, ctx| pole_placement(&p, ctx.period),
    );
    r.register::<(), Lqr, _>(
        "Lqr",
        "design",
        "State feedback u = −K x, with the gain K (m × n) on input `k` (wire a `Dlqr`, `LqrDesign` or \
         `PolePlacement` block's `k`; for one input a [n] vector also does). Shapes are inferred from the inputs.",
        "",
        |_, _| Ok(Lqr::default()),
    );
}

#[cfg(test)]
mod tests {
    use crate::generic::testutil::*;

    #[test]
    fn lqr_feeds_back_minus_k_x() {
        // K = [[1, 2], [3, 4]] column-major [1, 3, 2, 4]; x = [1, -1] → u = −K x = [1, 1].
        let mut h = Harness::new("Lqr", "", &[v(2), ctrlgraph_core::Shape::matrix(2, 2)]);
        assert_close(
            &h.run(&[&[1.0, -1.0][..], &[1.0, 3.0, 2.0, 4.0][..]], 1)[0],
            &[1.0, 1.0],
        );
    }

    #[test]
    fn unstabilisable_design_is_a_parameter_error() {
        let e = build_err("Dlqr", "a: [[2, 0], [0, 0.5]], b: [[0], [1]], q: 1, r: 1");
        assert!(e.contains("not stabilisable"), "{e}");
        let e = build_err(
            "Dlqr",
            "a: [[1, 0], [0, 1]], b: [[1], [1], [1]], q: 1, r: 1",
        );
        assert!(e.contains("B needs one row per state of A"), "{e}");
        let e = build_err("Dlqr", "a: [[1]], b: [[1]], q: 1, r: -1");
        assert!(e.contains("`r` must be symmetric positive definite"), "{e}");
    }
}
