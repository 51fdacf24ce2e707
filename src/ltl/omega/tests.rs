use super::*;
use crate::ltl::{parse, parse_formula, Label, Names, Semantics, Store, Vocab};

/// A seeded generator (SplitMix64), so that every run sees the same formulas.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

const NAMES: [&str; 4] = ["a", "b", "c", "d"];

/// A random formula of depth at most `depth` over `NAMES`, in the text syntax,
/// using every operator.
fn formula(rng: &mut Rng, depth: usize) -> String {
    if depth <= 1 || rng.below(6) == 0 {
        return match rng.below(12) {
            0 => "true".into(),
            1 => "false".into(),
            k => NAMES[k % 4].into(),
        };
    }
    let d = depth - 1;
    match rng.below(16) {
        0 => format!("!({})", formula(rng, d)),
        1 => format!("X ({})", formula(rng, d)),
        2 | 3 => format!("F ({})", formula(rng, d)),
        4 | 5 => format!("G ({})", formula(rng, d)),
        k => {
            let op = ["U", "R", "W", "M", "&", "|", "->", "<->", "xor", "U"][k - 6];
            format!("({}) {op} ({})", formula(rng, d), formula(rng, d))
        }
    }
}

fn label(rng: &mut Rng) -> Label {
    Label(rng.next() & 0b1111)
}

/// The vocabulary `a, b, c, d`: propositions 0 to 3, so that a label is the same
/// set whatever formula is read.
fn vocab() -> Vocab {
    Vocab::from_pairs(NAMES.iter().map(|&n| (n, None))).unwrap()
}

/// The letter of `ldba` for `label` (a label over `vocab`).
fn letter(ldba: &Ldba, vocab: &Vocab, label: Label) -> usize {
    ldba.props()
        .iter()
        .enumerate()
        .filter(|(_, p)| label.contains(vocab.lookup(p).unwrap()))
        .fold(0, |l, (i, _)| l | 1 << i)
}

fn build(text: &str) -> Result<(Ldba, Vocab), LdbaError> {
    let vocab = vocab();
    let mut store = Store::with_semantics(Semantics::Ltl);
    let f = parse_formula(text, &mut Names::Known(&vocab), &mut store).unwrap();
    Ldba::build(&mut store, &vocab, f).map(|a| (a, vocab))
}

/// Whether `ldba` accepts the lasso, and what the direct semantics says.
fn both(text: &str, ldba: &Ldba, vocab: &Vocab, lasso: &Lasso) -> (bool, bool) {
    let ast = parse(text).unwrap();
    let direct = lasso_satisfies(&ast, vocab, lasso);
    let to = |ls: &[Label]| {
        ls.iter()
            .map(|&l| letter(ldba, vocab, l))
            .collect::<Vec<_>>()
    };
    (
        ldba.accepts_lasso(&to(lasso.prefix()), &to(lasso.cycle())),
        direct,
    )
}

/// `formulas` random formulas (depth at most 5, up to 4 propositions) against 20
/// random lasso words each: the automaton accepts exactly the lassos that satisfy
/// the formula. Returns (formulas built, lassos compared, lassos accepted,
/// largest automaton).
fn cross_check(formulas: usize, seed: u64) -> (usize, usize, usize, usize) {
    let mut rng = Rng(seed);
    let (mut built, mut compared, mut accepted, mut largest) = (0, 0, 0, 0);
    for _ in 0..formulas {
        let text = formula(&mut rng, 5);
        let (ldba, vocab) = build(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
        ldba.check_limit_deterministic()
            .unwrap_or_else(|q| panic!("{text}: not limit-deterministic at {q:?}"));
        built += 1;
        largest = largest.max(ldba.states().len());
        for _ in 0..20 {
            let prefix = (0..rng.below(4)).map(|_| label(&mut rng)).collect();
            let cycle = (0..1 + rng.below(4)).map(|_| label(&mut rng)).collect();
            let lasso = Lasso::new(prefix, cycle).unwrap();
            let (automaton, direct) = both(&text, &ldba, &vocab, &lasso);
            assert_eq!(automaton, direct, "{text} on {lasso:?}");
            compared += 1;
            accepted += usize::from(direct);
        }
    }
    (built, compared, accepted, largest)
}

/// The 1 000 formulas of the check (a few seconds in a debug build).
#[test]
fn random_formulas_agree_with_the_direct_semantics() {
    let (built, compared, accepted, largest) = cross_check(1000, 43);
    assert_eq!((built, compared), (1000, 20_000));
    // Both answers are common, and some automata are not small.
    assert!((4_000..16_000).contains(&accepted), "{accepted} accepted");
    eprintln!("{compared} lassos, {accepted} accepted; largest automaton: {largest} states");
}

fn lasso(vocab: &Vocab, prefix: &str, cycle: &str) -> Lasso {
    let read = |s: &str| -> Vec<Label> {
        if s.is_empty() {
            return Vec::new();
        }
        s.split(';')
            .map(|x| vocab.parse_label(x).unwrap())
            .collect()
    };
    Lasso::new(read(prefix), read(cycle)).unwrap()
}

#[test]
fn the_direct_semantics_on_known_cases() {
    let v = vocab();
    let sat = |f: &str, u: &str, c: &str| lasso_satisfies(&parse(f).unwrap(), &v, &lasso(&v, u, c));
    assert!(sat("G F a", "", "a;b"));
    assert!(!sat("F G a", "", "a;b"));
    assert!(sat("F G a", "b;b", "a"));
    assert!(sat("G (a -> F b)", "a", ";b"));
    assert!(!sat("G (a -> F b)", "b", "a"));
    assert!(sat("a U b", "a;a", "b"));
    assert!(!sat("a U b", "", "a"));
    assert!(sat("a W b", "", "a"));
    assert!(sat("b R a", "", "a"));
    assert!(!sat("b M a", "", "a"));
    assert!(sat("b M a", "a", "a,b"));
    assert!(sat("X X a", "b;b", "a"));
    assert!(sat("WX a", "b", "a"));
    // An unknown name is false everywhere.
    assert!(sat("G !zz", "", "a"));
    assert!(Lasso::new(vec![Label(1)], Vec::new()).is_none());
}

#[test]
fn benchmark_formulas_have_small_automata() {
    for (text, states) in [
        ("G F a", 1),
        ("F G a", 2),
        ("G (a -> F b)", 2),
        ("G F a & G F b", 2),
        ("G F a & G F b & G F c & G !d", 3),
        ("a U b", 2),
        ("G a", 1),
        ("false", 1),
        ("true", 1),
    ] {
        let (a, _) = build(text).unwrap();
        assert!(
            a.states().len() <= states,
            "{text}: {} states",
            a.states().len()
        );
        assert!(a.check_limit_deterministic().is_ok(), "{text}");
    }
}

#[test]
fn the_size_limit_is_a_clear_error() {
    // Eleven G-subformulas in the initial state: too many to guess from.
    let many: Vec<String> = (1..=11)
        .map(|i| format!("G ({}b)", "X ".repeat(i)))
        .collect();
    let e = build(&many.join(" | ")).unwrap_err();
    assert!(
        matches!(e, LdbaError::TooManyGuesses { count: 11, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("11 G-subformulas"), "{e}");
    // `a` fifteen steps before `b`: progression remembers the last fifteen steps,
    // 2^15 states, past the limit.
    let deep = format!("F (a & {}b)", "X ".repeat(15));
    match build(&deep) {
        Err(e @ LdbaError::TooManyStates { .. }) => {
            assert!(e.to_string().contains("more than 20000 states"), "{e}")
        }
        other => panic!("{:?}", other.map(|(a, _)| a.states().len())),
    }
}

#[test]
fn hoa_round_trips() {
    let mut rng = Rng(7);
    for _ in 0..100 {
        let text = formula(&mut rng, 4);
        let (a, _) = build(&text).unwrap();
        let hoa = a.to_hoa(&text);
        let b = Ldba::from_hoa(&hoa, None).unwrap_or_else(|e| panic!("{e}\n{hoa}"));
        assert_eq!(b.props(), a.props());
        assert_eq!(b.initial(), a.initial());
        for q in 0..a.states().len() {
            for l in 0..a.num_letters() {
                assert_eq!(a.successors(q, l), b.successors(q, l), "{text}");
            }
        }
        assert_eq!(b.states(), a.states(), "{text}");
    }
}

const NONDETERMINISTIC: &str = r#"HOA: v1
States: 3
Start: 0
AP: 1 "a"
Acceptance: 1 Inf(0)
--BODY--
State: 0
[t] 0
[0] 1
State: 1 {0}
[0] 1
[0] 2
State: 2
[t] 2
--END--
"#;

#[test]
fn hoa_errors_name_the_line() {
    let e = Ldba::from_hoa(NONDETERMINISTIC, None).unwrap_err();
    assert_eq!(e.line, 10, "{e}");
    assert!(e.to_string().contains("not limit-deterministic"), "{e}");
    assert!(e.to_string().contains("letter {a}"), "{e}");
    let known = Vocab::from_pairs([("b", None)]).unwrap();
    let e = Ldba::from_hoa(NONDETERMINISTIC, Some(&known)).unwrap_err();
    assert_eq!(e.line, 4, "{e}");
    assert!(e.to_string().contains("unknown proposition `a`"), "{e}");
    let generalized = NONDETERMINISTIC.replace("1 Inf(0)", "2 Inf(0)&Inf(1)");
    let e = Ldba::from_hoa(&generalized, None).unwrap_err();
    assert_eq!(e.line, 5, "{e}");
    assert!(e.to_string().contains("not Büchi"), "{e}");
    let e = Ldba::from_hoa(&NONDETERMINISTIC.replace("[0] 2", "[1] 2"), None).unwrap_err();
    assert_eq!(e.line, 12, "{e}");
    assert!(e.to_string().contains("proposition 1"), "{e}");
    // Without the accepting cycle's second successor it is limit-deterministic.
    let ok = NONDETERMINISTIC.replace("[0] 2\n", "");
    let a = Ldba::from_hoa(&ok, None).unwrap();
    assert!(a.accepts_lasso(&[], &[1]));
    assert!(!a.accepts_lasso(&[], &[1, 0]));
    assert_eq!(a.num_accepting_part(), 1);
    assert!(Ldba::from_hoa("HOA: v2\n", None).is_err());
    let e = Ldba::from_hoa(
        &NONDETERMINISTIC.replace("[0] 1\nState: 1", "[0] 1&2\nState: 1"),
        None,
    )
    .unwrap_err();
    assert_eq!(e.line, 9, "{e}");
    assert!(e.to_string().contains("alternation"), "{e}");
}

#[test]
fn reducing_a_written_automaton_keeps_it_and_trims_a_read_one() {
    let mut rng = Rng(11);
    for _ in 0..100 {
        let text = formula(&mut rng, 4);
        let (a, _) = build(&text).unwrap();
        let hoa = a.to_hoa(&text);
        assert_eq!(Ldba::hoa_name(&hoa).as_deref(), Some(text.as_str()));
        let mut b = Ldba::from_hoa(&hoa, None).unwrap();
        b.reduce();
        assert_eq!(b, a, "{text}");
    }
    // `G F a` in two copies of one state, after a start that may go to a dead sink.
    let hoa = "HOA: v1\nStates: 4\nStart: 2\nAP: 1 \"a\"\nAcceptance: 1 Inf(0)\n--BODY--\n\
               State: 0\n[0] 1 {0}\n[!0] 0\nState: 1\n[0] 0 {0}\n[!0] 1\n\
               State: 2\n[t] 0\n[t] 3\nState: 3\n[t] 3\n--END--\n";
    assert_eq!(Ldba::hoa_name(hoa), None);
    let mut c = Ldba::from_hoa(hoa, None).unwrap();
    assert_eq!(c.states().len(), 4);
    c.reduce();
    assert_eq!(c.states().len(), 2);
    assert_eq!(c.num_accepting_part(), 1);
    assert!(c.accepts_lasso(&[0], &[1, 0]));
    assert!(!c.accepts_lasso(&[1], &[0]));
}
