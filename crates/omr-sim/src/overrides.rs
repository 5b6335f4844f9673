//! Changing one thing: TOML tables merged into others, and `key=value` overrides.
//!
//! Two users: a scenario's `[robot]` given as `preset = "walker"` plus the fields that
//! differ ([`crate::Robot::with_fields`] merges them into the preset's table), and the
//! command line's `--set robot.ground.rolling_coulomb=0` ([`Override`], applied by
//! [`crate::Scenario::from_toml_with`] to the scenario's table before it is parsed, so every
//! check of a scenario file applies to the overridden one too).
//!
//! The rule for both is [`merge`]: tables merge key by key; any other value, arrays
//! included, replaces what was there. A tagged table (a `kind` or `type` key, such as
//! `wheels = { kind = "omni", ... }` or `reference = { type = "circle", ... }`) whose tag
//! changes is replaced whole, since the old variant's fields mean nothing to the new one.

use toml::{Table, Value};

/// The keys that name a variant of a tagged table.
const TAGS: [&str; 2] = ["kind", "type"];

/// Merges `over` into `base`: a table into a table key by key (recursively), anything
/// else replacing. A table whose tag (`kind` or `type`) differs from `base`'s replaces it whole.
pub fn merge(base: &mut Table, over: Table) {
    for (key, v) in over {
        match (base.get_mut(&key), v) {
            (Some(Value::Table(b)), Value::Table(o)) if !retagged(b, &o) => merge(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

fn retagged(base: &Table, over: &Table) -> bool {
    TAGS.iter().any(|t| matches!((base.get(*t), over.get(*t)), (Some(a), Some(b)) if a != b))
}

/// Why an override was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OverrideError {
    /// Not of the form `key=value`, or the key is not dotted names.
    #[error("`{text}` is not an override: {reason} (expected key=value, e.g. robot.ground.mu=0.3)")]
    Syntax {
        /// The text given.
        text: String,
        /// What is wrong.
        reason: String,
    },
    /// The key goes through a value that is not a table.
    #[error("cannot set `{key}`: `{at}` is {what}, not a table")]
    NotATable {
        /// The key given.
        key: String,
        /// The part of the key that is not a table.
        at: String,
        /// What it is (`a number`, `an array`, ...).
        what: String,
    },
}

/// One `key=value` override: a dotted key into a scenario's table (`controller.kd`,
/// `robot.ground.rolling_coulomb`) and a TOML value (`0`, `[300, 300, 150]`, `"ice"`,
/// `{ type = "circle", radius = 2.0 }`; a bare word such as `youbot` is taken as a string).
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// The dotted key.
    pub key: String,
    /// The value.
    pub value: Value,
}

impl Override {
    /// Parses `key=value`.
    pub fn parse(text: &str) -> Result<Self, OverrideError> {
        let bad = |reason: &str| OverrideError::Syntax { text: text.to_owned(), reason: reason.to_owned() };
        let (key, value) = text.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(bad("the key is empty"));
        }
        let name_ok = |p: &str| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !key.split('.').all(name_ok) {
            return Err(bad("the key must be names (letters, digits, `_`, `-`) joined by `.`"));
        }
        let value = value.trim();
        if value.is_empty() {
            return Err(bad("the value is empty"));
        }
        let value = match toml::from_str::<Table>(&format!("v = {value}")) {
            Ok(mut t) => t.remove("v").ok_or_else(|| bad("the value is not TOML"))?,
            Err(_) if name_ok(value) => Value::String(value.to_owned()),
            Err(e) => return Err(bad(&format!("the value is not TOML ({})", e.message().trim_end()))),
        };
        Ok(Self { key: key.to_owned(), value })
    }

    /// Writes the value at the key, creating the tables on the way. A string on the way
    /// (a robot preset's name) becomes `{ preset = "<name>" }`, so that
    /// `robot.ground.mu=0.3` changes one field of the preset. A table value merges into a
    /// table that is there ([`merge`]).
    pub fn apply(&self, root: &mut Table) -> Result<(), OverrideError> {
        let parts: Vec<&str> = self.key.split('.').collect();
        let Some((leaf, path)) = parts.split_last() else {
            return Ok(());
        };
        let mut t = root;
        for (i, part) in path.iter().enumerate() {
            let slot = t.entry(part.to_string()).or_insert_with(|| Value::Table(Table::new()));
            if let Value::String(name) = slot {
                let mut preset = Table::new();
                preset.insert("preset".into(), Value::String(std::mem::take(name)));
                *slot = Value::Table(preset);
            }
            t = match slot {
                Value::Table(next) => next,
                other => {
                    return Err(OverrideError::NotATable {
                        key: self.key.clone(),
                        at: parts[..=i].join("."),
                        what: describe(other).to_owned(),
                    });
                }
            };
        }
        match (t.get_mut(*leaf), &self.value) {
            (Some(Value::Table(b)), Value::Table(o)) if !retagged(b, o) => merge(b, o.clone()),
            _ => {
                t.insert(leaf.to_string(), self.value.clone());
            }
        }
        Ok(())
    }
}

fn describe(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) | Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// The closest of `candidates` to `word` by edit distance, if it is close (a typo).
pub fn closest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (edit_distance(word, c), c))
        .filter(|&(d, c)| d <= 2.max(c.len() / 4) && d < c.len())
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// Levenshtein distance over chars.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
