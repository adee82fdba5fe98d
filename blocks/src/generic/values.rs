//! Numeric parameter values shared by the generic blocks, and the checks every constructor applies to them.
//!
//! Many generic blocks take a parameter that may be a bare number, a list or a matrix (`value`, `initial`,
//! `lower`, `k`…). [`Array`] reads all three spellings from RON, keeping which one was written because it carries
//! meaning: **a bare number broadcasts** to whatever shape the block ends up with (possibly inferred from its
//! input), while **a list or a matrix fixes the shape** of the block's ports. [`Array::dense`] then checks it
//! (empty lists, ragged rows, NaN) and returns the values column-major, the layout of every signal.

use ctrlgraph_core::{ParamError, PortSpec, Shape};
use serde::de::{self, Deserialize, Deserializer, SeqAccess, Visitor};
use serde::{Serialize, Serializer};
use std::fmt;

/// A numeric parameter as written in a diagram: `2.0`, `[1.0, 2.0]` or `[[1.0, 2.0], [3.0, 4.0]]` (rows).
#[derive(Clone, Debug, PartialEq)]
pub enum Array {
    /// A bare number: broadcasts to the block's shape.
    Number(f64),
    /// A list of numbers: a column vector of that length.
    List(Vec<f64>),
    /// A list of rows: a matrix (rows × columns).
    Rows(Vec<Vec<f64>>),
}

impl Array {
    /// A bare number (used for parameter defaults).
    pub fn number(x: f64) -> Self {
        Array::Number(x)
    }

    /// Checks the value and lays it out column-major. `allow_infinite` admits `inf`/`-inf` (limits); NaN is never
    /// accepted.
    pub fn dense(&self, name: &str, allow_infinite: bool) -> Result<Dense, ParamError> {
        let (shape, data) = match self {
            Array::Number(x) => (None, vec![*x]),
            Array::List(v) => {
                if v.is_empty() {
                    return Err(ParamError::new(name, format!("`{name}` is an empty list"))
                        .hint("give at least one number, e.g. [0.0]"));
                }
                (Some(Shape::vector(v.len())), v.clone())
            }
            Array::Rows(rows) => {
                let (r, c, data) = matrix(name, rows)?;
                (Some(Shape::matrix(r, c)), data)
            }
        };
        check_numbers(name, &data, allow_infinite)?;
        Ok(Dense { shape, data })
    }
}

/// A checked [`Array`]: its values column-major and, unless it was written as a bare number, its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    /// `None` for a bare number, which broadcasts.
    pub shape: Option<Shape>,
    /// Values, column-major (one value for a bare number).
    pub data: Vec<f64>,
}

impl Dense {
    /// The values expanded to `n` elements: a bare number repeated, otherwise the values themselves (whose length
    /// the caller has already matched to `n`).
    pub fn expand(&self, n: usize) -> Vec<f64> {
        if self.shape.is_none() {
            vec![self.data[0]; n]
        } else {
            self.data.clone()
        }
    }
}

/// The shape shared by several parameters under the broadcast rule: bare numbers take any shape, every list or
/// matrix must have the same shape. `None` when all of them are bare numbers.
pub fn common_shape(params: &[(&str, &Dense)]) -> Result<Option<Shape>, ParamError> {
    let mut first: Option<(&str, Shape)> = None;
    for (name, d) in params {
        let Some(s) = d.shape else { continue };
        match first {
            None => first = Some((name, s)),
            Some((n0, s0)) if s0 != s => {
                return Err(ParamError::new(
                    name,
                    format!("`{name}` has shape {s} but `{n0}` has shape {s0}"),
                )
                .hint("lists must all have the same length; write a bare number to use one value for every element"));
            }
            Some(_) => {}
        }
    }
    Ok(first.map(|(_, s)| s))
}

/// Checks a matrix written as rows (non-empty, not ragged) and returns `(rows, cols, column-major data)`.
pub fn matrix(name: &str, rows: &[Vec<f64>]) -> Result<(usize, usize, Vec<f64>), ParamError> {
    let example = "e.g. [[1.0, 0.0], [0.0, 1.0]]";
    if rows.is_empty() || rows[0].is_empty() {
        return Err(
            ParamError::new(name, format!("`{name}` is an empty matrix")).hint(format!(
                "write the matrix as a list of non-empty rows, {example}"
            )),
        );
    }
    let cols = rows[0].len();
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(ParamError::new(
            name,
            format!(
                "row {i} of `{name}` has {} entries but row 0 has {cols} (ragged matrix)",
                r.len()
            ),
        )
        .hint(format!(
            "every row of a matrix must have the same number of entries, {example}"
        )));
    }
    let mut data = Vec::with_capacity(rows.len() * cols);
    for j in 0..cols {
        data.extend(rows.iter().map(|r| r[j]));
    }
    check_numbers(name, &data, false)?;
    Ok((rows.len(), cols, data))
}

/// Rejects NaN (always) and infinities (unless allowed), naming the first bad element.
pub fn check_numbers(name: &str, data: &[f64], allow_infinite: bool) -> Result<(), ParamError> {
    let bad = |x: &f64| x.is_nan() || (!allow_infinite && x.is_infinite());
    match data.iter().position(bad) {
        None => Ok(()),
        Some(i) => {
            let what = if data.len() == 1 {
                format!("`{name}` is {}", data[i])
            } else {
                format!("`{name}` has {} at element {i} (column-major)", data[i])
            };
            let hint = if allow_infinite {
                "use a finite number, or inf/-inf for no limit"
            } else {
                "use finite numbers"
            };
            Err(ParamError::new(name, what).hint(hint))
        }
    }
}

/// Written back the way it was read: a number, a list, or a list of rows (for the catalog's defaults).
impl Serialize for Array {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Array::Number(x) => s.serialize_f64(*x),
            Array::List(v) => v.serialize(s),
            Array::Rows(r) => r.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Array {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ArrayVisitor)
    }
}

const EXPECTING: &str = "a number, a list of numbers, or a matrix as a list of rows";

struct ArrayVisitor;

impl<'de> Visitor<'de> for ArrayVisitor {
    type Value = Array;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(EXPECTING)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Array, E> {
        Ok(Array::Number(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Array, E> {
        Ok(Array::Number(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Array, E> {
        Ok(Array::Number(v as f64))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Array, A::Error> {
        // Elements decide the form: all numbers make a list, all lists make rows; a mix is an error rather than
        // a guess.
        let mut nums = Vec::new();
        let mut rows = Vec::new();
        while let Some(e) = seq.next_element::<Elem>()? {
            match e {
                Elem::Num(x) => nums.push(x),
                Elem::Row(r) => rows.push(r),
            }
        }
        match (nums.is_empty(), rows.is_empty()) {
            (_, true) => Ok(Array::List(nums)),
            (true, false) => Ok(Array::Rows(rows)),
            (false, false) => Err(de::Error::custom(
                "a list mixes numbers and rows; write a list of numbers or a matrix as a list of rows",
            )),
        }
    }
}

/// One element of a list: a number, or a row of a matrix.
enum Elem {
    Num(f64),
    Row(Vec<f64>),
}

impl<'de> Deserialize<'de> for Elem {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Elem;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a row of numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Elem, E> {
                Ok(Elem::Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Elem, E> {
                Ok(Elem::Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Elem, E> {
                Ok(Elem::Num(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Elem, A::Error> {
                let mut row = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    row.push(x);
                }
                Ok(Elem::Row(row))
            }
        }
        d.deserialize_any(V)
    }
}

/// The `u` input and `y` output of an element-wise block: of `shape` when it is known, else inferred from the
/// wire into `u`.
pub fn same_shape_ports(shape: Option<Shape>) -> (PortSpec, PortSpec) {
    match shape {
        Some(s) => (PortSpec::input("u", s), PortSpec::output("y", s)),
        None => (
            PortSpec::input("u", Shape::SCALAR).inferred(),
            PortSpec::output("y", Shape::SCALAR).inferred(),
        ),
    }
}

/// The shape a block's ports take from a resolved parameter shape, or an error for an inferred input whose shape
/// disagrees with one fixed by parameters. Shared by blocks whose input and output have the same shape.
pub fn check_input_shape(fixed: Option<Shape>, port: &str, got: Shape) -> Result<Shape, String> {
    match fixed {
        Some(s) if s != got => Err(format!(
            "input `{port}` has shape {got} but the block's parameters fix its shape to {s}"
        )),
        _ => Ok(got),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Array, String> {
        let p = ctrlgraph_core::registry::parse_param_text(&format!("x: {text}")).unwrap();
        p.entries[0]
            .1
            .clone()
            .into_rust::<Array>()
            .map_err(|e| e.to_string())
    }

    #[test]
    fn reads_the_three_spellings() {
        assert_eq!(parse("2"), Ok(Array::Number(2.0)));
        assert_eq!(parse("-1.5"), Ok(Array::Number(-1.5)));
        assert_eq!(parse("[1, 2.5]"), Ok(Array::List(vec![1.0, 2.5])));
        assert_eq!(
            parse("[[1, 2], [3, 4]]"),
            Ok(Array::Rows(vec![vec![1.0, 2.0], vec![3.0, 4.0]]))
        );
        assert!(parse("[1, [2]]")
            .unwrap_err()
            .contains("mixes numbers and rows"));
        assert!(parse("\"a\"").unwrap_err().contains(EXPECTING));
    }

    #[test]
    fn dense_is_column_major_and_checked() {
        let d = parse("[[1, 2], [3, 4]]")
            .unwrap()
            .dense("k", false)
            .unwrap();
        assert_eq!(d.shape, Some(Shape::matrix(2, 2)));
        assert_eq!(d.data, vec![1.0, 3.0, 2.0, 4.0]);
        let e = parse("[[1, 2], [3]]")
            .unwrap()
            .dense("k", false)
            .unwrap_err();
        assert!(
            e.message
                .contains("row 1 of `k` has 1 entries but row 0 has 2"),
            "{e:?}"
        );
        let e = parse("[1, NaN]").unwrap().dense("k", true).unwrap_err();
        assert!(e.message.contains("NaN at element 1"), "{e:?}");
        assert!(parse("inf").unwrap().dense("k", true).is_ok());
        assert!(parse("inf").unwrap().dense("k", false).is_err());
        assert!(parse("[]")
            .unwrap()
            .dense("k", false)
            .unwrap_err()
            .message
            .contains("empty"));
    }

    #[test]
    fn bare_numbers_broadcast_lists_must_agree() {
        let n = Array::Number(1.0).dense("a", false).unwrap();
        let l2 = Array::List(vec![1.0, 2.0]).dense("b", false).unwrap();
        let l3 = Array::List(vec![1.0, 2.0, 3.0]).dense("c", false).unwrap();
        assert_eq!(common_shape(&[("a", &n)]), Ok(None));
        assert_eq!(
            common_shape(&[("a", &n), ("b", &l2)]),
            Ok(Some(Shape::vector(2)))
        );
        let e = common_shape(&[("b", &l2), ("a", &n), ("c", &l3)]).unwrap_err();
        assert_eq!(e.message, "`c` has shape [3] but `b` has shape [2]");
        assert_eq!(n.expand(3), vec![1.0; 3]);
    }
}
