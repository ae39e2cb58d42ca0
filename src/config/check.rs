//! Range checks for config sections: each check names the one field it tests, so an error can
//! never blame a neighbour.

use crate::error::InputError;
use crate::source::Source;

/// Checks the fields of one section (`prefix`, e.g. `plan`) against a source for positions.
pub struct Check<'a> {
    src: &'a Source,
    prefix: &'a str,
}

type Res = Result<(), InputError>;

impl<'a> Check<'a> {
    pub fn new(src: &'a Source, prefix: &'a str) -> Check<'a> {
        Check { src, prefix }
    }

    /// The same source, another section.
    pub fn section(&self, prefix: &'a str) -> Check<'a> {
        Check { src: self.src, prefix }
    }

    /// The full dotted path of `field`.
    pub fn path(&self, field: &str) -> String {
        if self.prefix.is_empty() {
            field.to_string()
        } else {
            format!("{}.{field}", self.prefix)
        }
    }

    /// An error at `field` of this section.
    pub fn error(&self, field: &str, message: impl Into<String>) -> InputError {
        self.src.error(&self.path(field), message)
    }

    pub fn positive(&self, field: &str, v: f64) -> Res {
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.error(field, format!("expected a positive number, found {v}")))
        }
    }

    pub fn non_negative(&self, field: &str, v: f64) -> Res {
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.error(field, format!("expected a number >= 0, found {v}")))
        }
    }

    /// `lo <= v <= hi`; `what` says what the bounds mean (e.g. "a physically sensible speed").
    pub fn within(&self, field: &str, v: f64, lo: f64, hi: f64, what: &str) -> Res {
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(self.error(field, format!("expected {what} in [{lo}, {hi}], found {v}")))
        }
    }

    /// An integer count in `lo..=hi`.
    pub fn count(&self, field: &str, v: usize, lo: usize, hi: usize) -> Res {
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(self.error(field, format!("expected a count in [{lo}, {hi}], found {v}")))
        }
    }

    /// A relation between fields that does not hold, blamed on `field`.
    pub fn require(&self, ok: bool, field: &str, message: &str) -> Res {
        if ok {
            Ok(())
        } else {
            Err(self.error(field, message))
        }
    }
}
