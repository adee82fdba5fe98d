//! The registry maps a block kind as written in RON (`Gain`, `Rlqr`…) to its constructor with typed parameters,
//! and produces the block catalog.

use crate::block::{Block, BlockSpec};
use crate::params::{FromParams, ParamDoc, ParamError, ParamMap};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// What a constructor may know about where its block lives.
#[derive(Clone, Debug)]
pub struct BuildCtx {
    /// Full id of the block in the flattened diagram (`dobc/kf`).
    pub block_id: String,
    /// The block's own period in seconds (`every × base period`).
    pub period: f64,
    /// Base period of the diagram in seconds.
    pub base_period: f64,
    /// Run seed, for blocks with random numbers (each derives its own stream from it and its id).
    pub seed: u64,
    /// Folder of the diagram file that declared the block (relative paths in parameters resolve against it).
    pub dir: PathBuf,
    /// Where a block reads the files its parameters name (models, tables, other diagrams), so that they become
    /// part of the run's fingerprint (`Plan::inputs`).
    pub inputs: crate::files::InputLog,
}

impl BuildCtx {
    /// A context for building blocks in tests.
    pub fn for_tests(period: f64) -> Self {
        BuildCtx {
            block_id: "test".into(),
            period,
            base_period: period,
            seed: 0,
            dir: PathBuf::from("."),
            inputs: Default::default(),
        }
    }

    /// A seed for this block's own random stream: the run seed mixed with a hash of the block id, so that two
    /// noisy blocks never share a stream and adding a block does not change another's numbers.
    pub fn block_seed(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.block_id.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        h ^ self.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
    }
}

type BuildFn =
    dyn Fn(&ParamMap, &BuildCtx) -> Result<Box<dyn Block>, Vec<ParamError>> + Send + Sync;

/// One registered block kind.
pub struct KindInfo {
    /// Name as written in RON.
    pub name: &'static str,
    /// Family (folder in `blocks/src/`), for the catalog.
    pub family: &'static str,
    /// One-paragraph description (what it computes, with the spec section it implements).
    pub doc: &'static str,
    /// Parameters of an example instance, in RON map syntax without braces; the catalog lists the ports of it.
    pub example: &'static str,
    /// Parameter catalog.
    pub params: fn() -> Vec<ParamDoc>,
    build: Box<BuildFn>,
}

impl KindInfo {
    /// Builds a block from parameters.
    pub fn build(&self, p: &ParamMap, ctx: &BuildCtx) -> Result<Box<dyn Block>, Vec<ParamError>> {
        (self.build)(p, ctx)
    }

    /// Builds the catalog example and returns its ports.
    pub fn example_spec(&self) -> Result<BlockSpec, String> {
        let p = parse_param_text(self.example)?;
        let b = self
            .build(&p, &BuildCtx::for_tests(0.01))
            .map_err(|e| format!("{e:?}"))?;
        Ok(b.spec())
    }

    /// The names of the parameters the kind lets change between ticks ([`Block::tunables`] of its example).
    pub fn tunable_names(&self) -> Vec<&'static str> {
        parse_param_text(self.example)
            .ok()
            .and_then(|p| self.build(&p, &BuildCtx::for_tests(0.01)).ok())
            .map(|b| b.tunables().into_iter().map(|t| t.name).collect())
            .unwrap_or_default()
    }
}

/// Parses `a: 1.0, b: [1, 2]` (the inside of a block's parentheses) into a [`ParamMap`].
pub fn parse_param_text(text: &str) -> Result<ParamMap, String> {
    let v: ron::Value =
        ron::from_str(&format!("{{{}}}", quote_keys(text))).map_err(|e| e.to_string())?;
    let mut p = ParamMap::default();
    if let ron::Value::Map(m) = v {
        for (k, v) in m {
            if let ron::Value::String(k) = k {
                p.entries.push((k, v));
            }
        }
    }
    Ok(p)
}

/// Turns `a: 1, b: 2` into `"a": 1, "b": 2` at the top nesting level.
fn quote_keys(text: &str) -> String {
    let mut out = String::new();
    let mut depth = 0i32;
    let mut ident = String::new();
    let mut in_str = false;
    for c in text.chars() {
        if in_str {
            out.push(c);
            if c == '"' {
                in_str = false;
            }
            continue;
        }
        match c {
            '"' => {
                out.push_str(&ident);
                ident.clear();
                in_str = true;
                out.push(c);
            }
            '(' | '[' | '{' => {
                out.push_str(&ident);
                ident.clear();
                depth += 1;
                out.push(c);
            }
            ')' | ']' | '}' => {
                out.push_str(&ident);
                ident.clear();
                depth -= 1;
                out.push(c);
            }
            ':' if depth == 0 && !ident.trim().is_empty() => {
                out.push_str(&format!("\"{}\"", ident.trim()));
                ident.clear();
                out.push(c);
            }
            c if c.is_alphanumeric() || c == '_' => ident.push(c),
            _ => {
                out.push_str(&ident);
                ident.clear();
                out.push(c);
            }
        }
    }
    out.push_str(&ident);
    out
}

/// All block kinds known to a loader.
#[derive(Default)]
pub struct Registry {
    kinds: BTreeMap<&'static str, KindInfo>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Registers a kind whose constructor takes typed parameters `P`.
    pub fn register<P, B, F>(
        &mut self,
        name: &'static str,
        family: &'static str,
        doc: &'static str,
        example: &'static str,
        build: F,
    ) where
        P: FromParams + 'static,
        B: Block + 'static,
        F: Fn(P, &BuildCtx) -> Result<B, Vec<ParamError>> + Send + Sync + 'static,
    {
        let f = move |p: &ParamMap, ctx: &BuildCtx| -> Result<Box<dyn Block>, Vec<ParamError>> {
            let typed = P::from_params(p)?;
            Ok(Box::new(build(typed, ctx)?))
        };
        self.kinds.insert(
            name,
            KindInfo {
                name,
                family,
                doc,
                example,
                params: P::docs,
                build: Box::new(f),
            },
        );
    }

    /// Looks a kind up.
    pub fn get(&self, name: &str) -> Option<&KindInfo> {
        self.kinds.get(name)
    }

    /// Every kind, sorted by name.
    pub fn kinds(&self) -> impl Iterator<Item = &KindInfo> {
        self.kinds.values()
    }

    /// Every kind name, sorted.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.kinds.keys().copied()
    }
}
