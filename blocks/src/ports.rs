//! Port indices named once.
//!
//! A block reads its inputs and writes its outputs by index (`u.get(i)`, `y.set(i, …)`), and the index of a port is
//! its position in [`BlockSpec`](ctrlgraph_core::BlockSpec). Each block therefore names its indices as associated
//! constants (`const IN_X: usize = 0;`, `const OUT_U: usize = 0;`) and builds its spec with [`ports!`], keyed by
//! the same constants; `output`, `update` and `infer` use only the constants. [`ports!`] checks at compile time
//! that the constants number the list 0, 1, 2… in order, so a port moved in the spec without its constant, or a
//! constant renumbered without its port, does not compile.

/// A port list keyed by index constants: `ports![Self::IN_X => PortSpec::input(…), Self::IN_PSI => …]`.
///
/// Expands to the `Vec<PortSpec>` of the listed ports, after a compile-time assertion that the keys are 0, 1, 2…
/// in the order written.
macro_rules! ports {
    ($($index:expr => $port:expr),+ $(,)?) => {{
        const {
            let order: &[usize] = &[$($index),+];
            let mut i = 0;
            while i < order.len() {
                assert!(
                    order[i] == i,
                    "port index constants must number the ports 0, 1, 2… in the order they are listed"
                );
                i += 1;
            }
        }
        vec![$($port),+]
    }};
}

pub(crate) use ports;

#[cfg(test)]
mod tests {
    use ctrlgraph_core::{PortSpec, Shape};

    const A: usize = 0;
    const B: usize = 1;

    #[test]
    fn builds_the_list_in_order() {
        let v = ports![
            A => PortSpec::input("a", Shape::SCALAR),
            B => PortSpec::input("b", Shape::vector(2)),
        ];
        assert_eq!(v.len(), 2);
        assert_eq!((v[A].name.as_str(), v[B].name.as_str()), ("a", "b"));
    }
}
