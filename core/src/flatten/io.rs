//! `Io` blocks: the declared ports of the top level's adapter binding and of a part's boundary.

use super::IoDecl;
use crate::code::Code;
use crate::diag::Diagnostic;
use crate::params::ParamMap;
use crate::shape::Shape;
use ron::Value;

pub(super) fn io_decl(p: &ParamMap, top: bool) -> Result<IoDecl, Diagnostic> {
    let mut io = IoDecl {
        inputs: vec![],
        outputs: vec![],
        boundary: !top,
    };
    for (k, v) in &p.entries {
        let list = match k.as_str() {
            "inputs" => &mut io.inputs,
            "outputs" => &mut io.outputs,
            other => {
                return Err(Diagnostic::new(
                    Code::UnknownParam,
                    format!("unknown parameter `{other}` of `Io`"),
                )
                .hint("`Io` takes `inputs: {\"name\": size}` and `outputs: {\"name\": size}`"));
            }
        };
        let Value::Map(m) = v else {
            return Err(Diagnostic::new(
                Code::BadParam,
                format!("`Io.{k}` must be a map `{{\"name\": size}}`"),
            )
            .hint("e.g. `outputs: {\"pose\": 4, \"vel\": 4}`"));
        };
        for (name, size) in m.iter() {
            let Value::String(name) = name else {
                return Err(Diagnostic::new(
                    Code::BadParam,
                    format!("`Io.{k}`: port names must be strings"),
                ));
            };
            let shape = match size {
                Value::Number(n)
                    if n.into_f64() >= 1.0
                        && n.into_f64().fract() == 0.0
                        && n.into_f64() <= crate::block::MAX_WIDTH as f64 =>
                {
                    Shape::vector(n.into_f64() as usize)
                }
                Value::Seq(rc) if rc.len() == 2 => match (&rc[0], &rc[1]) {
                    (Value::Number(r), Value::Number(c))
                        if r.into_f64() >= 1.0
                            && c.into_f64() >= 1.0
                            && r.into_f64().fract() == 0.0
                            && c.into_f64().fract() == 0.0
                            && r.into_f64() * c.into_f64() <= crate::block::MAX_WIDTH as f64 =>
                    {
                        Shape::matrix(r.into_f64() as usize, c.into_f64() as usize)
                    }
                    _ => return Err(bad_size(k, name)),
                },
                _ => return Err(bad_size(k, name)),
            };
            list.push((name.clone(), shape));
        }
    }
    Ok(io)
}

pub(super) fn bad_size(k: &str, name: &str) -> Diagnostic {
    Diagnostic::new(
        Code::BadParam,
        format!(
            "`Io.{k}`: the size of `{name}` must be a positive integer or [rows, cols], at most {} elements",
            crate::block::MAX_WIDTH
        ),
    )
    .hint("e.g. `\"pose\": 4`")
}
