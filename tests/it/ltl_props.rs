//! Property tests of the LTL core against an independent lasso-word semantics.

use lpopl::ltl::{
    parse_formula, Alphabet, Automaton, ErrorKind, FormulaId, Label, LtlError, Names, Node, Store,
    Vocab,
};
use proptest::prelude::*;

/// A co-safe formula, generated independently of the store.
#[derive(Clone, Debug)]
enum G {
    True,
    False,
    P(u8),
    NotP(u8),
    And(Box<G>, Box<G>),
    Or(Box<G>, Box<G>),
    Next(Box<G>),
    Until(Box<G>, Box<G>),
    Eventually(Box<G>),
}

const NPROPS: u8 = 3;

/// The propositions' names: `Fp1` must be written quoted (bare, it reads as `F p1`),
/// `X2` need not be (an operator letter followed by a digit starts a name).
const NAMES: [&str; NPROPS as usize] = ["p0", "Fp1", "X2"];

fn formula() -> impl Strategy<Value = G> {
    let leaf = prop_oneof![
        1 => Just(G::True),
        1 => Just(G::False),
        4 => (0..NPROPS).prop_map(G::P),
        2 => (0..NPROPS).prop_map(G::NotP),
    ];
    leaf.prop_recursive(5, 24, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| G::And(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| G::Or(Box::new(a), Box::new(b))),
            inner.clone().prop_map(|a| G::Next(Box::new(a))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| G::Until(Box::new(a), Box::new(b))),
            inner.prop_map(|a| G::Eventually(Box::new(a))),
        ]
    })
}

fn text(g: &G) -> String {
    let name = |p: &u8| match NAMES[*p as usize] {
        "Fp1" => r#""Fp1""#.to_string(),
        n => n.to_string(),
    };
    match g {
        G::True => "true".into(),
        G::False => "false".into(),
        G::P(p) => name(p),
        G::NotP(p) => format!("!{}", name(p)),
        G::And(a, b) => format!("({} & {})", text(a), text(b)),
        G::Or(a, b) => format!("({} | {})", text(a), text(b)),
        G::Next(a) => format!("X {}", text(a)),
        G::Until(a, b) => format!("({} U {})", text(a), text(b)),
        G::Eventually(a) => format!("F {}", text(a)),
    }
}

/// The store formula back as a `G`, so both are judged by one evaluator.
fn from_store(s: &Store, f: FormulaId) -> G {
    let fold = |xs: &[FormulaId], and: bool| {
        let mut it = xs.iter().map(|&x| from_store(s, x));
        let first = it.next().unwrap();
        it.fold(first, |acc, x| {
            if and {
                G::And(Box::new(acc), Box::new(x))
            } else {
                G::Or(Box::new(acc), Box::new(x))
            }
        })
    };
    match s.node(f) {
        Node::True => G::True,
        Node::False => G::False,
        Node::Prop(p) => G::P(p.0),
        Node::NotProp(p) => G::NotP(p.0),
        Node::And(xs) => fold(xs, true),
        Node::Or(xs) => fold(xs, false),
        Node::Next(a) => G::Next(Box::new(from_store(s, *a))),
        Node::Until(a, b) => G::Until(Box::new(from_store(s, *a)), Box::new(from_store(s, *b))),
        Node::WeakNext(_) | Node::Release(..) => unreachable!("a co-safe store has no WX or R"),
    }
}

/// Truth of `g` at every position of the lasso word `word` whose loop starts at
/// `loop_start` (the successor of the last position is `loop_start`).
fn eval(g: &G, word: &[Label], loop_start: usize) -> Vec<bool> {
    let n = word.len();
    let succ = |i: usize| if i + 1 < n { i + 1 } else { loop_start };
    let has = |i: usize, p: u8| word[i].0 >> p & 1 == 1;
    match g {
        G::True => vec![true; n],
        G::False => vec![false; n],
        G::P(p) => (0..n).map(|i| has(i, *p)).collect(),
        G::NotP(p) => (0..n).map(|i| !has(i, *p)).collect(),
        G::And(a, b) | G::Or(a, b) => {
            let (x, y) = (eval(a, word, loop_start), eval(b, word, loop_start));
            let and = matches!(g, G::And(..));
            (0..n)
                .map(|i| if and { x[i] && y[i] } else { x[i] || y[i] })
                .collect()
        }
        G::Next(a) => {
            let x = eval(a, word, loop_start);
            (0..n).map(|i| x[succ(i)]).collect()
        }
        G::Until(_, _) | G::Eventually(_) => {
            let (x, y) = match g {
                G::Until(a, b) => (eval(a, word, loop_start), eval(b, word, loop_start)),
                G::Eventually(b) => (vec![true; n], eval(b, word, loop_start)),
                _ => unreachable!(),
            };
            // Least fixpoint of v = y | (x & X v).
            let mut v = vec![false; n];
            loop {
                let next: Vec<bool> = (0..n).map(|i| y[i] || (x[i] && v[succ(i)])).collect();
                if next == v {
                    return v;
                }
                v = next;
            }
        }
    }
}

fn vocab() -> Vocab {
    Vocab::from_pairs(NAMES.iter().map(|&n| (n, None))).unwrap()
}

fn labels(max: usize) -> impl Strategy<Value = Vec<Label>> {
    prop::collection::vec((0u64..1 << NPROPS).prop_map(Label), 0..max)
}

/// The formula of `text` in a shared store, or its error.
fn infer(text: &str, vocab: &mut Vocab, store: &mut Store) -> Result<FormulaId, LtlError> {
    parse_formula(text, &mut Names::Infer(vocab), store)
}

/// Formulas as Spot prints them, with an operator letter run into its operand, mean
/// what their spaced forms mean; the non-co-safe ones fail the same way.
#[test]
fn spot_printed_forms_mean_their_spaced_forms() {
    let cases = [
        ("F(a & Fb)", "F (a & F b)"),
        ("GFa", "G F a"),
        ("XFa", "X F a"),
        ("FXa", "F X a"),
        ("F!a", "F !a"),
        ("X!a", "X !a"),
        ("Fa U b", "(F a) U b"),
        ("G(a -> Fb)", "G (a -> F b)"),
        ("F(a & XFb)", "F (a & X F b)"),
        ("!a U (b & XXc)", "!a U (b & X X c)"),
        ("FGa", "F G a"),
        ("a & F!Xb", "a & F !X b"),
        (r#"F"Fb""#, r#"F "Fb""#),
        ("Fa M b", "F a M b"),
        ("FX0", "F X0"),
    ];
    let mut vocab = Vocab::new();
    let mut store = Store::new();
    for (spot, spaced) in cases {
        let a = infer(spot, &mut vocab, &mut store);
        let b = infer(spaced, &mut vocab, &mut store);
        match (a, b) {
            (Ok(x), Ok(y)) => assert_eq!(x, y, "{spot} vs {spaced}"),
            (Err(x), Err(y)) => match (&x.kind, &y.kind) {
                (
                    ErrorKind::NotCoSafe { reason: r, .. },
                    ErrorKind::NotCoSafe { reason: s, .. },
                ) => assert_eq!(r, s, "{spot}: {x}\nvs {spaced}: {y}"),
                _ => panic!("{spot}: {x}\nvs {spaced}: {y}"),
            },
            (a, b) => panic!("{spot}: {a:?}\nvs {spaced}: {b:?}"),
        }
    }
    // `F"Fb"` is F of a proposition named Fb, and it prints back quoted.
    let f = infer(r#"F"Fb""#, &mut vocab, &mut store).unwrap();
    assert_eq!(store.display(f, &vocab).to_string(), r#"F "Fb""#);
    assert!(vocab.lookup("Fb").is_some());
    // The error of `GFa` points at all of it.
    let e = infer("F a & GFa", &mut vocab, &mut store).unwrap_err();
    assert_eq!(e.span, 6..9, "{e}");
    assert!(e.to_string().contains("`GFa` uses G"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// sat(φ, u·v^ω) = sat(prog_u(φ), v^ω): progression agrees with the lasso semantics.
    #[test]
    fn progression_agrees_with_lasso_semantics(
        g in formula(), u in labels(6), v in labels(4).prop_filter("loop", |v| !v.is_empty())
    ) {
        let vocab = vocab();
        let mut store = Store::new();
        let f = parse_formula(&text(&g), &mut Names::Known(&vocab), &mut store).unwrap();
        let word: Vec<Label> = u.iter().chain(&v).copied().collect();
        let direct = eval(&g, &word, u.len())[0];
        // The store's simplified formula means the same as the generated one.
        prop_assert_eq!(eval(&from_store(&store, f), &word, u.len())[0], direct);
        let (p, consumed) = store.progress_trace(f, &u);
        let rest: Vec<Label> = word[consumed..].to_vec();
        let after = eval(&from_store(&store, p), &rest, u.len() - consumed)[0];
        prop_assert_eq!(after, direct, "prog = {}", store.display(p, &vocab));
        if p == Store::TRUE { prop_assert!(direct); }
        if p == Store::FALSE { prop_assert!(!direct); }
    }

    /// parse(print(f)) == f.
    #[test]
    fn parse_of_print_is_identity(g in formula()) {
        let vocab = vocab();
        let mut store = Store::new();
        let f = parse_formula(&text(&g), &mut Names::Known(&vocab), &mut store).unwrap();
        let printed = store.display(f, &vocab).to_string();
        let again = parse_formula(&printed, &mut Names::Known(&vocab), &mut store).unwrap();
        prop_assert_eq!(again, f, "{}", printed);
    }

    /// A proposition of any valid name prints so that it reads back as itself: the
    /// printer quotes names like `Fb` that would read as `F b`.
    #[test]
    fn every_valid_name_reads_back_from_its_printed_form(
        name in "[A-Za-z_][A-Za-z0-9_]{0,5}"
    ) {
        let Ok(vocab) = Vocab::from_pairs([(name.as_str(), None), ("b", None)]) else {
            return Ok(()); // a keyword, or the other name
        };
        let mut store = Store::new();
        let texts = [r#""{}""#, r#"F ("{}" & F b)"#, r#"!"{}" U b"#, r#"X "{}""#];
        for t in texts {
            let text = t.replace("{}", &name);
            let f = parse_formula(&text, &mut Names::Known(&vocab), &mut store).unwrap();
            let printed = store.display(f, &vocab).to_string();
            let again = parse_formula(&printed, &mut Names::Known(&vocab), &mut store);
            prop_assert_eq!(again, Ok(f), "{} printed as {}", text, printed);
        }
    }

    /// The minimised automaton reaches true/false exactly when progression does, and
    /// every progressed formula maps to the automaton's current state.
    #[test]
    fn automaton_accepts_what_progression_accepts(
        gs in prop::collection::vec(formula(), 1..4), trace in labels(10), pick in 0usize..3
    ) {
        let vocab = vocab();
        let mut store = Store::new();
        let fs: Vec<FormulaId> = gs
            .iter()
            .map(|g| parse_formula(&text(g), &mut Names::Known(&vocab), &mut store).unwrap())
            .collect();
        let a = Automaton::build(&mut store, &vocab, &fs, &Alphabet::AllLabels).unwrap();
        let i = pick % fs.len();
        let (mut f, mut q) = (fs[i], a.tasks()[i]);
        for &l in &trace {
            prop_assert_eq!(a.state_of(f), Some(q));
            prop_assert_eq!(q == Automaton::TRUE, f == Store::TRUE);
            prop_assert_eq!(q == Automaton::FALSE, f == Store::FALSE);
            if Automaton::is_terminal(q) { break; }
            f = store.progress(f, l);
            q = a.step(q, l).unwrap();
        }
        prop_assert!(a.num_subtasks() <= a.unmerged);
    }

    /// The parser returns an error, never panics, on arbitrary text.
    #[test]
    fn parser_never_panics_on_arbitrary_strings(s in "\\PC{0,40}") {
        let mut vocab = Vocab::new();
        let mut store = Store::new();
        match parse_formula(&s, &mut Names::Infer(&mut vocab), &mut store) {
            // An error points into the text and says something.
            Err(e) => {
                prop_assert!(e.span.start <= e.span.end && e.span.end <= s.len(), "{e:?}");
                prop_assert!(!e.to_string().is_empty());
            }
            // A formula that reads prints to text that reads back as itself.
            Ok(f) => {
                let printed = store.display(f, &vocab).to_string();
                let again = parse_formula(&printed, &mut Names::Known(&vocab), &mut store);
                prop_assert_eq!(again, Ok(f), "{} printed as {}", s, printed);
            }
        }
    }

    /// ... nor on strings made of the syntax's own tokens.
    #[test]
    fn parser_never_panics_on_token_soup(
        toks in prop::collection::vec(
            prop::sample::select(vec!["a", "b", "!", "&", "|", "->", "<->", "xor", "X", "F", "G", "U", "R", "W", "M", "(", ")", "true", "0", " ",
                "Fa", "GF", "X0", "False", "\"", "\"Fb\""]),
            0..30)
    ) {
        let s: String = toks.concat();
        let mut vocab = Vocab::new();
        let mut store = Store::new();
        if let Err(e) = parse_formula(&s, &mut Names::Infer(&mut vocab), &mut store) {
            prop_assert!(e.span.end <= s.len());
            let _ = e.to_string();
        }
    }
}
