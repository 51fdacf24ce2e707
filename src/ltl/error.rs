//! Errors in a formula's text, with the input and the byte span of the problem.

use std::fmt;
use std::ops::Range;

use thiserror::Error;

/// What is wrong with a formula.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// A character that starts no token.
    UnexpectedChar(char),
    /// A token where another was expected (`expected` says what).
    Unexpected {
        /// The token found, as written.
        found: String,
        /// What the parser expected there.
        expected: &'static str,
    },
    /// The input ended where more was expected.
    UnexpectedEnd(&'static str),
    /// An opening parenthesis without its closing one.
    UnclosedParen,
    /// An opening double quote without its closing one.
    UnclosedQuote,
    /// A double-quoted proposition whose name is not an identifier, or is a keyword.
    BadName(String),
    /// Nesting beyond the parser's depth limit.
    TooDeep(usize),
    /// A proposition that the vocabulary does not know.
    UnknownProp {
        /// The proposition as written.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A subformula outside the co-safe fragment.
    NotCoSafe {
        /// The offending subformula, as written in the input.
        subformula: String,
        /// Why it is not co-safe.
        reason: &'static str,
    },
    /// More distinct propositions than a label can hold.
    TooManyProps,
    /// An LTLf formula that no finite trace satisfies.
    Unsatisfiable,
}

/// An error in a formula, pointing into its text.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub struct LtlError {
    /// What is wrong.
    pub kind: ErrorKind,
    /// The whole input.
    pub input: String,
    /// The byte range of the problem in `input`.
    pub span: Range<usize>,
}

impl LtlError {
    pub(crate) fn new(kind: ErrorKind, input: &str, span: Range<usize>) -> LtlError {
        LtlError {
            kind,
            input: input.to_string(),
            span,
        }
    }

    /// The one-line message, without the caret display.
    pub fn message(&self) -> String {
        match &self.kind {
            ErrorKind::UnexpectedChar(c) => format!("unexpected character {c:?}"),
            ErrorKind::Unexpected { found, expected } => {
                format!("expected {expected}, found `{found}`")
            }
            ErrorKind::UnexpectedEnd(expected) => {
                format!("unexpected end of formula: expected {expected}")
            }
            ErrorKind::UnclosedParen => "this parenthesis is never closed".to_string(),
            ErrorKind::UnclosedQuote => "this quote is never closed".to_string(),
            ErrorKind::BadName(name) => format!(
                "`{name}` is not a valid proposition name (letters, digits and `_`, \
                 not starting with a digit, and not a keyword)"
            ),
            ErrorKind::TooDeep(n) => format!("formula nests deeper than {n} levels"),
            ErrorKind::UnknownProp { name, known } => {
                format!("unknown proposition `{name}` (known: {known})")
            }
            ErrorKind::NotCoSafe { subformula, reason } => {
                format!("formula is not co-safe: `{subformula}` {reason}")
            }
            ErrorKind::Unsatisfiable => {
                "formula is unsatisfiable: no finite trace satisfies it".to_string()
            }
            ErrorKind::TooManyProps => "more than 64 distinct propositions".to_string(),
        }
    }
}

impl fmt::Display for LtlError {
    /// The message, then the input with carets under the span.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.message())?;
        // Point into the line that holds the span (inputs are usually one line).
        let start = self.span.start.min(self.input.len());
        let line_start = self.input[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = self.input[start..]
            .find('\n')
            .map_or(self.input.len(), |i| start + i);
        let line = &self.input[line_start..line_end];
        let col = self.input[line_start..start].chars().count();
        let end = self.span.end.clamp(start, line_end);
        let width = self.input[start..end].chars().count().max(1);
        writeln!(f, "  {line}")?;
        write!(f, "  {}{}", " ".repeat(col), "^".repeat(width))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn caret_sits_under_the_span() {
        let e = LtlError::new(ErrorKind::UnexpectedChar('$'), "a & $b", 4..5);
        assert_eq!(e.to_string(), "unexpected character '$'\n  a & $b\n      ^");
    }
}
