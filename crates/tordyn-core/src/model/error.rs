//! Errors in a model file, with the place they were found.

use std::fmt;
use std::ops::Range;

/// What kind of problem a model file has: one variant per class of error, so that callers and
/// tests can tell them apart without parsing messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelErrorKind {
    /// TOML syntax error.
    Syntax,
    /// A key the schema does not know.
    UnknownKey,
    /// A value of the wrong type.
    WrongType,
    /// A required key or name is missing.
    Missing,
    /// Two items of the same kind share a name.
    Duplicate,
    /// A reference to a station, material, element or characteristic that does not exist.
    UnknownReference,
    /// The stations do not form one connected serial chain.
    Topology,
    /// A number outside its allowed range (non-positive length, inertia, modulus, ...).
    OutOfRange,
    /// Inconsistent geometry, e.g. inner diameter >= outer diameter.
    Geometry,
    /// A table whose abscissa is not strictly increasing.
    Unsorted,
    /// A characteristic that is not monotone where physics requires it.
    NonMonotone,
    /// Mutually exclusive or incomplete alternatives (e.g. both diameters and J_E).
    Conflict,
}

/// An error in a model file: where (byte span, resolved to line and column), what was found and
/// what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError {
    /// Class of the error.
    pub kind: ModelErrorKind,
    /// File name as given by the caller (for messages only).
    pub file: String,
    /// 1-based line of the offending item.
    pub line: usize,
    /// 1-based column of the offending item.
    pub column: usize,
    /// What is wrong, including what was found.
    pub message: String,
    /// What would be accepted.
    pub allowed: Option<String>,
}

impl ModelError {
    pub(crate) fn at(
        kind: ModelErrorKind,
        file: &str,
        source: &str,
        span: Range<usize>,
        message: impl Into<String>,
        allowed: Option<String>,
    ) -> Self {
        let (line, column) = line_column(source, span.start);
        ModelError {
            kind,
            file: file.to_string(),
            line,
            column,
            message: message.into(),
            allowed,
        }
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = source[line_start..offset].chars().count() + 1;
    (line, column)
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.message
        )?;
        if let Some(allowed) = &self.allowed {
            write!(f, "; allowed: {allowed}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ModelError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        let s = "a = 1\nbb = 2\n";
        assert_eq!(line_column(s, 0), (1, 1));
        assert_eq!(line_column(s, 6), (2, 1));
        assert_eq!(line_column(s, 9), (2, 4));
    }
}
