//! Errors that reach the user. Input errors (exit code 2) always name the file, the place in it
//! and the field; everything else is an internal or I/O failure (exit code 1).

use std::fmt;

/// A problem with user input: a scenario, a config or a prediction file.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file the problem is in.
    pub file: String,
    /// 1-based line and column of the offending value, when known.
    pub position: Option<(usize, usize)>,
    /// Dotted path of the field, e.g. `agents[2].track[3].t`.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
}

impl InputError {
    /// An error that names a file and field but no position (e.g. a JSON file or a missing file).
    pub fn new(file: impl Into<String>, field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { file: file.into(), position: None, field: field.into(), message: message.into() }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some((line, col)) = self.position {
            write!(f, ":{line}:{col}")?;
        }
        if self.field.starts_with('<') {
            write!(f, ": element {}", self.field)?;
        } else if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        // One line: fold any newline the underlying parser put in.
        let msg = self.message.split_whitespace().collect::<Vec<_>>().join(" ");
        write!(f, ": {msg}")
    }
}

impl std::error::Error for InputError {}
