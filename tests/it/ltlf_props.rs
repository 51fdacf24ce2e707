//! Property tests of LTLf against a direct recursive finite-trace semantics (not
//! progression): the step at which `check_trace` and the automaton say a task is
//! satisfied is the first prefix that satisfies it, a falsified task has no
//! continuation that satisfies it, and printing reads back as the same formula.

use lpopl::ltl::{
    parse_formula, Alphabet, Automaton, Label, Names, Semantics, Store, TraceStatus, Vocab,
    SAT_BUDGET,
};
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum G {
    Const(bool),
    P(u8),
    Not(Box<G>),
    Un(&'static str, Box<G>),
    Bin(&'static str, Box<G>, Box<G>),
}

const NAMES: [&str; 2] = ["a", "b"];
const LABELS: [Label; 4] = [Label(0), Label(1), Label(2), Label(3)];

fn formula() -> impl Strategy<Value = G> {
    let leaf = prop_oneof![
        1 => any::<bool>().prop_map(G::Const),
        5 => (0..2u8).prop_map(G::P),
    ];
    leaf.prop_recursive(4, 16, 2, |inner| {
        let un = prop::sample::select(vec!["X", "X[!]", "WX", "F", "G"]);
        let bin = prop::sample::select(vec!["&", "|", "->", "<->", "U", "R", "W", "M"]);
        prop_oneof![
            inner.clone().prop_map(|a| G::Not(Box::new(a))),
            (un, inner.clone()).prop_map(|(o, a)| G::Un(o, Box::new(a))),
            (bin, inner.clone(), inner).prop_map(|(o, a, b)| G::Bin(o, Box::new(a), Box::new(b))),
        ]
    })
}

fn text(g: &G) -> String {
    match g {
        G::Const(b) => b.to_string(),
        G::P(p) => NAMES[*p as usize].to_string(),
        G::Not(a) => format!("!({})", text(a)),
        G::Un(o, a) => format!("{o} ({})", text(a)),
        G::Bin(o, a, b) => format!("({}) {o} ({})", text(a), text(b)),
    }
}

/// Whether the finite trace `w` satisfies `g` at position `i` (`i < w.len()`).
fn holds(g: &G, w: &[Label], i: usize) -> bool {
    let n = w.len();
    match g {
        G::Const(b) => *b,
        G::P(p) => w[i].0 >> p & 1 == 1,
        G::Not(a) => !holds(a, w, i),
        G::Un(o, a) => match *o {
            "X" | "X[!]" => i + 1 < n && holds(a, w, i + 1),
            "WX" => i + 1 >= n || holds(a, w, i + 1),
            "F" => (i..n).any(|j| holds(a, w, j)),
            _ => (i..n).all(|j| holds(a, w, j)),
        },
        G::Bin(o, a, b) => {
            let until =
                |a: &G, b: &G| (i..n).any(|j| holds(b, w, j) && (i..j).all(|k| holds(a, w, k)));
            let globally = |a: &G| (i..n).all(|j| holds(a, w, j));
            match *o {
                "&" => holds(a, w, i) && holds(b, w, i),
                "|" => holds(a, w, i) || holds(b, w, i),
                "->" => !holds(a, w, i) || holds(b, w, i),
                "<->" => holds(a, w, i) == holds(b, w, i),
                "U" => until(a, b),
                // a R b: b holds up to and including the first a, or for ever.
                "R" => (i..n).all(|j| holds(b, w, j) || (i..j).any(|k| holds(a, w, k))),
                "W" => until(a, b) || globally(a),
                _ => until(
                    b,
                    &G::Bin(
                        "&",
                        Box::new(a.as_ref().clone()),
                        Box::new(b.as_ref().clone()),
                    ),
                ),
            }
        }
    }
}

/// Some non-empty continuation of at most `bound` steps makes `prefix` satisfy `g`.
fn continuable(g: &G, prefix: &[Label], bound: usize) -> bool {
    fn go(g: &G, w: &mut Vec<Label>, left: usize) -> bool {
        if left == 0 {
            return false;
        }
        for l in LABELS {
            w.push(l);
            let ok = holds(g, w, 0) || go(g, w, left - 1);
            w.pop();
            if ok {
                return true;
            }
        }
        false
    }
    go(g, &mut prefix.to_vec(), bound)
}

fn ltlf(text: &str) -> Option<(Store, Vocab, lpopl::ltl::FormulaId)> {
    let mut store = Store::with_semantics(Semantics::Ltlf);
    let mut vocab = Vocab::new();
    for n in NAMES {
        vocab.add(n, None).unwrap();
    }
    let f = parse_formula(text, &mut Names::Known(&vocab), &mut store).ok()?;
    Some((store, vocab, f))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn ltlf_check_matches_the_finite_trace_semantics(
        g in formula(),
        trace in prop::collection::vec(0..4u64, 1..6),
    ) {
        let trace: Vec<Label> = trace.into_iter().map(Label).collect();
        let text = text(&g);
        let Some((mut store, vocab, f)) = ltlf(&text) else {
            // Refused: no finite trace (of up to 4 steps, at least) satisfies it.
            prop_assert!(!continuable(&g, &[], 4), "{text}");
            return Ok(());
        };
        let first = (1..=trace.len()).find(|&k| holds(&g, &trace[..k], 0));
        let status = store.check_trace(f, &trace, SAT_BUDGET);
        match status {
            TraceStatus::Satisfied(k) => prop_assert_eq!(Some(k), first, "{}", text),
            TraceStatus::Falsified(k) => {
                prop_assert!(first.is_none_or(|s| s > k), "{}", text);
                prop_assert!(!continuable(&g, &trace[..k], 3), "{}: falsified at {}", text, k);
                prop_assert!(k == 1 || continuable(&g, &trace[..k - 1], 4), "{}", text);
            }
            TraceStatus::Pending(_) => {
                prop_assert_eq!(first, None, "{}", text);
                prop_assert!(continuable(&g, &trace, 4), "{}: pending", text);
            }
        }
        // The automaton says the same, step by step.
        let a = Automaton::build(&mut store, &vocab, &[f], &Alphabet::AllLabels).unwrap();
        let mut q = a.tasks()[0];
        let mut settled = None;
        for (i, &l) in trace.iter().enumerate() {
            q = a.step(q, l).unwrap();
            if Automaton::is_terminal(q) {
                settled = Some((q, i + 1));
                break;
            }
        }
        let want = match status {
            TraceStatus::Satisfied(k) => Some((Automaton::TRUE, k)),
            TraceStatus::Falsified(k) => Some((Automaton::FALSE, k)),
            TraceStatus::Pending(_) => None,
        };
        prop_assert_eq!(settled, want, "{}", text);
        // Printing reads back as the same formula.
        let printed = store.display(f, &vocab).to_string();
        let again = parse_formula(&printed, &mut Names::Known(&vocab), &mut store).unwrap();
        prop_assert_eq!(again, f, "{} printed as {}", text, printed);
    }
}
