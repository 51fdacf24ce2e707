//! The parser of Spot's LTL syntax into a syntax tree with byte spans.
//!
//! Precedence, loosest first: `->` `<->` (right-associative), `|`, `xor`, `&`, then
//! `U` `R` `W` `M` (right-associative), then the prefix operators `F` `G` `X` `!`.
//! Nesting is limited to [`MAX_DEPTH`] levels, so no input overflows the stack.

use std::ops::Range;

use super::error::{ErrorKind, LtlError};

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
    /// `X`
    Next,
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
            let len = input[i..]
                .find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_'))
                .unwrap_or(input.len() - i);
            let word = &input[i..i + len];
            let tok = match word {
                "true" => Tok::True,
                "false" => Tok::False,
                "X" => Tok::Un(UnOp::Next),
                "F" => Tok::Un(UnOp::Eventually),
                "G" => Tok::Un(UnOp::Always),
                "U" => Tok::Bin(BinOp::Until),
                "R" => Tok::Bin(BinOp::Release),
                "W" => Tok::Bin(BinOp::WeakUntil),
                "M" => Tok::Bin(BinOp::StrongRelease),
                "xor" => Tok::Bin(BinOp::Xor),
                _ => Tok::Ident(word.to_string()),
            };
            (tok, len)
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
            ("GFa", "GFa"),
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
        let wide = vec!["a"; 500].join(" & ");
        assert!(parse(&wide).is_ok());
    }
}
