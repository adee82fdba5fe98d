//! `TimeSeries`: plays back a table of numbers, one row per tick, from a CSV file or from the diagram itself.
//!
//! It is how a signal computed outside the diagram enters it tick by tick: a reference offset learnt offline (the
//! iterative-learning oracle of docs/architectures.md, played by `graphs/parts/arch1_correction.ron`), a recorded input, a test signal. The
//! table is read and checked once, when the block is built; a tick only copies one row (no allocation, no parsing).
//! Row k is the output of the block's k-th tick (t = k × its period), held between rows by the tick rate itself
//! (zero-order hold) and held at the last row after the end of the table.

use crate::ports::ports;
use ctrlgraph_core::{
    Block, BlockSpec, BuildCtx, Inputs, Outputs, ParamError, PortSpec, Registry, Shape, Tick,
};
use std::path::Path;
use std::sync::Arc;

ctrlgraph_core::params! {
    /// Parameters of [`TimeSeries`].
    pub struct TimeSeriesParams {
        /// CSV file, relative to the diagram file's folder: a header line of column names, then one line of
        /// numbers per tick, comma-separated. Empty: the table is `rows`.
        file: String = String::new(),
        /// The file's columns to output, in this order (names from its header). Empty: every column, in file order.
        columns: Vec<String> = Vec::new(),
        /// The table itself when there is no `file`: one list of numbers per tick, e.g. `[[0, 1], [0.5, 1]]`.
        rows: Vec<Vec<f64>> = Vec::new(),
    }
}

/// y_k = row min(k, n − 1) of the table.
#[derive(Clone, Debug)]
pub struct TimeSeries {
    /// Row-major, `width` numbers per row; shared by the clones of a plan (the table is never written).
    table: Arc<[f64]>,
    width: usize,
    /// Base ticks per tick of this block (`every`), to turn the base-tick index into a row index.
    steps: u64,
}

/// Hint for every problem in the file's contents.
const FILE_HINT: &str =
    "the file is a header line of column names, then one line of numbers per tick, \
     e.g. `dx,dy` / `0.01,-0.002`";

/// Hint when the table is given twice or not at all.
const SOURCE_HINT: &str =
    "give the table either as `file: \"offset.csv\"` (relative to the diagram's folder) \
     or inline as `rows: [[…], …]`";

impl TimeSeries {
    /// Checks the parameters and reads the table (`ctx.dir.join(file)`).
    pub fn new(p: TimeSeriesParams, ctx: &BuildCtx) -> Result<Self, Vec<ParamError>> {
        let source = |m: &str| Err(vec![ParamError::block(m).hint(SOURCE_HINT)]);
        let (table, width) = match (p.file.is_empty(), p.rows.is_empty()) {
            (false, false) => return source("both `file` and `rows` are given"),
            (true, true) => return source("no table: neither `file` nor `rows` is given"),
            (false, true) => read_csv(&ctx.dir.join(&p.file), &p.columns, &ctx.inputs)?,
            (true, false) => {
                if !p.columns.is_empty() {
                    return Err(vec![ParamError::new(
                        "columns",
                        "`columns` names columns of a file, but the table is `rows`",
                    )
                    .hint("remove `columns`, or give the table as a `file` with a header")]);
                }
                inline(&p.rows)?
            }
        };
        let steps = (ctx.period / ctx.base_period).round().max(1.0) as u64;
        Ok(TimeSeries {
            table: table.into(),
            width,
            steps,
        })
    }

    /// Number of rows of the table.
    pub fn rows(&self) -> usize {
        self.table.len() / self.width
    }
}

/// The inline table, checked: rows of one length, finite numbers.
fn inline(rows: &[Vec<f64>]) -> Result<(Vec<f64>, usize), Vec<ParamError>> {
    let width = rows[0].len();
    if width == 0 {
        return Err(vec![ParamError::new("rows", "row 0 of `rows` is empty")
            .hint("every row lists one number per output element")]);
    }
    let mut table = Vec::with_capacity(rows.len() * width);
    for (i, r) in rows.iter().enumerate() {
        if r.len() != width {
            return Err(vec![ParamError::new(
                "rows",
                format!(
                    "row {i} of `rows` has {} numbers, row 0 has {width}",
                    r.len()
                ),
            )
            .hint("every row lists one number per output element")]);
        }
        if let Some(j) = r.iter().position(|x| !x.is_finite()) {
            return Err(vec![ParamError::new(
                "rows",
                format!("row {i} of `rows`: element {j} is {}", r[j]),
            )
            .hint("use finite numbers")]);
        }
        table.extend_from_slice(r);
    }
    Ok((table, width))
}

/// Longest column name of a table's header.
const MAX_NAME: usize = 64;

/// Whether `n` reads as a column name (what log.csv and hand-written tables use): not empty is checked apart.
fn is_column_name(n: &str) -> bool {
    n.chars().count() <= MAX_NAME
        && n.chars().all(|c| {
            c.is_alphanumeric() || matches!(c, '_' | '.' | '[' | ']' | '-' | ' ' | '/' | '(' | ')')
        })
}

/// Reads the CSV at `path` and returns the selected columns, row-major, and their count. Errors name the file and
/// the 1-based line.
fn read_csv(
    path: &Path,
    columns: &[String],
    inputs: &ctrlgraph_core::files::InputLog,
) -> Result<(Vec<f64>, usize), Vec<ParamError>> {
    let shown = path.display();
    let err = |msg: String| vec![ParamError::new("file", msg).hint(FILE_HINT)];
    let text = inputs.read_text(path).map_err(|e| {
        vec![ParamError::new("file", format!("cannot read {shown}: {e}"))
            .hint("`file` is a path to a CSV file, relative to the diagram file's folder")]
    })?;
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        return Err(err(format!("{shown} is empty")));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    // A file that is no table (a system file such as the password-hash file, named by mistake or on purpose) is
    // named and none of it is shown: errors quote the header's names and a row's fields only once the header reads
    // as column names.
    if !names.iter().all(|n| is_column_name(n)) {
        return Err(err(format!(
            "{shown} is not a CSV table: its first line is not a header of column names (letters, digits, spaces \
             and `_ . [ ] - / ( )`, at most {MAX_NAME} characters each)"
        )));
    }
    if let Some(i) = names.iter().position(|n| n.is_empty()) {
        return Err(err(format!(
            "{shown}:1: column {i} of the header has no name"
        )));
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(err(format!(
                "{shown}:1: column `{n}` appears twice in the header"
            )));
        }
    }
    let pick: Vec<usize> = if columns.is_empty() {
        (0..names.len()).collect()
    } else {
        let mut pick = Vec::with_capacity(columns.len());
        for c in columns {
            match names.iter().position(|n| n == c) {
                Some(i) => pick.push(i),
                None => {
                    return Err(vec![ParamError::new(
                        "columns",
                        format!("{shown} has no column `{c}`"),
                    )
                    .hint(format!("its header names: {}", names.join(", ")))])
                }
            }
        }
        pick
    };
    let mut table = Vec::new();
    let mut fields: Vec<&str> = Vec::with_capacity(names.len());
    let mut values: Vec<f64> = Vec::with_capacity(names.len());
    for (i, line) in lines {
        let at = i + 1;
        // Blank lines at the end (a trailing newline) are not rows; one in the middle would shift every later row
        // by a tick, so it is an error.
        if line.trim().is_empty() {
            if text.lines().skip(i).all(|l| l.trim().is_empty()) {
                break;
            }
            return Err(err(format!("{shown}:{at}: empty line inside the table")));
        }
        fields.clear();
        fields.extend(line.split(',').map(str::trim));
        if fields.len() != names.len() {
            return Err(err(format!(
                "{shown}:{at}: {} fields, the header has {}",
                fields.len(),
                names.len()
            )));
        }
        // Every field is checked, also those `columns` leaves out: a bad number anywhere means a bad file.
        values.clear();
        for (j, f) in fields.iter().enumerate() {
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() => values.push(x),
                // NaN or inf: the value itself is safe to show.
                Ok(_) => {
                    return Err(err(format!(
                        "{shown}:{at}: column `{}`: `{f}` is not a finite number",
                        names[j]
                    )))
                }
                // Anything else is not shown: the file may be no table at all.
                Err(_) => {
                    return Err(err(format!(
                        "{shown}:{at}: column `{}`: field {} is not a number",
                        names[j],
                        j + 1
                    )))
                }
            }
        }
        table.extend(pick.iter().map(|&j| values[j]));
    }
    if table.is_empty() {
        return Err(err(format!("{shown} has a header but no rows")));
    }
    Ok((table, pick.len()))
}

/// Port indices (see [`crate::ports`]).
impl TimeSeries {
    /// Output `y`.
    const OUT_Y: usize = 0;
}

impl Block for TimeSeries {
    fn spec(&self) -> BlockSpec {
        BlockSpec {
            inputs: vec![],
            outputs: ports![
                Self::OUT_Y => PortSpec::output("y", Shape::vector(self.width))
                    .doc("row k of the table on the block's k-th tick; the last row after the end"),
            ],
        }
    }
    fn output(&mut self, tick: &Tick, _u: &Inputs, y: &mut Outputs) {
        let last = self.rows() - 1;
        let k = usize::try_from(tick.index / self.steps).map_or(last, |k| k.min(last));
        y.set(
            Self::OUT_Y,
            &self.table[k * self.width..(k + 1) * self.width],
        );
    }
    /// No state: the row follows from the tick index alone, so the executor skips `update`.
    fn has_update(&self) -> bool {
        false
    }
}

/// Registers `TimeSeries`.
pub fn register(r: &mut Registry) {
    r.register::<TimeSeriesParams, TimeSeries, _>(
        "TimeSeries",
        "generic",
        "Plays back a table one row per tick: y = row k on the block's k-th tick (t = k × its period), held at the \
         last row after the end. The table is a CSV `file` (a header of column names, then one line of numbers per \
         tick; `columns` picks and orders columns by name) or inline `rows`; it is read and checked when the \
         diagram is built, with errors naming the file and line. No inputs.",
        "rows: [[0.0, 1.0], [0.5, 1.0], [1.0, 0.0]]",
        TimeSeries::new,
    );
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;

    #[test]
    fn plays_rows_then_holds_the_last() {
        let mut h = Harness::new("TimeSeries", "rows: [[1, 2], [3, 4], [5, 6]]", &[]);
        assert_close(
            &h.run(&[], 5)[0],
            &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 5.0, 6.0, 5.0, 6.0],
        );
    }

    #[test]
    fn rejects_bad_tables() {
        assert!(build_err("TimeSeries", "").contains("neither `file` nor `rows`"));
        assert!(build_err("TimeSeries", "file: \"a.csv\", rows: [[1]]").contains("both"));
        assert!(build_err("TimeSeries", "rows: [[1, 2], [3]]")
            .contains("row 1 of `rows` has 1 numbers, row 0 has 2"));
        assert!(build_err("TimeSeries", "rows: [[]]").contains("row 0 of `rows` is empty"));
        assert!(build_err("TimeSeries", "rows: [[1], [NaN]]")
            .contains("row 1 of `rows`: element 0 is NaN"));
        assert!(build_err("TimeSeries", "rows: [[1]], columns: [\"a\"]")
            .contains("`columns` names columns"));
        assert!(build_err("TimeSeries", "file: \"no/such/file.csv\"")
            .contains("no/such/file.csv: No such file"));
    }
}
