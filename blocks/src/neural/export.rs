//! A pure-Rust ONNX writer for dense MLPs (S7.6): a chain of `Gemm` nodes (each optionally followed by `Relu`),
//! input `"input"` `[N, in]`, output `"output"` `[N, out]`, opset 13, f32. Input/output normalisation and free-form
//! metadata go to the model's `metadata_props`; the [`Onnx`](super::onnx::Onnx) block and `ctrlgraph nn` read them
//! back.
//!
//! Written with tract-onnx's own protobuf types (`tract_onnx::pb`) and `prost`, so what is written is exactly what
//! the loader decodes.

use prost::Message;
use tract_onnx::pb;
use tract_onnx::pb::tensor_proto::DataType;

/// Metadata key of the input mean (comma-separated numbers).
pub const KEY_IN_MEAN: &str = "ctrlgraph.in_mean";
/// Metadata key of the input standard deviation.
pub const KEY_IN_STD: &str = "ctrlgraph.in_std";
/// Metadata key of the output mean.
pub const KEY_OUT_MEAN: &str = "ctrlgraph.out_mean";
/// Metadata key of the output standard deviation.
pub const KEY_OUT_STD: &str = "ctrlgraph.out_std";

/// One dense layer `y = W x + b`, optionally followed by ReLU.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    /// Number of inputs of the layer.
    pub inputs: usize,
    /// Number of outputs of the layer.
    pub outputs: usize,
    /// row-major [outputs][inputs]
    pub weights: Vec<f32>,
    /// `outputs` biases.
    pub bias: Vec<f32>,
    /// Apply ReLU after the affine map.
    pub relu: bool,
}

/// Input/output normalisation of a network: it sees `(x − in_mean)/in_std` and its raw output `y` is de-normalised
/// as `y·out_std + out_mean`.
#[derive(Clone, Debug, PartialEq)]
pub struct Normalization {
    /// Mean of each input (length = network inputs).
    pub in_mean: Vec<f32>,
    /// Standard deviation of each input (non-zero).
    pub in_std: Vec<f32>,
    /// Mean of each output (length = network outputs).
    pub out_mean: Vec<f32>,
    /// Standard deviation of each output.
    pub out_std: Vec<f32>,
}

/// Formats numbers as the comma-separated list stored in metadata (`{}` is shortest round-trip).
pub fn format_list(v: &[f32]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// Parses a comma-separated list of numbers (as written by [`format_list`]; whitespace allowed).
pub fn parse_list(s: &str) -> Result<Vec<f64>, String> {
    if s.trim().is_empty() {
        return Ok(Vec::new());
    }
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{}` is not a number", t.trim()))
        })
        .collect()
}

/// Serialises an MLP (Gemm(+Relu) chain, input "input" [N, in], output "output" [N, out], opset 13, f32) to ONNX
/// ModelProto bytes; normalisation and `metadata` go to metadata_props (normalisation under keys
/// "ctrlgraph.in_mean", "ctrlgraph.in_std", "ctrlgraph.out_mean", "ctrlgraph.out_std" as comma-separated numbers).
pub fn mlp_to_onnx(
    layers: &[Dense],
    norm: Option<&Normalization>,
    metadata: &[(String, String)],
) -> Result<Vec<u8>, String> {
    Ok(mlp_model(layers, norm, metadata)?.encode_to_vec())
}

/// The same model as [`mlp_to_onnx`], as a `ModelProto` (to inspect or amend before encoding).
pub fn mlp_model(
    layers: &[Dense],
    norm: Option<&Normalization>,
    metadata: &[(String, String)],
) -> Result<pb::ModelProto, String> {
    check(layers, norm, metadata)?;
    let n_in = layers[0].inputs;
    let n_out = layers[layers.len() - 1].outputs;
    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let mut x = "input".to_string();
    for (i, l) in layers.iter().enumerate() {
        let last = i + 1 == layers.len();
        let w = format!("layer{i}.weight");
        let b = format!("layer{i}.bias");
        inits.push(tensor_f32(&w, &[l.outputs, l.inputs], &l.weights));
        inits.push(tensor_f32(&b, &[l.outputs], &l.bias));
        let gemm_out = if last && !l.relu {
            "output".to_string()
        } else {
            format!("layer{i}.gemm")
        };
        nodes.push(pb::NodeProto {
            input: vec![x.clone(), w, b],
            output: vec![gemm_out.clone()],
            name: format!("layer{i}.Gemm"),
            op_type: "Gemm".into(),
            attribute: vec![
                attr_float("alpha", 1.0),
                attr_float("beta", 1.0),
                attr_int("transB", 1),
            ],
            ..Default::default()
        });
        x = gemm_out;
        if l.relu {
            let relu_out = if last {
                "output".to_string()
            } else {
                format!("layer{i}.relu")
            };
            nodes.push(pb::NodeProto {
                input: vec![x.clone()],
                output: vec![relu_out.clone()],
                name: format!("layer{i}.Relu"),
                op_type: "Relu".into(),
                ..Default::default()
            });
            x = relu_out;
        }
    }
    let mut props: Vec<pb::StringStringEntryProto> = Vec::new();
    if let Some(n) = norm {
        for (k, v) in [
            (KEY_IN_MEAN, &n.in_mean),
            (KEY_IN_STD, &n.in_std),
            (KEY_OUT_MEAN, &n.out_mean),
            (KEY_OUT_STD, &n.out_std),
        ] {
            props.push(entry(k, &format_list(v)));
        }
    }
    for (k, v) in metadata {
        props.push(entry(k, v));
    }
    let graph = pb::GraphProto {
        node: nodes,
        name: "mlp".into(),
        initializer: inits,
        input: vec![value_info("input", DataType::Float, n_in)],
        output: vec![value_info("output", DataType::Float, n_out)],
        ..Default::default()
    };
    Ok(pb::ModelProto {
        ir_version: 8,
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        producer_name: "ctrlgraph".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        graph: Some(graph),
        metadata_props: props,
        ..Default::default()
    })
}

fn check(
    layers: &[Dense],
    norm: Option<&Normalization>,
    metadata: &[(String, String)],
) -> Result<(), String> {
    if layers.is_empty() {
        return Err("an MLP needs at least one layer".into());
    }
    for (i, l) in layers.iter().enumerate() {
        if l.inputs == 0 || l.outputs == 0 {
            return Err(format!(
                "layer {i}: sizes must be positive (inputs {}, outputs {})",
                l.inputs, l.outputs
            ));
        }
        if l.weights.len() != l.inputs * l.outputs {
            return Err(format!(
                "layer {i}: weights has {} numbers, expected outputs × inputs = {} × {} = {}",
                l.weights.len(),
                l.outputs,
                l.inputs,
                l.inputs * l.outputs
            ));
        }
        if l.bias.len() != l.outputs {
            return Err(format!(
                "layer {i}: bias has {} numbers, expected {} (outputs)",
                l.bias.len(),
                l.outputs
            ));
        }
        if l.weights.iter().chain(&l.bias).any(|v| !v.is_finite()) {
            return Err(format!("layer {i}: weights and biases must be finite"));
        }
        if i > 0 && layers[i - 1].outputs != l.inputs {
            return Err(format!(
                "layer {i} takes {} inputs but layer {} gives {} outputs",
                l.inputs,
                i - 1,
                layers[i - 1].outputs
            ));
        }
    }
    let n_in = layers[0].inputs;
    let n_out = layers[layers.len() - 1].outputs;
    if let Some(n) = norm {
        for (name, v, want) in [
            ("in_mean", &n.in_mean, n_in),
            ("in_std", &n.in_std, n_in),
            ("out_mean", &n.out_mean, n_out),
            ("out_std", &n.out_std, n_out),
        ] {
            if v.len() != want {
                return Err(format!(
                    "normalisation {name} has {} numbers, expected {want}",
                    v.len()
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(format!("normalisation {name} must be finite"));
            }
        }
        if n.in_std.contains(&0.0) {
            return Err("normalisation in_std must be non-zero".into());
        }
    }
    for (k, _) in metadata {
        if norm.is_some()
            && [KEY_IN_MEAN, KEY_IN_STD, KEY_OUT_MEAN, KEY_OUT_STD].contains(&k.as_str())
        {
            return Err(format!(
                "metadata key `{k}` is reserved for the normalisation; pass it as `norm`"
            ));
        }
        if metadata.iter().filter(|(k2, _)| k2 == k).count() > 1 {
            return Err(format!("metadata key `{k}` given twice"));
        }
    }
    Ok(())
}

fn entry(k: &str, v: &str) -> pb::StringStringEntryProto {
    pb::StringStringEntryProto {
        key: k.into(),
        value: v.into(),
    }
}

fn tensor_f32(name: &str, dims: &[usize], data: &[f32]) -> pb::TensorProto {
    pb::TensorProto {
        dims: dims.iter().map(|d| *d as i64).collect(),
        data_type: DataType::Float as i32,
        float_data: data.to_vec(),
        name: name.into(),
        ..Default::default()
    }
}

fn attr_float(name: &str, f: f32) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Float as i32,
        f,
        ..Default::default()
    }
}

fn attr_int(name: &str, i: i64) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Int as i32,
        i,
        ..Default::default()
    }
}

/// A `[N, n]` tensor value description with a symbolic batch dimension `N`.
pub(crate) fn value_info(name: &str, elem: DataType, n: usize) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{dimension::Value, Dimension};
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: elem as i32,
                shape: Some(pb::TensorShapeProto {
                    dim: vec![
                        Dimension {
                            value: Some(Value::DimParam("N".into())),
                            ..Default::default()
                        },
                        Dimension {
                            value: Some(Value::DimValue(n as i64)),
                            ..Default::default()
                        },
                    ],
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(inputs: usize, outputs: usize, relu: bool) -> Dense {
        Dense {
            inputs,
            outputs,
            weights: vec![0.5; inputs * outputs],
            bias: vec![0.0; outputs],
            relu,
        }
    }

    #[test]
    fn writes_a_gemm_relu_chain() {
        let m = mlp_model(&[layer(2, 5, true), layer(5, 3, false)], None, &[]).unwrap();
        let g = m.graph.unwrap();
        let ops: Vec<_> = g.node.iter().map(|n| n.op_type.as_str()).collect();
        assert_eq!(ops, ["Gemm", "Relu", "Gemm"]);
        assert_eq!(g.node.last().unwrap().output, ["output"]);
        assert_eq!(g.input[0].name, "input");
        assert_eq!(m.opset_import[0].version, 13);
    }

    #[test]
    fn rejects_inconsistent_layers() {
        let e = mlp_to_onnx(&[layer(2, 5, true), layer(4, 3, false)], None, &[]).unwrap_err();
        assert!(
            e.contains("layer 1 takes 4 inputs but layer 0 gives 5"),
            "{e}"
        );
        let mut bad = layer(2, 5, true);
        bad.weights.pop();
        let e = mlp_to_onnx(&[bad], None, &[]).unwrap_err();
        assert!(e.contains("weights has 9 numbers, expected"), "{e}");
        assert!(mlp_to_onnx(&[], None, &[]).is_err());
        let norm = Normalization {
            in_mean: vec![0.0; 3],
            in_std: vec![1.0; 2],
            out_mean: vec![0.0; 5],
            out_std: vec![1.0; 5],
        };
        let e = mlp_to_onnx(&[layer(2, 5, true)], Some(&norm), &[]).unwrap_err();
        assert!(e.contains("in_mean has 3 numbers, expected 2"), "{e}");
    }

    #[test]
    fn lists_round_trip() {
        let v = [0.1f32, -2.5, 1e-7, 3.0];
        let back = parse_list(&format_list(&v)).unwrap();
        for (a, b) in v.iter().zip(&back) {
            assert_eq!(*a, *b as f32);
        }
        assert!(parse_list("1, x").unwrap_err().contains("`x`"));
    }
}
