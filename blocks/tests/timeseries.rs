//! `TimeSeries` read from CSV files: the rows played back are the numbers written in the file (picked and ordered
//! by `columns`), row k on the block's k-th tick also with `every`, the last row held; every malformed file is a
//! build error that names the file and the line.

use ctrlgraph_core::registry::parse_param_text;
use ctrlgraph_core::{Block, BuildCtx, Inputs, Outputs, ParamError, Slot, Tick};
use std::path::{Path, PathBuf};

/// A fresh folder for this test's files.
fn folder(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "ctrlgraph-timeseries-{}-{name}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn build(dir: &Path, params: &str, every: f64) -> Result<Box<dyn Block>, Vec<ParamError>> {
    let mut ctx = BuildCtx::for_tests(0.01);
    ctx.dir = dir.to_path_buf();
    ctx.period = every * 0.01;
    ctrlgraph_blocks::registry()
        .get("TimeSeries")
        .unwrap()
        .build(&parse_param_text(params).unwrap(), &ctx)
}

fn error(dir: &Path, file: &str, text: &str, columns: &str) -> String {
    std::fs::write(dir.join(file), text).unwrap();
    let e = build(dir, &format!("file: \"{file}\", columns: [{columns}]"), 1.0)
        .err()
        .unwrap_or_else(|| panic!("{file} was accepted"));
    format!(
        "{}: {} ({})",
        e[0].param.as_deref().unwrap_or("-"),
        e[0].message,
        e[0].hint.as_deref().unwrap_or("")
    )
}

/// The output of ticks with the given base-tick indices.
fn outputs(b: &mut dyn Block, width: usize, ticks: &[u64]) -> Vec<Vec<f64>> {
    let slots = [Slot {
        offset: 0,
        len: width,
    }];
    ticks
        .iter()
        .map(|&index| {
            let mut y = vec![f64::NAN; width];
            let tick = Tick {
                index,
                t: index as f64 * 0.01,
                dt: 0.01,
            };
            b.output(
                &tick,
                &Inputs::new(&[], &[]),
                &mut Outputs::new(&mut y, &slots),
            );
            y
        })
        .collect()
}

#[test]
fn plays_the_files_columns_row_by_row_and_holds_the_last() {
    let d = folder("play");
    // CRLF line ends, spaces around fields and a trailing blank line are all accepted.
    std::fs::write(
        d.join("offset.csv"),
        "t, dx ,dy\r\n0,0.1,-0.2\r\n0.01, 0.3,4e-1\r\n0.02,-1e-3,5\r\n\r\n",
    )
    .unwrap();
    let mut b = build(&d, "file: \"offset.csv\", columns: [\"dy\", \"dx\"]", 1.0).unwrap();
    let y = outputs(&mut *b, 2, &[0, 1, 2, 3, 1000]);
    assert_eq!(
        y,
        [
            [-0.2, 0.1],
            [0.4, 0.3],
            [5.0, -0.001],
            [5.0, -0.001],
            [5.0, -0.001]
        ]
    );

    // No `columns`: every column in file order.
    let mut b = build(&d, "file: \"offset.csv\"", 1.0).unwrap();
    assert_eq!(outputs(&mut *b, 3, &[1]), [[0.01, 0.3, 0.4]]);

    // `every: 3`: the block runs on base ticks 0, 3, 6, … and plays row k on its k-th tick.
    let mut b = build(&d, "file: \"offset.csv\", columns: [\"dx\"]", 3.0).unwrap();
    assert_eq!(
        outputs(&mut *b, 1, &[0, 3, 6, 9]),
        [[0.1], [0.3], [-0.001], [-0.001]]
    );
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn malformed_files_name_the_file_and_line() {
    let d = folder("bad");
    let at = |f: &str| d.join(f).display().to_string();
    let e = error(&d, "a.csv", "dx,dy\n0,1\n2,3\n", "\"dz\"");
    assert!(
        e.starts_with(&format!(
            "columns: {} has no column `dz` (its header names: dx, dy)",
            at("a.csv")
        )),
        "{e}"
    );
    let e = error(&d, "b.csv", "dx,dy\n0,1\n2\n", "");
    assert!(
        e.starts_with(&format!(
            "file: {}:3: 1 fields, the header has 2",
            at("b.csv")
        )),
        "{e}"
    );
    let e = error(&d, "c.csv", "dx,dy\n0,1\n2,abc\n", "");
    assert!(
        e.contains(&format!(
            "{}:3: column `dy`: field 2 is not a number",
            at("c.csv")
        )),
        "{e}"
    );
    let e = error(&d, "d.csv", "dx,dy\n0,1\n\n2,3\n", "");
    assert!(
        e.contains(&format!("{}:3: empty line inside the table", at("d.csv"))),
        "{e}"
    );
    let e = error(&d, "e.csv", "dx,dy\n", "");
    assert!(e.contains("has a header but no rows"), "{e}");
    let e = error(&d, "f.csv", "dx,dx\n0,1\n", "");
    assert!(
        e.contains(&format!("{}:1: column `dx` appears twice", at("f.csv"))),
        "{e}"
    );
    let e = error(&d, "g.csv", "dx,dy\n0,inf\n", "");
    assert!(
        e.contains(":2: column `dy`: `inf` is not a finite number"),
        "{e}"
    );
    let e = error(&d, "h.csv", "", "");
    assert!(e.contains("is empty"), "{e}");
    // A column the selection skips is still checked: a bad number anywhere is a bad file.
    let e = error(&d, "i.csv", "dx,dy\n0,x\n", "\"dx\"");
    assert!(
        e.contains(":2: column `dy`: field 2 is not a number"),
        "{e}"
    );
    let e = build(&d, "file: \"missing.csv\"", 1.0).err().unwrap();
    assert!(
        e[0].message
            .starts_with(&format!("cannot read {}", at("missing.csv"))),
        "{:?}",
        e[0]
    );
    std::fs::remove_dir_all(d).unwrap();
}
