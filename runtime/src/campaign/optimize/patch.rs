//! The diagram with the best values written into its text ([`patch`]): a constant's value or a block
//! parameter's value replaced in place (or the parameter added to its block), every comment and the layout kept.
//! A part's constant set in its Subsystem block's `params` is patched there too. Targets that are not written in
//! the top-level file (a block inside a subsystem, a part constant left at its default) cannot be
//! patched there; those are reported, and `best.sets` covers them.

use ctrlgraph_core::source::Locations;

/// `text` with each `(target, value)` written in: `const` or `id.param` of a top-level block.
pub fn patch(text: &str, values: &[(String, String)]) -> Result<String, String> {
    let loc = Locations::scan(text);
    // (start, end, replacement), applied from the end so earlier offsets stay valid.
    let mut edits: Vec<(usize, usize, String)> = vec![];
    for (k, v) in values {
        if let Some(span) = loc.konst(k) {
            let (s, e) = value_after(text, span.offset + span.len)
                .ok_or_else(|| format!("constant `{k}`: cannot find its value"))?;
            edits.push((s, e, v.clone()));
            continue;
        }
        let (id, param) = k
            .rsplit_once('.')
            .ok_or_else(|| format!("`{k}` is not a constant of the top-level file"))?;
        let b = loc
            .block(id)
            .ok_or_else(|| format!("`{k}`: block `{id}` is not declared in the top-level file"))?;
        match b.params.iter().find(|(p, _)| p == param) {
            Some((_, span)) => {
                let (s, e) = value_after(text, span.offset + span.len)
                    .ok_or_else(|| format!("`{k}`: cannot find its value"))?;
                edits.push((s, e, v.clone()));
            }
            // A part's constant, set in the Subsystem block's `params: { "name": value }`.
            None if text[b.body.offset..b.body.offset + b.body.len].contains("params:") => {
                let body = &text[b.body.offset..b.body.offset + b.body.len];
                let key = format!("{param:?}");
                let at = body
                    .find("params:")
                    .and_then(|p| body[p..].find(&key).map(|q| b.body.offset + p + q + key.len()))
                    .ok_or_else(|| format!("`{k}`: the part `{id}`'s constant `{param}` is not set in its `params`"))?;
                let (s, e) =
                    value_after(text, at).ok_or_else(|| format!("`{k}`: cannot find its value"))?;
                edits.push((s, e, v.clone()));
            }
            None => {
                // Right after the kind's `(` (the body's span of an empty `()` starts at the parenthesis).
                let from = b.kind_span.offset + b.kind_span.len;
                let open = from
                    + text[from..]
                        .find('(')
                        .ok_or_else(|| format!("`{k}`: no `(` after the kind"))?
                    + 1;
                edits.push((open, open, format!("{param}: {v}, ")));
            }
        }
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0));
    let mut out = text.to_string();
    for (s, e, r) in edits {
        out.replace_range(s..e, &r);
    }
    Ok(out)
}

/// The byte range of the RON value after the `:` that follows `from`: up to the `,` or closing bracket at its
/// own depth (strings and `//` comments skipped), trailing blanks excluded.
fn value_after(text: &str, from: usize) -> Option<(usize, usize)> {
    let b = text.as_bytes();
    let mut i = from + text[from..].find(':')? + 1;
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    let start = i;
    let mut depth = 0i32;
    while i < b.len() {
        match b[i] {
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
            }
            b'/' if b.get(i + 1) == Some(&b'/') && depth == 0 => break,
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' if depth == 0 => break,
            b')' | b']' | b'}' => depth -= 1,
            b',' if depth == 0 => break,
            _ => {}
        }
        i += 1;
    }
    let end = start + text[start..i.min(b.len())].trim_end().len();
    (end > start).then_some((start, end))
}

#[cfg(test)]
mod tests {
    use super::*;

    const D: &str = "Diagram(\n    name: \"d\",\n    period: 0.01,\n    consts: { \"kp\": 8.0, \"ki\": [1, 2] },\n    blocks: {\n        \"p\": Gain(k: \"$kp\"), // gain\n        \"s\": Step(time: 0.5, after: 1.0),\n        \"q\": Gain(),\n        \"sub\": Subsystem(file: \"x.ron\", params: { \"alpha\": 0.06, \"units\": \"cmd\" }),\n    },\n)\n";

    #[test]
    fn constants_and_block_parameters_are_replaced_in_place() {
        let v = |k: &str, x: &str| (k.to_string(), x.to_string());
        let out = patch(
            D,
            &[
                v("kp", "3.25"),
                v("s.time", "0.75"),
                v("ki", "[3, 4]"),
                v("q.k", "2.0"),
                v("sub.alpha", "0.125"),
            ],
        )
        .unwrap();
        assert!(
            out.contains("params: { \"alpha\": 0.125, \"units\": \"cmd\" }"),
            "{out}"
        );
        assert!(out.contains("\"kp\": 3.25, \"ki\": [3, 4] }"), "{out}");
        assert!(out.contains("Step(time: 0.75, after: 1.0)"), "{out}");
        assert!(out.contains("\"q\": Gain(k: 2.0, )"), "{out}");
        assert!(out.contains("\"p\": Gain(k: \"$kp\"), // gain"), "{out}");
        assert!(patch(D, &[v("nope.k", "1")])
            .unwrap_err()
            .contains("block `nope`"));
    }
}
