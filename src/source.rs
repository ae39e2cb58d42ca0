//! Loading TOML input with positions: every error names the file, line, column and field path.
//!
//! The document is parsed twice: once into a spanned tree that maps each field path
//! (`agents[2].track[3].t`) to its byte range, and once by serde into the typed structs.
//! Semantic validation later reports problems by field path through [`Source::error`].

use std::collections::BTreeMap;
use std::ops::Range;

use serde::de::DeserializeOwned;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

use crate::error::InputError;

/// A parsed TOML file that can turn a field path into a line and column.
#[derive(Debug, Clone)]
pub struct Source {
    file: String,
    line_starts: Vec<usize>,
    spans: BTreeMap<String, Range<usize>>,
}

impl Source {
    /// Parses `text` (read from `file`) into `T`, rejecting NaN and infinite numbers.
    pub fn parse<T: DeserializeOwned>(file: &str, text: &str) -> Result<(T, Source), InputError> {
        crate::bounds::at(file, "", crate::bounds::text_size(text))?;
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        let mut source = Source { file: file.to_string(), line_starts, spans: BTreeMap::new() };
        let root = DeTable::parse(text).map_err(|e| source.toml_error(&e))?;
        let mut non_finite = None;
        walk_table(root.get_ref(), "", &mut source.spans, &mut non_finite);
        if let Some(path) = non_finite {
            return Err(source.error(&path, "expected a finite number, found NaN or infinity"));
        }
        let value: T = toml::from_str(text).map_err(|e| source.toml_error(&e))?;
        Ok((value, source))
    }

    /// Reads and parses a file.
    pub fn load<T: DeserializeOwned>(path: &std::path::Path) -> Result<(T, Source), InputError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?;
        Self::parse(&file, &text)
    }

    /// A source without text positions, for documents built from another format (CommonRoad
    /// XML): errors name the file and the field path only.
    pub fn detached(file: &str) -> Source {
        Source { file: file.to_string(), line_starts: vec![0], spans: BTreeMap::new() }
    }

    /// The file name this source was read from.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// An error at `path`; the position is that of the path or of its nearest parent that exists.
    pub fn error(&self, path: &str, message: impl Into<String>) -> InputError {
        let mut probe = path.to_string();
        let position = loop {
            if let Some(span) = self.spans.get(&probe) {
                break Some(self.line_col(span.start));
            }
            match probe.rfind(['.', '[']) {
                Some(i) => probe.truncate(i),
                None => break None,
            }
        };
        InputError { file: self.file.clone(), position, field: path.to_string(), message: message.into() }
    }

    fn toml_error(&self, e: &toml::de::Error) -> InputError {
        let (position, field) = match e.span() {
            Some(span) => (Some(self.line_col(span.start)), self.path_at(span.start)),
            None => (None, String::new()),
        };
        InputError { file: self.file.clone(), position, field, message: e.message().to_string() }
    }

    /// The deepest field path whose value contains byte offset `at`.
    fn path_at(&self, at: usize) -> String {
        self.spans
            .iter()
            .filter(|(_, s)| s.start <= at && at < s.end.max(s.start + 1))
            .min_by_key(|(p, s)| (s.end - s.start, std::cmp::Reverse(p.len())))
            .map(|(p, _)| p.clone())
            .unwrap_or_default()
    }

    fn line_col(&self, offset: usize) -> (usize, usize) {
        let line = self.line_starts.partition_point(|&s| s <= offset);
        (line, offset - self.line_starts[line - 1] + 1)
    }
}

fn walk_table(
    table: &DeTable<'_>,
    prefix: &str,
    spans: &mut BTreeMap<String, Range<usize>>,
    non_finite: &mut Option<String>,
) {
    for (key, value) in table {
        let path = if prefix.is_empty() { key.get_ref().to_string() } else { format!("{prefix}.{}", key.get_ref()) };
        // A key's own span is where a user looks for it; keep the key position, extended over
        // the value so that errors inside the value resolve to the deepest path.
        let span = key.span().start.min(value.span().start)..value.span().end.max(key.span().end);
        spans.insert(path.clone(), span);
        walk_value(value, &path, spans, non_finite);
    }
}

fn walk_value(
    value: &Spanned<DeValue<'_>>,
    path: &str,
    spans: &mut BTreeMap<String, Range<usize>>,
    non_finite: &mut Option<String>,
) {
    match value.get_ref() {
        DeValue::Table(t) => walk_table(t, path, spans, non_finite),
        DeValue::Array(items) => {
            for (i, item) in items.into_iter().enumerate() {
                let p = format!("{path}[{i}]");
                spans.insert(p.clone(), item.span());
                walk_value(item, &p, spans, non_finite);
            }
        }
        DeValue::Float(f) => {
            let s = f.as_str().to_ascii_lowercase();
            if (s.contains("nan") || s.contains("inf")) && non_finite.is_none() {
                *non_finite = Some(path.to_string());
            }
        }
        _ => {}
    }
}
