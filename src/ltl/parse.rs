//! The parser of Spot's LTL syntax into a syntax tree with byte spans.
//!
//! Precedence, loosest first: `->` `<->` (right-associative), `|`, `xor`, `&`, then
//! `U` `R` `W` `M` (right-associative), then the prefix operators `F` `G` `X` `WX` `!`.
//! `X[!]` (Spot's strong next) is read as `X`, which is strong next under LTLf.
//! Nesting is limited to [`MAX_DEPTH`] levels, so no input overflows the stack.
//!
//! # Propositions and run-in operators
//!
//! Spot prints a prefix operator run into its operand (`GFa`, `F(a & Fb)`, `XFa`,
//! `F!a`), so a word (a run of ASCII letters, digits and `_`) is read as Spot's
//! scanner reads it where a formula is expected (`spot/parsetl/scantl.ll`; the rule
//! is described in Spot's `tl.pdf`, "atomic propositions"):
//!
//! - A word that starts with `F`, `G` or `X` followed by a letter or `_` is that
//!   operator, and the rest of the word is read again by these rules: `GFXa` is
//!   `G F X a`, `Fa_b` is `F a_b`, `F_a` is `F _a`, `Fb` is `F b`.
//! - `F`, `G` or `X` followed by a digit starts a proposition: `X0`, `F1`, `G2a` are
//!   propositions (not `X false`), and `FX0` is `F X0`.
//! - Any other word is one token: a keyword (`F` `G` `X` `WX` `U` `R` `W` `M` `xor`, and
//!   `true`/`false` in any case) or a proposition. Words that start with a
//!   lowercase letter, `_`, or another capital are never split (`got_wood`,
//!   `Used`, `aUb`); the binary letters `U` `R` `W` `M` are not split off a word,
//!   since Spot prints them with spaces around.
//! - As in Spot, the constant `false` is read at the start of a word that begins
//!   with a capital `F` and `alse` in any case: `False` and `FALSE` are `false`,
//!   `Ffalse` is `F false`, and `Falsey` is `false` followed by `y` (an error).
//! - A double-quoted name is a proposition whatever it looks like: `"Fb"` is the
//!   proposition `Fb`, and `F"Fb"` is `F` of it. The name must be an identifier
//!   that a [`Vocab`](super::Vocab) accepts (no escapes, unlike Spot, whose names
//!   may hold any character). The printer quotes exactly the names that would
//!   otherwise read as something else ([`needs_quotes`]).
//!
//! Where Spot differs and lpopl does not follow: Spot also allows `.` in names, and
//! after an operand (where a proposition cannot stand) splits a binary letter off a
//! word (`a Ub` is `a U b`); lpopl reports an error there. Spot never prints either.

use std::ops::Range;

use super::error::{ErrorKind, LtlError};
use super::vocab::is_valid_name;

/// The greatest height of a formula's syntax tree the parser accepts.
pub const MAX_DEPTH: usize = 1000;

/// The deepest nesting of parentheses the parser accepts (each level recurses).
pub const MAX_PARENS: usize = 128;

/// A binary operator of the syntax.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// `&`
    And,
    /// `|`
    Or,
    /// `xor`
    Xor,
    /// `->`
    Implies,
    /// `<->`
    Iff,
    /// `U`
    Until,
    /// `R`
    Release,
    /// `W`
    WeakUntil,
    /// `M`
    StrongRelease,
}

/// A prefix operator of the syntax.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnOp {
    /// `!`
    Not,
    /// `X` (strong next; `X[!]` is the same)
    Next,
    /// `WX` (weak next)
    WeakNext,
    /// `F`
    Eventually,
    /// `G`
    Always,
}

/// A node of the syntax tree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Ast {
    /// `true` or `1`.
    True,
    /// `false` or `0`.
    False,
    /// A proposition, as written.
    Prop(String),
    /// A prefix operator applied to a formula.
    Unary(UnOp, Box<Spanned>),
    /// A binary operator.
    Binary(BinOp, Box<Spanned>, Box<Spanned>),
}

/// A syntax tree node with the byte range of its text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Spanned {
    /// The node.
    pub ast: Ast,
    /// Its byte range in the input.
    pub span: Range<usize>,
    /// The height of the tree below this node (1 for a leaf).
    pub height: usize,
}

impl Spanned {
    fn new(ast: Ast, span: Range<usize>) -> Spanned {
        let height = match &ast {
            Ast::True | Ast::False | Ast::Prop(_) => 1,
            Ast::Unary(_, a) => 1 + a.height,
            Ast::Binary(_, a, b) => 1 + a.height.max(b.height),
        };
        Spanned { ast, span, height }
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    True,
    False,
    Un(UnOp),
    Bin(BinOp),
    LParen,
    RParen,
}

fn lex(input: &str) -> Result<Vec<(Tok, Range<usize>)>, LtlError> {
    let bytes = input.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        let two = |s: &str| input[i..].starts_with(s);
        let (tok, len) = if c.is_ascii_whitespace() {
            i += 1;
            continue;
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let end = input[i..]
                .find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_'))
                .map_or(input.len(), |n| i + n);
            // Spot's run-in operators: `GFXa` is `G F X a` (see the module doc). One
            // pass over the word, so a word of any length lexes in linear time.
            while let Some(op) = run_in_operator(&input[i..end]) {
                toks.push((Tok::Un(op), i..i + 1));
                i += 1;
            }
            let start = i;
            let (tok, len) = word(&input[i..end]);
            i += len;
            // Spot's strong next `X[!]` is `X`.
            if tok == Tok::Un(UnOp::Next) && input[i..].starts_with("[!]") {
                i += 3;
            }
            toks.push((tok, start..i));
            continue;
        } else if c == b'"' {
            let Some(n) = input[i + 1..].find('"') else {
                return Err(LtlError::new(ErrorKind::UnclosedQuote, input, i..i + 1));
            };
            let name = &input[i + 1..i + 1 + n];
            if !is_valid_name(name) {
                return Err(LtlError::new(
                    ErrorKind::BadName(name.to_string()),
                    input,
                    i..i + n + 2,
                ));
            }
            (Tok::Ident(name.to_string()), n + 2)
        } else if c.is_ascii_digit() {
            let len = input[i..]
                .find(|ch: char| !ch.is_ascii_alphanumeric() && ch != '_')
                .unwrap_or(input.len() - i);
            match &input[i..i + len] {
                "1" => (Tok::True, 1),
                "0" => (Tok::False, 1),
                other => {
                    return Err(LtlError::new(
                        ErrorKind::Unexpected {
                            found: other.to_string(),
                            expected: "a formula (numbers other than 0 and 1 are not formulas)",
                        },
                        input,
                        i..i + len,
                    ))
                }
            }
        } else if two("<->") || two("<=>") {
            (Tok::Bin(BinOp::Iff), 3)
        } else if two("->") || two("=>") {
            (Tok::Bin(BinOp::Implies), 2)
        } else if two("&&") || two("||") {
            let op = if c == b'&' { BinOp::And } else { BinOp::Or };
            (Tok::Bin(op), 2)
        } else {
            let tok = match c {
                b'!' | b'~' => Tok::Un(UnOp::Not),
                b'&' => Tok::Bin(BinOp::And),
                b'|' => Tok::Bin(BinOp::Or),
                b'^' => Tok::Bin(BinOp::Xor),
                b'(' => Tok::LParen,
                b')' => Tok::RParen,
                _ => {
                    let ch = input[i..].chars().next().unwrap_or('?');
                    return Err(LtlError::new(
                        ErrorKind::UnexpectedChar(ch),
                        input,
                        i..i + ch.len_utf8(),
                    ));
                }
            };
            (tok, 1)
        };
        i += len;
        toks.push((tok, start..i));
    }
    Ok(toks)
}

/// The operator that the first letter of `word` (a run of letters, digits and `_`)
/// stands for when it is run into the rest: `F`, `G` or `X` followed by a letter or
/// `_`, unless the word starts with the constant `False` (in any case after the `F`).
fn run_in_operator(word: &str) -> Option<UnOp> {
    let op = match word.as_bytes() {
        [b'F', ..] if starts_with_false(word) => return None,
        [b'F', c, ..] if c.is_ascii_alphabetic() || *c == b'_' => UnOp::Eventually,
        [b'G', c, ..] if c.is_ascii_alphabetic() || *c == b'_' => UnOp::Always,
        [b'X', c, ..] if c.is_ascii_alphabetic() || *c == b'_' => UnOp::Next,
        _ => return None,
    };
    Some(op)
}

fn starts_with_false(word: &str) -> bool {
    word.get(..5)
        .is_some_and(|w| w.eq_ignore_ascii_case("false"))
}

/// The token at the start of `word`, which has no run-in operator left, and its
/// length: the whole word, except for the constant at the start of `False…`.
fn word(word: &str) -> (Tok, usize) {
    if word.starts_with('F') && starts_with_false(word) {
        return (Tok::False, 5);
    }
    let tok = match word {
        "X" => Tok::Un(UnOp::Next),
        "WX" => Tok::Un(UnOp::WeakNext),
        "F" => Tok::Un(UnOp::Eventually),
        "G" => Tok::Un(UnOp::Always),
        "U" => Tok::Bin(BinOp::Until),
        "R" => Tok::Bin(BinOp::Release),
        "W" => Tok::Bin(BinOp::WeakUntil),
        "M" => Tok::Bin(BinOp::StrongRelease),
        "xor" => Tok::Bin(BinOp::Xor),
        w if w.eq_ignore_ascii_case("true") => Tok::True,
        w if w.eq_ignore_ascii_case("false") => Tok::False,
        w => Tok::Ident(w.to_string()),
    };
    (tok, word.len())
}

/// Whether proposition `name` must be double-quoted to be read back as itself: it
/// would otherwise read as something else (`Fb` as `F b`, `TRUE` as `true`).
pub fn needs_quotes(name: &str) -> bool {
    !matches!(lex(name).as_deref(), Ok([(Tok::Ident(n), _)]) if n == name)
}

/// The levels of binary operators, loosest first, and whether each is
/// right-associative.
const LEVELS: &[(&[BinOp], bool)] = &[
    (&[BinOp::Implies, BinOp::Iff], true),
    (&[BinOp::Or], false),
    (&[BinOp::Xor], false),
    (&[BinOp::And], false),
    (
        &[
            BinOp::Until,
            BinOp::Release,
            BinOp::WeakUntil,
            BinOp::StrongRelease,
        ],
        true,
    ),
];

struct Parser<'a> {
    input: &'a str,
    toks: Vec<(Tok, Range<usize>)>,
    pos: usize,
    depth: usize,
}

/// Parses a formula in Spot's syntax.
pub fn parse(input: &str) -> Result<Spanned, LtlError> {
    let toks = lex(input)?;
    let mut p = Parser {
        input,
        toks,
        pos: 0,
        depth: 0,
    };
    let f = p.binary(0)?;
    if let Some((tok, span)) = p.toks.get(p.pos) {
        let expected = if *tok == Tok::RParen {
            "an operator (this parenthesis closes nothing)"
        } else {
            "an operator or the end of the formula"
        };
        return Err(p.err(
            ErrorKind::Unexpected {
                found: input[span.clone()].to_string(),
                expected,
            },
            span.clone(),
        ));
    }
    Ok(f)
}

impl Parser<'_> {
    fn err(&self, kind: ErrorKind, span: Range<usize>) -> LtlError {
        LtlError::new(kind, self.input, span)
    }

    fn peek_bin(&self) -> Option<BinOp> {
        match self.toks.get(self.pos) {
            Some((Tok::Bin(op), _)) => Some(*op),
            _ => None,
        }
    }

    fn binary(&mut self, level: usize) -> Result<Spanned, LtlError> {
        let Some(&(ops, right)) = LEVELS.get(level) else {
            return self.prefix();
        };
        let mut operands = vec![self.binary(level + 1)?];
        let mut operators = Vec::new();
        while let Some(op) = self.peek_bin().filter(|op| ops.contains(op)) {
            self.pos += 1;
            operators.push(op);
            operands.push(self.binary(level + 1)?);
        }
        let input = self.input;
        let join = |op, a: Spanned, b: Spanned| {
            let span = a.span.start..b.span.end;
            let f = Spanned::new(Ast::Binary(op, Box::new(a), Box::new(b)), span.clone());
            if f.height > MAX_DEPTH {
                return Err(LtlError::new(ErrorKind::TooDeep(MAX_DEPTH), input, span));
            }
            Ok(f)
        };
        if right {
            let mut acc = operands.pop().expect("one operand at least");
            while let Some(op) = operators.pop() {
                let a = operands.pop().expect("one operand per operator");
                acc = join(op, a, acc)?;
            }
            Ok(acc)
        } else {
            let mut it = operands.into_iter();
            let mut acc = it.next().expect("one operand at least");
            for (op, b) in operators.into_iter().zip(it) {
                acc = join(op, acc, b)?;
            }
            Ok(acc)
        }
    }

    fn enter(&mut self, span: Range<usize>) -> Result<(), LtlError> {
        self.depth += 1;
        if self.depth > MAX_PARENS {
            return Err(self.err(ErrorKind::TooDeep(MAX_PARENS), span));
        }
        Ok(())
    }

    fn prefix(&mut self) -> Result<Spanned, LtlError> {
        // Prefix operators are collected in a loop, so `!!!!…` needs no recursion.
        let mut ops = Vec::new();
        while let Some((Tok::Un(op), span)) = self.toks.get(self.pos) {
            ops.push((*op, span.start));
            let span = span.clone();
            self.pos += 1;
            if ops.len() > MAX_DEPTH {
                return Err(self.err(ErrorKind::TooDeep(MAX_DEPTH), span));
            }
        }
        let mut f = self.atom()?;
        while let Some((op, start)) = ops.pop() {
            let span = start..f.span.end;
            f = Spanned::new(Ast::Unary(op, Box::new(f)), span.clone());
            if f.height > MAX_DEPTH {
                return Err(self.err(ErrorKind::TooDeep(MAX_DEPTH), span));
            }
        }
        Ok(f)
    }

    fn atom(&mut self) -> Result<Spanned, LtlError> {
        let Some((tok, span)) = self.toks.get(self.pos).cloned() else {
            let end = self.input.len();
            return Err(self.err(ErrorKind::UnexpectedEnd("a formula"), end..end));
        };
        self.pos += 1;
        let ast = match tok {
            Tok::True => Ast::True,
            Tok::False => Ast::False,
            Tok::Ident(name) => Ast::Prop(name),
            Tok::LParen => {
                self.enter(span.clone())?;
                let inner = self.binary(0)?;
                self.depth -= 1;
                match self.toks.get(self.pos) {
                    Some((Tok::RParen, close)) => {
                        let end = close.end;
                        self.pos += 1;
                        return Ok(Spanned {
                            span: span.start..end,
                            ..inner
                        });
                    }
                    Some((_, other)) => {
                        let other = other.clone();
                        return Err(self.err(
                            ErrorKind::Unexpected {
                                found: self.input[other.clone()].to_string(),
                                expected: "`)` or an operator",
                            },
                            other,
                        ));
                    }
                    None => return Err(self.err(ErrorKind::UnclosedParen, span)),
                }
            }
            Tok::RParen | Tok::Bin(_) | Tok::Un(_) => {
                return Err(self.err(
                    ErrorKind::Unexpected {
                        found: self.input[span.clone()].to_string(),
                        expected: "a formula",
                    },
                    span,
                ))
            }
        };
        Ok(Spanned::new(ast, span))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(s: &Spanned) -> String {
        match &s.ast {
            Ast::True => "1".into(),
            Ast::False => "0".into(),
            Ast::Prop(p) => p.clone(),
            Ast::Unary(op, a) => format!("{op:?}({})", shape(a)),
            Ast::Binary(op, a, b) => format!("{op:?}({},{})", shape(a), shape(b)),
        }
    }

    #[test]
    fn precedence_and_associativity() {
        let cases = [
            ("a | b & c", "Or(a,And(b,c))"),
            ("a -> b -> c", "Implies(a,Implies(b,c))"),
            ("a U b U c", "Until(a,Until(b,c))"),
            ("F a & b", "And(Eventually(a),b)"),
            ("!a U b", "Until(Not(a),b)"),
            ("a & b U c", "And(a,Until(b,c))"),
            ("a xor b | c", "Or(Xor(a,b),c)"),
            ("a | b | c", "Or(Or(a,b),c)"),
            ("a && b || ~c", "Or(And(a,b),Not(c))"),
            ("(a | b) & 1", "And(Or(a,b),1)"),
            ("GFa", "Always(Eventually(a))"),
            ("a <-> b => c", "Iff(a,Implies(b,c))"),
        ];
        for (input, want) in cases {
            assert_eq!(shape(&parse(input).unwrap()), want, "{input}");
        }
    }

    #[test]
    fn spans_cover_the_text() {
        let f = parse("F (a & b)").unwrap();
        assert_eq!(f.span, 0..9);
        let Ast::Unary(_, inner) = f.ast else {
            panic!()
        };
        assert_eq!(inner.span, 2..9);
    }

    #[test]
    fn each_error_kind_has_its_span() {
        let cases: &[(&str, Range<usize>, &str)] = &[
            ("a & $", 4..5, "unexpected character"),
            ("a & ", 4..4, "unexpected end"),
            ("(a & b", 0..1, "never closed"),
            ("a b", 2..3, "expected an operator"),
            ("a & )", 4..5, "expected a formula"),
            ("a )", 2..3, "closes nothing"),
            ("a & 42", 4..6, "numbers"),
            ("U a", 0..1, "expected a formula"),
            ("(a c", 3..4, "`)`"),
        ];
        for (input, span, msg) in cases {
            let e = parse(input).unwrap_err();
            assert_eq!(&e.span, span, "{input}");
            assert!(e.to_string().contains(msg), "{input}: {e}");
        }
    }

    #[test]
    fn spot_run_in_forms_parse_as_their_spaced_forms() {
        let cases = [
            ("F(a & Fb)", "F (a & F b)"),
            ("GFa", "G F a"),
            ("XFa", "X F a"),
            ("FXa", "F X a"),
            ("F!a", "F !a"),
            ("X!a", "X !a"),
            ("Fa U b", "F a U b"),
            ("G(a -> Fb)", "G (a -> F b)"),
            ("GFXa", "G F X a"),
            ("FGFGa", "F G F G a"),
            ("Fa_b", "F a_b"),
            ("F_a", "F _a"),
            ("FUa", "F Ua"),
            ("FX0", "F X0"),
            ("XF1", "X F1"),
            ("Ftrue", "F true"),
            ("Ffalse", "F false"),
            ("FFalse", "F false"),
            ("Fa&Gb|Xc", "F a & G b | X c"),
            (
                "F(got_wood & Fused_toolshed)",
                "F (got_wood & F used_toolshed)",
            ),
            ("F\"Fb\"", "F \"Fb\""),
        ];
        for (spot, spaced) in cases {
            let (a, b) = (parse(spot).unwrap(), parse(spaced).unwrap());
            assert_eq!(shape(&a), shape(&b), "{spot} vs {spaced}");
        }
    }

    #[test]
    fn words_that_stay_whole() {
        let cases = [
            // F, G or X followed by a digit starts a proposition.
            ("X0", "X0"),
            ("F1", "F1"),
            ("G2a", "G2a"),
            ("F42", "F42"),
            // Lowercase, `_` and other capitals are never split.
            ("got_wood", "got_wood"),
            ("used_toolshed", "used_toolshed"),
            ("is_night", "is_night"),
            ("fa", "fa"),
            ("xa", "xa"),
            ("_Fa", "_Fa"),
            ("Used", "Used"),
            ("aUb", "aUb"),
            ("aFb", "aFb"),
            // Constants in any case, as in Spot.
            ("TRUE", "1"),
            ("False", "0"),
            ("trueish", "trueish"),
            // Quoted names are propositions, whatever they look like.
            ("\"Fb\"", "Fb"),
            ("\"GFa\"", "GFa"),
            ("\"TRUE\"", "TRUE"),
            ("F\"Fb\"", "Eventually(Fb)"),
            ("\"Fb\"U\"Xc\"", "Until(Fb,Xc)"),
        ];
        for (input, want) in cases {
            assert_eq!(shape(&parse(input).unwrap()), want, "{input}");
        }
    }

    #[test]
    fn run_in_operators_have_one_byte_spans() {
        let f = parse("GFab").unwrap();
        assert_eq!(f.span, 0..4);
        let Ast::Unary(UnOp::Always, inner) = &f.ast else {
            panic!("{f:?}")
        };
        assert_eq!(inner.span, 1..4);
        let Ast::Unary(UnOp::Eventually, prop) = &inner.ast else {
            panic!("{inner:?}")
        };
        assert_eq!((&prop.ast, &prop.span), (&Ast::Prop("ab".into()), &(2..4)));
        let quoted = parse("F\"Fb\"").unwrap();
        let Ast::Unary(_, prop) = &quoted.ast else {
            panic!("{quoted:?}")
        };
        assert_eq!(prop.span, 1..5);
    }

    #[test]
    fn errors_in_spot_forms_point_at_the_right_byte() {
        let cases: &[(&str, Range<usize>, &str)] = &[
            ("Fa & $", 5..6, "unexpected character"),
            ("GFa &", 5..5, "unexpected end"),
            ("F(a & Fb", 1..2, "never closed"),
            ("FU", 1..2, "expected a formula"),
            ("XF)", 2..3, "expected a formula"),
            ("Fa Gb", 3..4, "expected an operator"),
            ("Falsey", 5..6, "expected an operator"),
            ("FX 42", 3..5, "numbers"),
            ("F\"Fb", 1..2, "quote is never closed"),
            ("F\"a b\"", 1..6, "not a valid proposition name"),
            ("a & \"F\"", 4..7, "not a valid proposition name"),
            ("\"\"", 0..2, "not a valid proposition name"),
        ];
        for (input, span, msg) in cases {
            let e = parse(input).unwrap_err();
            assert_eq!(&e.span, span, "{input}: {e}");
            assert!(e.to_string().contains(msg), "{input}: {e}");
        }
    }

    #[test]
    fn names_are_quoted_exactly_when_they_would_not_read_back() {
        for name in ["a", "got_wood", "X0", "F1", "Used", "aUb", "_Fa", "trueish"] {
            assert!(!needs_quotes(name), "{name}");
        }
        for name in [
            "Fb", "GFa", "Xa", "F_", "TRUE", "False", "Falsey", "U", "xor",
        ] {
            assert!(needs_quotes(name), "{name}");
        }
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let deep = "(".repeat(100_000) + "a" + &")".repeat(100_000);
        assert!(matches!(
            parse(&deep).unwrap_err().kind,
            ErrorKind::TooDeep(_)
        ));
        let nots = "!".repeat(100_000) + "a";
        assert!(matches!(
            parse(&nots).unwrap_err().kind,
            ErrorKind::TooDeep(_)
        ));
        let chain = vec!["a"; 100_000].join(" U ");
        assert!(matches!(
            parse(&chain).unwrap_err().kind,
            ErrorKind::TooDeep(_)
        ));
        // Run-in operators count as nesting too, and lex in linear time.
        for run in ["F", "GFX", "X!"] {
            let word = run.repeat(100_000 / run.len()) + "a";
            assert!(
                matches!(parse(&word).unwrap_err().kind, ErrorKind::TooDeep(_)),
                "{run}"
            );
        }
        let quoted = "F".repeat(100_000) + "\"Fb\"";
        assert!(matches!(
            parse(&quoted).unwrap_err().kind,
            ErrorKind::TooDeep(_)
        ));
        assert!(parse(&("GF".repeat(400) + "a")).is_ok());
        let wide = vec!["a"; 500].join(" & ");
        assert!(parse(&wide).is_ok());
    }
}
