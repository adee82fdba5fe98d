//! Wire ends as written in a diagram: `block.port`, `block.port[i]`, `block.port[a..b]`.

/// A wire end: `block.port`, optionally with an element selection `[i]` or `[a..b]` (sources only).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    /// Full block id.
    pub block: String,
    /// Port name.
    pub port: String,
    /// Selected element range `start..end`, if any.
    pub sel: Option<(usize, usize)>,
}

impl Endpoint {
    /// Parses `block.port`, `block.port[i]` or `block.port[a..b]`.
    pub fn parse(s: &str) -> Result<Endpoint, String> {
        let (base, sel) = match s.find('[') {
            Some(i) => {
                let inner = s[i..]
                    .strip_prefix('[')
                    .and_then(|r| r.strip_suffix(']'))
                    .ok_or_else(|| {
                        format!("`{s}`: an element selection is written `[i]` or `[a..b]`")
                    })?;
                let sel = if let Some((a, b)) = inner.split_once("..") {
                    if b.trim().is_empty() || a.trim().is_empty() {
                        return Err(format!(
                            "`{s}`: the range needs a start and an end, e.g. `[0..2]` (end exclusive)"
                        ));
                    }
                    let a: usize = a
                        .trim()
                        .parse()
                        .map_err(|_| format!("`{s}`: bad start index `{a}`"))?;
                    let b: usize = b
                        .trim()
                        .parse()
                        .map_err(|_| format!("`{s}`: bad end index `{b}`"))?;
                    if b <= a {
                        return Err(format!(
                            "`{s}`: the range `{a}..{b}` is empty (the end is exclusive)"
                        ));
                    }
                    (a, b)
                } else {
                    let a: usize = inner
                        .trim()
                        .parse()
                        .map_err(|_| format!("`{s}`: bad index `{inner}`"))?;
                    (a, a + 1)
                };
                (&s[..i], Some(sel))
            }
            None => (s, None),
        };
        let (block, port) = base
            .rsplit_once('.')
            .ok_or_else(|| format!("`{s}` is not of the form `block.port`"))?;
        if block.is_empty() || port.is_empty() {
            return Err(format!("`{s}` is not of the form `block.port`"));
        }
        Ok(Endpoint {
            block: block.to_string(),
            port: port.to_string(),
            sel,
        })
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.block, self.port)?;
        match self.sel {
            Some((a, b)) if b == a + 1 => write!(f, "[{a}]"),
            Some((a, b)) => write!(f, "[{a}..{b}]"),
            None => Ok(()),
        }
    }
}
