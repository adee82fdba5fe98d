//! `ctrlgraph nn`: check an ONNX network before putting it in a diagram (`nn info MODEL`) and evaluate it on samples
//! from a CSV file (`nn eval MODEL --input FILE.csv`), with the same loader, checks and normalisation as the `Onnx`
//! block (docs/neural.md).

use clap::Subcommand;
use ctrlgraph_blocks::neural::export::{KEY_IN_MEAN, KEY_IN_STD, KEY_OUT_MEAN, KEY_OUT_STD};
use ctrlgraph_blocks::neural::onnx::{OnnxModel, Runner};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `ctrlgraph nn …`.
#[derive(Subcommand, Debug)]
pub enum NnCmd {
    /// Inputs, outputs, shapes, dtype, operators, normalisation and metadata of an ONNX model.
    Info {
        /// The .onnx file.
        model: PathBuf,
    },
    /// Evaluate the model on each row of a CSV file (one sample per row, no header); prints one output row per
    /// input row as CSV on stdout.
    Eval {
        /// The .onnx file.
        model: PathBuf,
        /// CSV file, one sample per row, as many columns as the model has inputs.
        #[arg(long)]
        input: PathBuf,
        /// Do not apply the normalisation stored in the model (the `Onnx` block's `normalize: false`).
        #[arg(long)]
        raw: bool,
    },
}

/// Runs a `nn` subcommand: output on stdout, errors on stderr, exit 1 on error.
pub fn main(cmd: NnCmd) -> ExitCode {
    let r = match cmd {
        NnCmd::Info { model } => info(&model).map(|s| print!("{s}")),
        NnCmd::Eval { model, input, raw } => eval(&model, &input, raw).map(|s| {
            let _ = std::io::stdout().lock().write_all(s.as_bytes());
        }),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn list(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("[{}]", s.join(", "))
}

/// The `nn info` report. Fails when the model cannot be read, or when tract cannot plan it for input `[1, inputs]`.
pub fn info(path: &Path) -> Result<String, String> {
    let m = OnnxModel::load(path)?;
    let mut s = String::new();
    let _ = writeln!(s, "model:   {}", path.display());
    let _ = writeln!(
        s,
        "format:  ONNX opset {}{}",
        m.opset,
        if m.producer.is_empty() {
            String::new()
        } else {
            format!(", producer {}", m.producer)
        }
    );
    let _ = writeln!(s, "dtype:   {}", m.dtype);
    let _ = writeln!(
        s,
        "input:   `{}` {} {}",
        m.input.name,
        m.input.elem,
        m.input.shape_text()
    );
    let _ = writeln!(
        s,
        "output:  `{}` {} {}",
        m.output.name,
        m.output.elem,
        m.output.shape_text()
    );
    let mut counts: Vec<(String, usize)> = Vec::new();
    for op in &m.ops {
        match counts.iter_mut().find(|(o, _)| o == op) {
            Some(c) => c.1 += 1,
            None => counts.push((op.clone(), 1)),
        }
    }
    let summary: Vec<String> = counts.iter().map(|(o, n)| format!("{o} ×{n}")).collect();
    let _ = writeln!(
        s,
        "ops:     {} nodes: {}  ({})",
        m.ops.len(),
        m.ops.join(" → "),
        summary.join(", ")
    );
    match &m.norm {
        Some(n) => {
            let _ = writeln!(
                s,
                "normalisation (applied by the Onnx block unless `normalize: false`):"
            );
            let _ = writeln!(s, "  in_mean  {}", list(&n.in_mean));
            let _ = writeln!(s, "  in_std   {}", list(&n.in_std));
            let _ = writeln!(s, "  out_mean {}", list(&n.out_mean));
            let _ = writeln!(s, "  out_std  {}", list(&n.out_std));
        }
        None => {
            let _ = writeln!(s, "normalisation: none");
        }
    }
    let norm_keys = [KEY_IN_MEAN, KEY_IN_STD, KEY_OUT_MEAN, KEY_OUT_STD];
    let other: Vec<&(String, String)> = m
        .metadata
        .iter()
        .filter(|(k, _)| !norm_keys.contains(&k.as_str()))
        .collect();
    if other.is_empty() {
        let _ = writeln!(s, "metadata: none");
    } else {
        let _ = writeln!(s, "metadata:");
        for (k, v) in other {
            let _ = writeln!(s, "  {k} = {v}");
        }
    }
    // The Onnx block needs `inputs` and `outputs` of at least 1: a model of width 0 is no use in a diagram, whatever
    // tract makes of it, so no `inputs: 0` is suggested.
    if let Some(which) = zero_width(m.inputs(), m.outputs()) {
        let _ = writeln!(s, "check:   {}", unusable(which));
        return Ok(s);
    }
    match m.inputs() {
        Some(n) => {
            let r = m.runner(n)?;
            if r.outputs() == 0 {
                let _ = writeln!(s, "check:   {}", unusable("output width is"));
                return Ok(s);
            }
            let _ = writeln!(
                s,
                "check:   tract plans it for input [1, {n}] → output [1, {}]; in a diagram: \
                 Onnx(model: \"…\", inputs: {n}, outputs: {})",
                r.outputs(),
                r.outputs()
            );
            let engine = match r.dense_widths() {
                Some(w) => format!(
                    "dense fast path ({}, a plain Gemm/MatMul+Add+Relu chain); `engine: \"tract\"` forces tract",
                    w.iter().map(usize::to_string).collect::<Vec<_>>().join(" → ")
                ),
                None => "tract (not a plain dense chain)".to_string(),
            };
            let _ = writeln!(s, "engine:  {engine}");
        }
        None => {
            let _ = writeln!(
                s,
                "check:   the input width is dynamic; the Onnx block fixes it from `inputs`"
            );
        }
    }
    Ok(s)
}

/// Which of the declared widths is 0, as the report words it.
fn zero_width(inputs: Option<usize>, outputs: Option<usize>) -> Option<&'static str> {
    match (inputs == Some(0), outputs == Some(0)) {
        (true, true) => Some("input and output widths are"),
        (true, false) => Some("input width is"),
        (false, true) => Some("output width is"),
        (false, false) => None,
    }
}

fn unusable(which: &str) -> String {
    format!(
        "this model cannot be used in a diagram: its {which} 0, and the Onnx block needs at least one input and one \
         output (`inputs` and `outputs` of 1 or more: a block of width 0 reads or writes nothing); export the network \
         with the widths of the signals it maps"
    )
}

/// Largest samples file `nn eval` reads (256 MiB, some 3 million rows of 8 numbers).
const MAX_SAMPLES_BYTES: u64 = 256 << 20;

/// Parses the CSV samples (one per row, no header, `width` columns; blank lines skipped).
pub fn read_samples(path: &Path, width: Option<usize>) -> Result<Vec<Vec<f64>>, String> {
    // Bounded: a device such as /dev/zero or a FIFO is an error, not an endless read.
    let bytes = ctrlgraph_core::files::read_bounded(path, MAX_SAMPLES_BYTES)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        format!(
            "{} is not UTF-8 text (byte {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })?;
    let mut rows = Vec::new();
    let mut want = width;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let n = *want.get_or_insert(cells.len());
        if cells.len() != n {
            return Err(format!(
                "{}:{}: expected {n} columns (the model's inputs), got {}",
                path.display(),
                i + 1,
                cells.len()
            ));
        }
        let mut row = Vec::with_capacity(n);
        for (j, c) in cells.iter().enumerate() {
            let v: f64 = c.parse().map_err(|_| {
                format!(
                    "{}:{}: column {}: `{}` is not a number",
                    path.display(),
                    i + 1,
                    j + 1,
                    shown(c)
                )
            })?;
            row.push(v);
        }
        rows.push(row);
    }
    Ok(rows)
}

/// A cell as an error quotes it: control characters escaped (none reaches the terminal), at most 40 characters
/// (the file may be no CSV at all).
fn shown(cell: &str) -> String {
    let mut s = String::new();
    for c in cell.chars().take(40) {
        if c.is_control() {
            s.extend(c.escape_default());
        } else {
            s.push(c);
        }
    }
    if cell.chars().nth(40).is_some() {
        s.push('…');
    }
    s
}

/// The `nn eval` output: one CSV row per input row (`{}` formatting, shortest round trip).
pub fn eval(model: &Path, input: &Path, raw: bool) -> Result<String, String> {
    let m = OnnxModel::load(model)?;
    let rows = read_samples(input, m.inputs())?;
    let Some(first) = rows.first() else {
        return Ok(String::new());
    };
    let mut r: Runner = m.runner(first.len())?;
    let mut y = vec![0.0; r.outputs()];
    let mut out = String::new();
    for row in &rows {
        r.run(row, &mut y, !raw)?;
        let cells: Vec<String> = y.iter().map(|v| v.to_string()).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    fn tmp(name: &str, text: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("cg-nn-{}-{name}", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    /// A device or a non-UTF-8 file as samples is an error naming it, not an endless read or a panic.
    #[test]
    fn samples_from_a_device_or_binary_are_refused() {
        let e = read_samples(Path::new("/dev/zero"), Some(2)).unwrap_err();
        assert!(
            e.contains("/dev/zero") && e.contains("not a regular file"),
            "{e}"
        );
        let p = std::env::temp_dir().join(format!("cg-nn-{}-latin1.csv", std::process::id()));
        std::fs::write(&p, b"1.0,2.0\n\xe9,3.0\n").unwrap();
        let e = read_samples(&p, Some(2)).unwrap_err();
        assert!(e.contains("is not UTF-8 text (byte 8)"), "{e}");
    }

    #[test]
    fn info_describes_the_fixture() {
        let s = info(&root().join("tests/fixtures/models/mlp_2_5_3_norm.onnx")).unwrap();
        assert!(s.contains("input:   `input` FLOAT [N, 2]"), "{s}");
        assert!(s.contains("output:  `output` FLOAT [N, 3]"), "{s}");
        assert!(s.contains("Gemm → Relu → Gemm"), "{s}");
        assert!(s.contains("in_mean  [0.5, -1]"), "{s}");
        assert!(s.contains("inputs: 2, outputs: 3"), "{s}");
    }

    /// `nn eval`'s numbers, with and without `--raw`, against a forward pass written here with plain loops on the
    /// weights put into the model (3 → 4 ReLU → 2 with a normalisation; the rows leave some hidden units clipped).
    #[test]
    fn eval_values_match_a_plain_forward_pass() {
        use ctrlgraph_blocks::neural::export::{mlp_to_onnx, Dense, Normalization};
        let w1: [[f32; 3]; 4] = [
            [0.5, -1.0, 0.25],
            [-0.75, 0.125, 1.5],
            [1.0, 1.0, -0.5],
            [0.0, -2.0, 0.375],
        ];
        let b1: [f32; 4] = [0.1, -0.2, 0.0, 0.3];
        let w2: [[f32; 4]; 2] = [[1.0, -0.5, 0.25, 2.0], [-1.5, 0.75, 1.0, -0.125]];
        let b2: [f32; 2] = [0.05, -0.4];
        let (in_mean, in_std) = ([1.0f32, -2.0, 0.5], [2.0f32, 0.5, 4.0]);
        let (out_mean, out_std) = ([10.0f32, -1.0], [3.0f32, 0.25]);
        let layers = [
            Dense {
                inputs: 3,
                outputs: 4,
                weights: w1.iter().flatten().copied().collect(),
                bias: b1.to_vec(),
                relu: true,
            },
            Dense {
                inputs: 4,
                outputs: 2,
                weights: w2.iter().flatten().copied().collect(),
                bias: b2.to_vec(),
                relu: false,
            },
        ];
        let norm = Normalization {
            in_mean: in_mean.to_vec(),
            in_std: in_std.to_vec(),
            out_mean: out_mean.to_vec(),
            out_std: out_std.to_vec(),
        };
        let model = std::env::temp_dir().join(format!("cg-nn-{}-forward.onnx", std::process::id()));
        std::fs::write(&model, mlp_to_onnx(&layers, Some(&norm), &[]).unwrap()).unwrap();
        let rows = [
            [0.5, 1.0, -3.0],
            [2.0, -2.5, 0.25],
            [-1.0, 0.0, 8.0],
            [1.0, -2.0, 0.5],
        ];
        let text: String = rows
            .iter()
            .map(|r| format!("{},{},{}\n", r[0], r[1], r[2]))
            .collect();
        let csv = tmp("forward.csv", &text);
        let forward = |r: &[f64; 3], normalize: bool| -> [f64; 2] {
            let f = f64::from;
            let x: Vec<f64> = (0..3)
                .map(|i| {
                    if normalize {
                        (r[i] - f(in_mean[i])) / f(in_std[i])
                    } else {
                        r[i]
                    }
                })
                .collect();
            let h: Vec<f64> = (0..4)
                .map(|j| (f(b1[j]) + (0..3).map(|i| f(w1[j][i]) * x[i]).sum::<f64>()).max(0.0))
                .collect();
            let mut y = [0.0; 2];
            for (o, yo) in y.iter_mut().enumerate() {
                *yo = f(b2[o]) + (0..4).map(|j| f(w2[o][j]) * h[j]).sum::<f64>();
                if normalize {
                    *yo = *yo * f(out_std[o]) + f(out_mean[o]);
                }
            }
            y
        };
        for raw in [false, true] {
            let out = eval(&model, &csv, raw).unwrap();
            let got: Vec<Vec<f64>> = out
                .lines()
                .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
                .collect();
            assert_eq!(got.len(), rows.len(), "{out}");
            for (r, g) in rows.iter().zip(&got) {
                let want = forward(r, !raw);
                assert_eq!(g.len(), 2, "{out}");
                for o in 0..2 {
                    // The network runs in f32: agreement to its precision.
                    assert!(
                        (g[o] - want[o]).abs() < 1e-5 * want[o].abs().max(1.0),
                        "raw: {raw}, row {r:?}: got {g:?}, want {want:?}"
                    );
                }
            }
        }
        for p in [model, csv] {
            let _ = std::fs::remove_file(p);
        }
    }

    /// Protobuf field `field` holding `body` (length-delimited).
    fn msg(field: u8, body: &[u8]) -> Vec<u8> {
        assert!(body.len() < 128, "one-byte lengths only");
        let mut v = vec![field << 3 | 2, body.len() as u8];
        v.extend_from_slice(body);
        v
    }

    /// Protobuf field `field` holding the small integer `n` (varint).
    fn int(field: u8, n: u8) -> Vec<u8> {
        assert!(n < 128);
        vec![field << 3, n]
    }

    /// A `[N, width]` FLOAT value named `name`.
    fn value_info(name: &str, width: u8) -> Vec<u8> {
        let dims = [msg(1, &msg(2, b"N")), msg(1, &int(1, width))].concat();
        let tensor = [int(1, 1), msg(2, &dims)].concat();
        [msg(1, name.as_bytes()), msg(2, &msg(1, &tensor))].concat()
    }

    /// An ONNX model (written field by field from onnx.proto) of input `[N, 0]`: `output = input · w`, `w` a `[0, 3]`
    /// initializer, so the output is `[N, 3]` (zeros).
    fn width_zero_model() -> Vec<u8> {
        let w = [msg(1, &[0, 3]), int(2, 1), msg(8, b"w")].concat();
        let node = [
            msg(1, b"input"),
            msg(1, b"w"),
            msg(2, b"output"),
            msg(4, b"MatMul"),
        ]
        .concat();
        let graph = [
            msg(1, &node),
            msg(2, b"g"),
            msg(5, &w),
            msg(11, &value_info("input", 0)),
            msg(12, &value_info("output", 3)),
        ]
        .concat();
        [int(1, 7), msg(8, &int(2, 13)), msg(7, &graph)].concat()
    }

    #[test]
    fn a_model_of_width_zero_is_said_to_be_unusable() {
        let p = std::env::temp_dir().join(format!("cg-nn-{}-w0.onnx", std::process::id()));
        std::fs::write(&p, width_zero_model()).unwrap();
        let s = info(&p).unwrap();
        std::fs::remove_file(&p).ok();
        assert!(s.contains("input:   `input` FLOAT [N, 0]"), "{s}");
        assert!(
            s.contains("this model cannot be used in a diagram: its input width is 0"),
            "{s}"
        );
        assert!(!s.contains("inputs: 0"), "no `inputs: 0` suggested: {s}");
    }

    #[test]
    fn a_cell_that_is_not_a_number_is_quoted_escaped_and_short() {
        let m = root().join("tests/fixtures/models/mlp_2_5_3.onnx");
        let f = tmp(
            "esc.csv",
            &format!("0.1,\u{1b}]0;x\u{7}{}\n", "y".repeat(100)),
        );
        let e = eval(&m, &f, false).unwrap_err();
        let _ = std::fs::remove_file(f);
        assert!(!e.chars().any(char::is_control), "{e:?}");
        assert!(
            e.ends_with(&format!(
                ":1: column 2: `\\u{{1b}}]0;x\\u{{7}}{}…` is not a number",
                "y".repeat(34)
            )),
            "{e}"
        );
    }

    #[test]
    fn eval_rows_and_bad_rows() {
        let m = root().join("tests/fixtures/models/mlp_2_5_3.onnx");
        let ok = tmp("ok.csv", "0.1, 0.2\n\n-1,3\n");
        let out = eval(&m, &ok, false).unwrap();
        assert_eq!(out.lines().count(), 2);
        assert!(out.lines().all(|l| l.split(',').count() == 3), "{out}");
        let bad = tmp("bad.csv", "0.1,0.2\n1,2,3\n");
        let e = eval(&m, &bad, false).unwrap_err();
        assert!(
            e.ends_with(":2: expected 2 columns (the model's inputs), got 3"),
            "{e}"
        );
        let nan = tmp("nan.csv", "0.1,zz\n");
        let e = eval(&m, &nan, false).unwrap_err();
        assert!(e.ends_with(":1: column 2: `zz` is not a number"), "{e}");
        for p in [ok, bad, nan] {
            let _ = std::fs::remove_file(p);
        }
    }
}
