//! The HOA format (v1, <https://adl.github.io/hoaf/>) for [`Ldba`]: written with
//! transition-based Büchi acceptance and explicit labels, and read back.
//!
//! The reader takes what Spot (`ltl2tgba -B`, `autfilt`), Owl and Rabinizer
//! write for a Büchi automaton: explicit labels on transitions (Boolean formulas
//! over proposition numbers with `t`, `f`, `!`, `&`, `|` and parentheses),
//! acceptance `Inf(0)` (or `t`), marks on transitions or on states. It refuses,
//! with the line and what is wrong: alternation, implicit or state labels,
//! aliases, other acceptance conditions, propositions outside a known vocabulary,
//! and automata that are not limit-deterministic.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use thiserror::Error;

use super::{Ldba, LdbaEdge, LdbaState, MAX_LDBA_PROPS};
use crate::ltl::vocab::Vocab;

/// An error in an HOA file: its line (from 1) and what is wrong.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("line {line}: {message}")]
pub struct HoaError {
    /// The line of the file, from 1.
    pub line: usize,
    /// What is wrong there.
    pub message: String,
}

impl Ldba {
    /// The automaton in the HOA format (v1): transition-based Büchi acceptance
    /// (`Acceptance: 1 Inf(0)`), one transition per state, successor and
    /// acceptance, labelled with the letters that take it.
    pub fn to_hoa(&self, name: &str) -> String {
        let mut out = String::new();
        let quoted: Vec<String> = self.props.iter().map(|p| quote(p)).collect();
        let _ = writeln!(out, "HOA: v1");
        let _ = writeln!(out, "name: {}", quote(name));
        let _ = writeln!(out, "tool: \"lpopl\"");
        let _ = writeln!(out, "States: {}", self.states.len());
        for q in &self.initial {
            let _ = writeln!(out, "Start: {q}");
        }
        let _ = writeln!(out, "AP: {} {}", self.props.len(), quoted.join(" "));
        let _ = writeln!(out, "acc-name: Buchi");
        let _ = writeln!(out, "Acceptance: 1 Inf(0)");
        let _ = writeln!(out, "properties: trans-labels explicit-labels trans-acc");
        let _ = writeln!(out, "--BODY--");
        for (q, s) in self.states.iter().enumerate() {
            let _ = writeln!(out, "State: {q} {}", quote(&s.name));
            // The letters of each (successor, acceptance), in order.
            let mut groups: BTreeMap<LdbaEdge, Vec<usize>> = BTreeMap::new();
            for (l, es) in self.delta[q].iter().enumerate() {
                for &e in es {
                    groups.entry(e).or_default().push(l);
                }
            }
            for (e, letters) in groups {
                let acc = if e.accepting { " {0}" } else { "" };
                let _ = writeln!(out, "[{}] {}{acc}", self.label_text(&letters), e.to);
            }
        }
        let _ = writeln!(out, "--END--");
        out
    }

    /// A label that holds exactly on `letters` (sorted): `t`, or a disjunction of
    /// cubes, each grown greedily from a letter not yet covered by dropping the
    /// propositions it does not need.
    fn label_text(&self, letters: &[usize]) -> String {
        let k = self.props.len();
        if letters.len() == self.num_letters() {
            return "t".to_string();
        }
        let inside = |l: usize| letters.binary_search(&l).is_ok();
        let mut covered = vec![false; letters.len()];
        let mut cubes = Vec::new();
        for (i, &l) in letters.iter().enumerate() {
            if covered[i] {
                continue;
            }
            // `free`: the propositions the cube leaves open.
            let mut free = 0usize;
            for bit in 0..k {
                let wider = free | 1 << bit;
                if cube_letters(l, wider).all(inside) {
                    free = wider;
                }
            }
            for m in cube_letters(l, free) {
                if let Ok(j) = letters.binary_search(&m) {
                    covered[j] = true;
                }
            }
            let lits: Vec<String> = (0..k)
                .filter(|b| free >> b & 1 == 0)
                .map(|b| {
                    if l >> b & 1 == 1 {
                        b.to_string()
                    } else {
                        format!("!{b}")
                    }
                })
                .collect();
            cubes.push(lits.join("&"));
        }
        cubes.join(" | ")
    }

    /// Reads an automaton in the HOA format (v1) with Büchi acceptance; with
    /// `known`, its propositions must be names of that vocabulary. The automaton
    /// must be limit-deterministic ([`Ldba::check_limit_deterministic`]).
    pub fn from_hoa(text: &str, known: Option<&Vocab>) -> Result<Ldba, HoaError> {
        let head = text.trim_start();
        if !(head.starts_with("HOA:") || head.starts_with("/*")) {
            return Err(HoaError {
                line: 1 + text[..text.len() - head.len()].matches('\n').count(),
                message: "not an HOA file: it must start with `HOA: v1`".into(),
            });
        }
        let toks = tokenize(text)?;
        let mut r = Reader {
            toks,
            pos: 0,
            end_line: text.lines().count().max(1),
        };
        let header = r.header(known)?;
        r.body(header)
    }

    /// The `name:` of an HOA file's header, if it has one (and its header reads).
    pub fn hoa_name(text: &str) -> Option<String> {
        let toks = tokenize(text).ok()?;
        let body = toks.iter().position(|(t, _)| *t == Tok::Body)?;
        toks[..body].windows(2).find_map(|w| match w {
            [(Tok::Header(h), _), (Tok::Str(s), _)] if h == "name" => Some(s.clone()),
            _ => None,
        })
    }
}

/// The letters that agree with `l` outside the bits of `free`.
fn cube_letters(l: usize, free: usize) -> impl Iterator<Item = usize> {
    let base = l & !free;
    // Every subset of `free`, counted down from `free` itself.
    let mut sub = Some(free);
    std::iter::from_fn(move || {
        let s = sub?;
        sub = (s != 0).then(|| (s - 1) & free);
        Some(base | s)
    })
}

/// `s` as an HOA string.
fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    /// `name:`
    Header(String),
    Str(String),
    Int(usize),
    Ident(String),
    /// `@name`
    Alias,
    Punct(char),
    Body,
    End,
    Abort,
}

/// The tokens of `text`, each with its line.
fn tokenize(text: &str) -> Result<Vec<(Tok, usize)>, HoaError> {
    let mut toks = Vec::new();
    let mut chars = text.char_indices().peekable();
    let mut line = 1;
    let err = |line, message: String| Err(HoaError { line, message });
    while let Some(&(i, c)) = chars.peek() {
        if c == '\n' {
            line += 1;
            chars.next();
        } else if c.is_whitespace() {
            chars.next();
        } else if c == '/' && text[i..].starts_with("/*") {
            match text[i + 2..].find("*/") {
                Some(j) => {
                    line += text[i..i + 2 + j].matches('\n').count();
                    let stop = i + 4 + j;
                    while chars.peek().is_some_and(|&(k, _)| k < stop) {
                        chars.next();
                    }
                }
                None => return err(line, "a comment `/*` is never closed".into()),
            }
        } else if c == '"' {
            chars.next();
            let mut s = String::new();
            let start = line;
            loop {
                match chars.next() {
                    None => return err(start, "a string is never closed".into()),
                    Some((_, '\\')) => match chars.next() {
                        Some((_, c)) => s.push(c),
                        None => return err(start, "a string is never closed".into()),
                    },
                    Some((_, '"')) => break,
                    Some((_, c)) => {
                        if c == '\n' {
                            line += 1;
                        }
                        s.push(c)
                    }
                }
            }
            toks.push((Tok::Str(s), start));
        } else if c.is_ascii_digit() {
            let mut n = 0usize;
            while let Some(&(_, d)) = chars.peek() {
                let Some(v) = d.to_digit(10) else { break };
                n = n.saturating_mul(10).saturating_add(v as usize);
                chars.next();
            }
            toks.push((Tok::Int(n), line));
        } else if c.is_alphabetic() || c == '_' || c == '-' || c == '@' {
            let mut w = String::new();
            while let Some(&(_, d)) = chars.peek() {
                if d.is_alphanumeric() || d == '_' || d == '-' || d == '@' {
                    w.push(d);
                    chars.next();
                } else {
                    break;
                }
            }
            let tok = match w.as_str() {
                "--BODY--" => Tok::Body,
                "--END--" => Tok::End,
                "--ABORT--" => Tok::Abort,
                _ if w.starts_with('@') => Tok::Alias,
                _ if chars.peek().is_some_and(|&(_, d)| d == ':') => {
                    chars.next();
                    Tok::Header(w)
                }
                _ => Tok::Ident(w),
            };
            toks.push((tok, line));
        } else if "[]{}()!&|".contains(c) {
            toks.push((Tok::Punct(c), line));
            chars.next();
        } else {
            return err(line, format!("unexpected character `{c}`"));
        }
    }
    Ok(toks)
}

/// What the header says.
struct Header {
    states: Option<usize>,
    start: Vec<(usize, usize)>,
    props: Vec<String>,
    /// Every transition is accepting (`Acceptance: 0 t`).
    all_accepting: bool,
    body_line: usize,
}

/// A label: a Boolean formula over proposition numbers.
enum Expr {
    Const(bool),
    Prop(usize),
    Not(Box<Expr>),
    And(Box<Expr>, Box<Expr>),
    Or(Box<Expr>, Box<Expr>),
}

impl Expr {
    fn eval(&self, letter: usize) -> bool {
        match self {
            Expr::Const(b) => *b,
            Expr::Prop(i) => letter >> i & 1 == 1,
            Expr::Not(a) => !a.eval(letter),
            Expr::And(a, b) => a.eval(letter) && b.eval(letter),
            Expr::Or(a, b) => a.eval(letter) || b.eval(letter),
        }
    }
}

struct Reader {
    toks: Vec<(Tok, usize)>,
    pos: usize,
    end_line: usize,
}

impl Reader {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos).map(|(t, _)| t)
    }

    fn line(&self) -> usize {
        self.toks.get(self.pos).map_or(self.end_line, |&(_, l)| l)
    }

    fn fail<T>(&self, line: usize, message: impl Into<String>) -> Result<T, HoaError> {
        Err(HoaError {
            line,
            message: message.into(),
        })
    }

    fn next(&mut self) -> Option<Tok> {
        let t = self.toks.get(self.pos).map(|(t, _)| t.clone());
        self.pos += 1;
        t
    }

    fn int(&mut self, what: &str) -> Result<usize, HoaError> {
        let line = self.line();
        match self.next() {
            Some(Tok::Int(n)) => Ok(n),
            _ => self.fail(line, format!("expected {what} (a number)")),
        }
    }

    /// Skips the arguments of a header item, up to the next item or `--BODY--`.
    fn skip_args(&mut self) {
        while !matches!(self.peek(), None | Some(Tok::Header(_) | Tok::Body)) {
            self.pos += 1;
        }
    }

    fn header(&mut self, known: Option<&Vocab>) -> Result<Header, HoaError> {
        let mut h = Header {
            states: None,
            start: Vec::new(),
            props: Vec::new(),
            all_accepting: false,
            body_line: 1,
        };
        let mut version = false;
        let mut acceptance = false;
        loop {
            let line = self.line();
            match self.next() {
                Some(Tok::Body) => {
                    h.body_line = line;
                    break;
                }
                Some(Tok::Header(name)) => match name.as_str() {
                    "HOA" => {
                        match self.next() {
                            Some(Tok::Ident(v)) if v == "v1" => {}
                            _ => return self.fail(line, "this reader knows HOA v1 only"),
                        }
                        version = true;
                    }
                    "States" => h.states = Some(self.int("the number of states")?),
                    "Start" => {
                        h.start.push((self.int("an initial state")?, line));
                        if self.peek() == Some(&Tok::Punct('&')) {
                            return self.fail(
                                line,
                                "a conjunction of initial states is alternation, \
                                 which an LDBA does not have",
                            );
                        }
                    }
                    "AP" => h.props = self.props(line, known)?,
                    "Acceptance" => {
                        h.all_accepting = self.acceptance(line)?;
                        acceptance = true;
                    }
                    "Alias" => {
                        return self.fail(line, "aliases (`Alias: @name`) are not supported")
                    }
                    _ => self.skip_args(),
                },
                Some(t) => return self.fail(line, format!("unexpected {t:?} in the header")),
                None => return self.fail(line, "the file ends before `--BODY--`"),
            }
        }
        if !version {
            return self.fail(1, "not an HOA file: it must start with `HOA: v1`");
        }
        if !acceptance {
            return self.fail(h.body_line, "the header has no `Acceptance:`");
        }
        if h.start.is_empty() {
            return self.fail(h.body_line, "the header has no `Start:` (initial state)");
        }
        Ok(h)
    }

    /// `AP: n "p0" "p1" …`, checked against `known`.
    fn props(&mut self, line: usize, known: Option<&Vocab>) -> Result<Vec<String>, HoaError> {
        let n = self.int("the number of propositions")?;
        if n > MAX_LDBA_PROPS {
            return self.fail(
                line,
                format!("{n} propositions: too many (at most {MAX_LDBA_PROPS})"),
            );
        }
        let mut props = Vec::with_capacity(n);
        for _ in 0..n {
            let l = self.line();
            let p = match self.next() {
                Some(Tok::Str(s)) => s,
                _ => return self.fail(l, format!("`AP:` announces {n} propositions")),
            };
            if let Some(v) = known {
                if v.lookup(&p).is_none() {
                    let names: Vec<&str> = v.props().map(|q| v.name(q)).collect();
                    return self.fail(
                        l,
                        format!(
                            "unknown proposition `{p}` (the known ones: {})",
                            names.join(", ")
                        ),
                    );
                }
            }
            if props.contains(&p) {
                return self.fail(l, format!("proposition `{p}` is listed twice"));
            }
            props.push(p);
        }
        if matches!(self.peek(), Some(Tok::Str(_))) {
            return self.fail(
                line,
                format!("`AP:` announces {n} propositions but lists more"),
            );
        }
        Ok(props)
    }

    /// `Acceptance: 1 Inf(0)` (false) or `Acceptance: 0 t` (true: all accepting).
    fn acceptance(&mut self, line: usize) -> Result<bool, HoaError> {
        let start = self.pos;
        self.skip_args();
        let words: Vec<String> = self.toks[start..self.pos]
            .iter()
            .map(|(t, _)| match t {
                Tok::Int(n) => n.to_string(),
                Tok::Ident(s) => s.clone(),
                Tok::Punct(c) => c.to_string(),
                t => format!("{t:?}"),
            })
            .collect();
        match words.concat().as_str() {
            "1Inf(0)" => Ok(false),
            "0t" => Ok(true),
            _ => self.fail(
                line,
                format!(
                    "acceptance `{}` is not Büchi (`1 Inf(0)`): lpopl reads Büchi automata \
                     (`autfilt -B` turns others into one)",
                    words.join(" ")
                ),
            ),
        }
    }

    /// `{0}` or `{}` or nothing: whether the mark 0 is there.
    fn marks(&mut self) -> Result<bool, HoaError> {
        if self.peek() != Some(&Tok::Punct('{')) {
            return Ok(false);
        }
        self.pos += 1;
        let mut marked = false;
        loop {
            let line = self.line();
            match self.next() {
                Some(Tok::Punct('}')) => return Ok(marked),
                Some(Tok::Int(0)) => marked = true,
                _ => return self.fail(line, "expected acceptance marks `{0}`"),
            }
        }
    }

    fn label(&mut self, k: usize) -> Result<Expr, HoaError> {
        let mut a = self.conj(k)?;
        while self.peek() == Some(&Tok::Punct('|')) {
            self.pos += 1;
            a = Expr::Or(Box::new(a), Box::new(self.conj(k)?));
        }
        Ok(a)
    }

    fn conj(&mut self, k: usize) -> Result<Expr, HoaError> {
        let mut a = self.atom(k)?;
        while self.peek() == Some(&Tok::Punct('&')) {
            self.pos += 1;
            a = Expr::And(Box::new(a), Box::new(self.atom(k)?));
        }
        Ok(a)
    }

    fn atom(&mut self, k: usize) -> Result<Expr, HoaError> {
        let line = self.line();
        match self.next() {
            Some(Tok::Punct('!')) => Ok(Expr::Not(Box::new(self.atom(k)?))),
            Some(Tok::Punct('(')) => {
                let a = self.label(k)?;
                match self.next() {
                    Some(Tok::Punct(')')) => Ok(a),
                    _ => self.fail(line, "a `(` in a label is never closed"),
                }
            }
            Some(Tok::Ident(w)) if w == "t" => Ok(Expr::Const(true)),
            Some(Tok::Ident(w)) if w == "f" => Ok(Expr::Const(false)),
            Some(Tok::Int(i)) if i < k => Ok(Expr::Prop(i)),
            Some(Tok::Int(i)) => self.fail(
                line,
                format!("proposition {i} in a label, but `AP:` lists {k}"),
            ),
            Some(Tok::Alias) => self.fail(line, "aliases (`@name`) are not supported"),
            _ => self.fail(line, "expected a label (`t`, `f`, a number, `!`, `(`)"),
        }
    }

    fn body(&mut self, h: Header) -> Result<Ldba, HoaError> {
        let mut b = Body {
            delta: Vec::new(),
            names: Vec::new(),
            lines: Vec::new(),
            letters: 1usize << h.props.len(),
            bound: h.states,
            body_line: h.body_line,
        };
        for &(q, line) in &h.start {
            b.add(q, line)?;
        }
        let mut current: Option<(usize, bool)> = None;
        loop {
            let line = self.line();
            match self.next() {
                Some(Tok::End) => break,
                Some(Tok::Abort) => {
                    return self.fail(line, "the automaton was aborted (`--ABORT--`)")
                }
                Some(Tok::Header(w)) if w == "State" => {
                    let (q, marked) = self.state(&mut b, line)?;
                    current = Some((q, marked || h.all_accepting));
                }
                Some(Tok::Punct('[')) => {
                    let Some(from) = current else {
                        return self.fail(line, "a transition before any `State:`");
                    };
                    self.transition(&mut b, from, h.props.len(), line)?;
                }
                Some(Tok::Int(_)) => {
                    return self.fail(
                        line,
                        "implicit labels are not supported (write the labels: `[0&!1] 2`)",
                    )
                }
                Some(t) => return self.fail(line, format!("unexpected {t:?} in the body")),
                None => return self.fail(line, "the file ends before `--END--`"),
            }
        }
        let n = h.states.unwrap_or(b.delta.len()).max(1);
        b.add(n - 1, h.body_line)?;
        let mut initial: Vec<usize> = h.start.iter().map(|&(q, _)| q).collect();
        initial.sort_unstable();
        initial.dedup();
        let ldba = Ldba {
            props: h.props,
            states: b
                .names
                .into_iter()
                .enumerate()
                .map(|(q, s)| LdbaState {
                    name: s.unwrap_or_else(|| q.to_string()),
                    accepting_part: false,
                })
                .collect(),
            initial,
            delta: b.delta,
        };
        self.finish(ldba, &b.lines)
    }

    /// `State: q ["name"] [{0}]`, after `State:`: the state and whether it is marked.
    fn state(&mut self, b: &mut Body, line: usize) -> Result<(usize, bool), HoaError> {
        if self.peek() == Some(&Tok::Punct('[')) {
            return self.fail(
                line,
                "state labels are not supported (label the transitions)",
            );
        }
        let q = self.int("a state number")?;
        b.add(q, line)?;
        if let Some(Tok::Str(s)) = self.peek() {
            b.names[q] = Some(s.clone());
            self.pos += 1;
        }
        b.lines[q] = line;
        Ok((q, self.marks()?))
    }

    /// `[label] to [{0}]`, after `[`: the transitions of `from` (a state, and whether
    /// it is marked) on the letters of the label.
    fn transition(
        &mut self,
        b: &mut Body,
        (from, marked): (usize, bool),
        k: usize,
        line: usize,
    ) -> Result<(), HoaError> {
        let label = self.label(k)?;
        if self.next() != Some(Tok::Punct(']')) {
            return self.fail(line, "a label `[` is never closed");
        }
        let to = self.int("the state a transition leads to")?;
        if self.peek() == Some(&Tok::Punct('&')) {
            return self.fail(
                line,
                "a conjunction of successors is alternation, which an LDBA does not have",
            );
        }
        b.add(to, line)?;
        let accepting = self.marks()? || marked;
        let e = LdbaEdge { to, accepting };
        for l in (0..b.letters).filter(|&l| label.eval(l)) {
            let es = &mut b.delta[from][l];
            if !es.contains(&e) {
                es.push(e);
                es.sort_unstable();
            }
        }
        Ok(())
    }

    /// `ldba`, once checked to be limit-deterministic (`lines[q]`: the line of
    /// state `q`), with its accepting part marked.
    fn finish(&self, mut ldba: Ldba, lines: &[usize]) -> Result<Ldba, HoaError> {
        if let Err((q, l)) = ldba.check_limit_deterministic() {
            let to: Vec<String> = ldba.delta[q][l].iter().map(|e| e.to.to_string()).collect();
            return self.fail(
                lines[q],
                format!(
                    "the automaton is not limit-deterministic: state {q} is reachable from \
                     an accepting cycle but has {} transitions on the letter {{{}}} (to states \
                     {})",
                    to.len(),
                    ldba.letter_names(l),
                    to.join(", ")
                ),
            );
        }
        ldba.mark_accepting_part();
        Ok(ldba)
    }
}

/// The states of an automaton as its body is read.
struct Body {
    delta: Vec<Vec<Vec<LdbaEdge>>>,
    names: Vec<Option<String>>,
    /// The line of each state's `State:` (of `--BODY--` until it is met).
    lines: Vec<usize>,
    letters: usize,
    /// `States:`, if the header says.
    bound: Option<usize>,
    body_line: usize,
}

impl Body {
    /// Makes room for state `q`, met at `line`, checking it against `States:`.
    fn add(&mut self, q: usize, line: usize) -> Result<(), HoaError> {
        if let Some(n) = self.bound.filter(|&n| q >= n) {
            return Err(HoaError {
                line,
                message: format!("state {q}, but `States:` says {n}"),
            });
        }
        while self.delta.len() <= q {
            self.delta.push(vec![Vec::new(); self.letters]);
            self.names.push(None);
            self.lines.push(self.body_line);
        }
        Ok(())
    }
}
