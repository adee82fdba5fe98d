//! Tunable parameters of a running plan: what its blocks let change between ticks ([`Block::tunables`]), named
//! `block.param` (a part's block `part/block.param`), read and set at a tick boundary. Every change goes through
//! the same checks, whoever asks (a `--changes` file, Python, the live view): the name, the length, finite
//! values, then the block's own check; a refused change leaves the block as it was.
//!
//! [`Block::tunables`]: crate::Block::tunables

use crate::plan::Plan;

/// One tunable parameter and its current value.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// `block.param`.
    pub name: String,
    /// Its value, flattened (a matrix row after row).
    pub value: Vec<f64>,
}

/// Why a change was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum TuneError {
    /// No tunable parameter of that name.
    Unknown {
        /// The name asked for.
        name: String,
        /// The closest tunable name, if one is close.
        suggestion: Option<String>,
        /// The tunable parameters of the block named, or of the whole plan when no block has that name.
        known: Vec<String>,
    },
    /// The value has the wrong number of elements.
    Length {
        /// `block.param`.
        name: String,
        /// Elements given.
        got: usize,
        /// Elements the parameter has.
        want: usize,
    },
    /// An element is NaN or infinite.
    NonFinite {
        /// `block.param`.
        name: String,
        /// Which element.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// An element is outside the diagram's `tunable:` bounds.
    OutOfBounds {
        /// `block.param`.
        name: String,
        /// Which element.
        index: usize,
        /// Its value.
        value: f64,
        /// The bounds of that element.
        min: f64,
        /// The bounds of that element.
        max: f64,
    },
    /// The block refused the value (e.g. a lower limit above the upper one).
    Refused {
        /// `block.param`.
        name: String,
        /// The block's reason.
        reason: String,
    },
}

impl std::fmt::Display for TuneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TuneError::Unknown {
                name,
                suggestion,
                known,
            } => {
                write!(f, "`{name}` is not a tunable parameter")?;
                if let Some(s) = suggestion {
                    write!(f, "; did you mean `{s}`?")?;
                }
                if known.is_empty() {
                    write!(f, " (the diagram has no tunable parameter)")
                } else {
                    write!(f, " (tunable: {})", known.join(", "))
                }
            }
            TuneError::Length { name, got, want } => write!(
                f,
                "`{name}` has {want} element{} but {got} were given",
                if *want == 1 { "" } else { "s" }
            ),
            TuneError::NonFinite { name, index, value } => {
                write!(f, "`{name}` element {index} is {value}: give finite values")
            }
            TuneError::OutOfBounds {
                name,
                index,
                value,
                min,
                max,
            } => write!(
                f,
                "`{name}` element {index} is {value}, outside the diagram's bounds [{min}, {max}]"
            ),
            TuneError::Refused { name, reason } => write!(f, "`{name}`: {reason}"),
        }
    }
}

impl std::error::Error for TuneError {}

impl Plan {
    /// Every tunable parameter with its current value, in block order.
    pub fn tunables(&self) -> Vec<Param> {
        self.tunable_values()
            .into_iter()
            .map(|(name, value)| Param { name, value })
            .collect()
    }

    /// The current value of tunable parameter `name` (`block.param`).
    pub fn tunable(&self, name: &str) -> Result<Vec<f64>, TuneError> {
        match self.tunable_value(name) {
            Some((_, value)) => Ok(value),
            None => Err(self.unknown(name)),
        }
    }

    /// Checks a change of `name` to `value` without applying it: the name, the length, finite values.
    pub fn check_tune(&self, name: &str, value: &[f64]) -> Result<(), TuneError> {
        let want = self.tunable(name)?.len();
        if value.len() != want {
            return Err(TuneError::Length {
                name: name.into(),
                got: value.len(),
                want,
            });
        }
        if let Some(index) = value.iter().position(|v| !v.is_finite()) {
            return Err(TuneError::NonFinite {
                name: name.into(),
                index,
                value: value[index],
            });
        }
        if let Some(b) = self.bounds.iter().find(|b| b.name == name) {
            if let Some(index) =
                (0..value.len()).find(|&i| !(b.min[i]..=b.max[i]).contains(&value[i]))
            {
                return Err(TuneError::OutOfBounds {
                    name: name.into(),
                    index,
                    value: value[index],
                    min: b.min[index],
                    max: b.max[index],
                });
            }
        }
        Ok(())
    }

    /// Sets tunable parameter `name` to `value` before the next output phase, after [`Plan::check_tune`] and
    /// the block's own check; a refused value leaves the block unchanged.
    pub fn tune(&mut self, name: &str, value: &[f64]) -> Result<(), TuneError> {
        self.check_tune(name, value)?;
        let (b, _) = self.tunable_value(name).ok_or_else(|| self.unknown(name))?;
        let local = name.rsplit_once('.').map_or(name, |(_, l)| l);
        self.blocks[b]
            .tune(local, value)
            .map_err(|reason| TuneError::Refused {
                name: name.into(),
                reason,
            })
    }

    /// Why `name` names no tunable parameter: the closest name, and the block's own tunable parameters when the
    /// block exists (else every one of the plan).
    fn unknown(&self, name: &str) -> TuneError {
        let all: Vec<String> = self.tunable_values().into_iter().map(|(n, _)| n).collect();
        let block = name.rsplit_once('.').map(|(id, _)| format!("{id}."));
        let own: Vec<String> = match &block {
            Some(prefix) if self.ids.iter().any(|i| format!("{i}.") == *prefix) => all
                .iter()
                .filter(|n| n.starts_with(prefix))
                .cloned()
                .collect(),
            _ => all.clone(),
        };
        TuneError::Unknown {
            name: name.into(),
            suggestion: crate::suggest::closest(name, all.iter().map(String::as_str))
                .map(str::to_string),
            known: own,
        }
    }
}
