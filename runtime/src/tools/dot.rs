//! Graphviz DOT output of a diagram: blocks as nodes labelled with their kind, wires as labelled edges
//! (feedthrough wires solid, wires into stateful inputs dashed), subsystems as clusters.

use ctrlgraph_core::Plan;
use std::fmt::Write;

fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The source side of a wire label without its block: `err.x[4..6]` → `x[4..6]` (a range has dots of its own,
/// so the split is at the end of the block id, not at the last dot).
fn source_port<'a>(label: &'a str, block: &str) -> &'a str {
    label
        .strip_prefix(block)
        .and_then(|r| r.strip_prefix('.'))
        .or_else(|| label.split_once('.').map(|(_, p)| p))
        .unwrap_or(label)
}

/// Renders a plan as DOT.
pub fn to_dot(plan: &Plan) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "digraph {} {{", quote(plan.name()));
    let _ = writeln!(
        s,
        "  rankdir=LR;\n  node [shape=box, style=rounded, fontname=\"Helvetica\"];"
    );
    let ids = plan.block_ids();
    let kinds = plan.block_kinds();
    let every = plan.block_every();
    // Subsystems, longest prefix first so that nested parts land in the innermost cluster.
    let mut subs: Vec<&String> = plan.subsystems().iter().collect();
    subs.sort();
    let node = |i: usize| {
        let label = if every[i] > 1 {
            format!("{}\\n{} (every {})", ids[i], kinds[i], every[i])
        } else {
            format!("{}\\n{}", ids[i], kinds[i])
        };
        let shape = if kinds[i] == "Io" { ", shape=cds" } else { "" };
        format!(
            "{} [label=\"{}\"{shape}];",
            quote(&ids[i]),
            label.replace('"', "'")
        )
    };
    let owner_of = |id: &str| -> Option<String> {
        subs.iter()
            .filter(|p| id.starts_with(&format!("{p}/")))
            .max_by_key(|p| p.len())
            .map(|p| p.to_string())
    };
    let block_owner: Vec<Option<String>> = ids.iter().map(|i| owner_of(i)).collect();
    let sub_owner: Vec<Option<String>> = subs.iter().map(|p| owner_of(p)).collect();
    let subs: Vec<String> = subs.iter().map(|p| p.to_string()).collect();
    struct Tree<'a> {
        subs: &'a [String],
        sub_owner: &'a [Option<String>],
        block_owner: &'a [Option<String>],
        nodes: Vec<String>,
    }
    fn emit(s: &mut String, t: &Tree, prefix: Option<&String>, depth: usize) {
        let pad = "  ".repeat(depth);
        for (i, o) in t.block_owner.iter().enumerate() {
            if o.as_ref() == prefix {
                let _ = writeln!(s, "{pad}{}", t.nodes[i]);
            }
        }
        for (k, sub) in t.subs.iter().enumerate() {
            if t.sub_owner[k].as_ref() == prefix {
                let _ = writeln!(s, "{pad}subgraph {} {{", quote(&format!("cluster_{sub}")));
                let _ = writeln!(s, "{pad}  label={}; style=dashed;", quote(sub));
                emit(s, t, Some(sub), depth + 1);
                let _ = writeln!(s, "{pad}}}");
            }
        }
    }
    let tree = Tree {
        subs: &subs,
        sub_owner: &sub_owner,
        block_owner: &block_owner,
        nodes: (0..ids.len()).map(node).collect(),
    };
    emit(&mut s, &tree, None, 1);
    let specs = plan.block_specs();
    for w in plan.wires() {
        let dst_port = &specs[w.dst].inputs[w.dst_port];
        let style = if dst_port.feedthrough {
            ""
        } else {
            ", style=dashed"
        };
        let _ = writeln!(
            s,
            "  {} -> {} [label={}{style}];",
            quote(&ids[w.src]),
            quote(&ids[w.dst]),
            quote(&format!(
                "{} → {}",
                source_port(&w.label, &ids[w.src]),
                dst_port.name
            ))
        );
    }
    s.push_str("}\n");
    s
}

#[cfg(test)]
mod tests {
    use super::source_port;

    #[test]
    fn edge_labels_keep_range_selections() {
        assert_eq!(source_port("err.x[4..6]", "err"), "x[4..6]");
        assert_eq!(source_port("err.x", "err"), "x");
        assert_eq!(source_port("dobc/lp.y[0]", "dobc/lp"), "y[0]");
    }
}
