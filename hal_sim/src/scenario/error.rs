//! A bad scenario as one line, `FILE: FIELD: what is wrong`, and the naming of TOML and serde
//! errors by the field they are about.
//!
//! Where it sits: under [`super`], at the very edge: every failure of parsing or checking a
//! scenario becomes one [`ScenarioError`]. A syntax error is named by its line and column; an
//! error about the scenario's shape (a missing or unknown key, a value of the wrong type) by
//! the dotted path of the key or value its span points into.

use std::fmt;

use toml::de::{DeTable, DeValue};

/// A bad scenario: which file, which field, and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
    /// The scenario file (or `<built-in>`, `<command line>`), as given.
    pub file: String,
    /// Dotted path of the field, e.g. `robot.radius` or `world.rect[1].length`; empty when the
    /// whole file is at fault (unreadable), or `line L, column C` for a TOML syntax error.
    pub field: String,
    /// What is wrong, one line.
    pub message: String,
}

impl ScenarioError {
    pub(super) fn new(file: &str, field: impl Into<String>, message: impl fmt::Display) -> Self {
        // One line, always: fold whatever a lower layer said, and show the control characters
        // a hostile file brought in (a NUL, an escape sequence) as escapes.
        let message = message.to_string().split_whitespace().collect::<Vec<_>>().join(" ");
        let message = crate::map::printable(&message);
        let field = crate::map::printable(&field.into());
        Self { file: file.to_owned(), field, message }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: {}: {}", self.file, self.field, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Turns a TOML or serde error into one line naming the field it is about.
pub(super) fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> ScenarioError {
    let message = plain_types(e.message().trim());
    let Some(span) = e.span() else {
        return ScenarioError::new(file, "", message);
    };
    // Does the text still parse as TOML? Then the error is about the scenario's shape, and the
    // span points into a key or value we can name.
    match DeTable::parse(text) {
        Ok(doc) => {
            // An empty span (a field missing from the top level) points at no key.
            let path = if span.is_empty() {
                String::new()
            } else {
                path_at(doc.get_ref(), &span, String::new())
            };
            // Messages name missing/unknown fields themselves; put them in the path.
            if let Some(name) = between_backticks(&message, "missing field `") {
                let field = join(&path, name);
                return ScenarioError::new(file, field, "missing (required)");
            }
            if let Some(name) = between_backticks(&message, "unknown field `") {
                let parent = path.rsplit_once('.').map_or("", |(p, _)| p);
                let field = if path.is_empty() { name.to_owned() } else { path.clone() };
                let expected = message.split_once(", ").map_or("", |(_, rest)| rest);
                let place = if parent.is_empty() {
                    "the top level".to_owned()
                } else {
                    format!("[{parent}]")
                };
                return ScenarioError::new(
                    file,
                    field,
                    format_args!("unknown key in {place} ({expected})"),
                );
            }
            let field = if path.is_empty() { line_col(text, span.start) } else { path };
            ScenarioError::new(file, field, message)
        }
        Err(_) => ScenarioError::new(file, line_col(text, span.start), message),
    }
}

/// serde's type names in plain words (`f64` → a number, `struct RawSonar` → a table).
fn plain_types(message: &str) -> String {
    let mut out = message
        .replace("expected f64", "expected a number")
        .replace("expected u32", "expected a whole number ≥ 0")
        .replace("expected u64", "expected a whole number ≥ 0")
        .replace("expected a sequence", "expected an array");
    while let Some(at) = out.find("struct Raw") {
        let ident = at + "struct ".len();
        let len =
            out[ident..].find(|c: char| !c.is_ascii_alphanumeric()).unwrap_or(out.len() - ident);
        out.replace_range(at..ident + len, "a table");
    }
    out
}

fn between_backticks<'m>(message: &'m str, prefix: &str) -> Option<&'m str> {
    let rest = message.strip_prefix(prefix)?;
    rest.split('`').next()
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() { name.to_owned() } else { format!("{path}.{name}") }
}

fn line_col(text: &str, offset: usize) -> String {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {col}")
}

/// Dotted path of the deepest key or value of `table` whose span holds `span`.
fn path_at(table: &DeTable<'_>, span: &std::ops::Range<usize>, prefix: String) -> String {
    let holds = |s: std::ops::Range<usize>| s.start <= span.start && span.end <= s.end;
    for (key, value) in table.iter() {
        let here = join(&prefix, key.get_ref());
        if holds(key.span()) {
            return here;
        }
        if let Some(deeper) = path_in_value(value.get_ref(), span, &here) {
            return deeper;
        }
        if holds(value.span()) {
            return here;
        }
    }
    prefix
}

fn path_in_value(value: &DeValue<'_>, span: &std::ops::Range<usize>, here: &str) -> Option<String> {
    let holds = |s: std::ops::Range<usize>| s.start <= span.start && span.end <= s.end;
    match value {
        DeValue::Table(t) => {
            let deeper = path_at(t, span, here.to_owned());
            (deeper != here).then_some(deeper)
        }
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let at = format!("{here}[{i}]");
                if let Some(deeper) = path_in_value(item.get_ref(), span, &at) {
                    return Some(deeper);
                }
                if holds(item.span()) {
                    return Some(at);
                }
            }
            None
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("a\nbc", 3), "line 2, column 2");
        assert_eq!(line_col("", 0), "line 1, column 1");
    }
}
