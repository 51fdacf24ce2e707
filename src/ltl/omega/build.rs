//! The limit-deterministic automaton of an LTL formula, built from progression.
//!
//! This is the `G`-guessing construction of limit-deterministic Büchi automata
//! (Sickert, Esparza, Jaax and Křetínský, CAV 2016; the "after" function and the
//! jumps of Esparza, Křetínský and Sickert, J. ACM 2020), in the following form.
//!
//! **Initial part.** A state is a formula `ψ` (the task still to do); on letter
//! `σ` it goes to `progress(ψ, σ)` (nothing on `false`). It is deterministic, and
//! lies on no accepting cycle. A formula without `G b` (co-safe) goes straight
//! to the accepting part (below, with the empty guess): jumping at once loses
//! nothing.
//!
//! **Jumps.** Let `𝔾(ψ)` be the operands `b` of the `G b` in `ψ`, counting the
//! `G b` of every `a R b = (b U (a & b)) | G b`. From `ψ`, on every letter, one
//! transition per guess `𝒢 ⊆ 𝔾(ψ)` ("`G b` holds from now on exactly for the `b`
//! in `𝒢`") leads into the accepting part. Write `χ[𝒢]` for `χ` with every `G b`
//! replaced by `true` when `b ∈ 𝒢` and by `false` otherwise, and every `a R b` by
//! `(b[𝒢] U (a[𝒢] & b[𝒢])) | G b[𝒢]`: `χ[𝒢]` is co-safe. The guess obliges the
//! trace to satisfy `ψ[𝒢]` now and `γ = ⋀_{b ∈ 𝒢} b[𝒢]` at every step from now on.
//!
//! A state waits in the initial part (progression) only if that can help: not
//! when every `G b` of `𝔾(ψ)` keeps its truth from now on on every trace that
//! satisfies `ψ` — when `G b` is a conjunct of `ψ` (true now, so for ever), or `b`
//! is built of `F c` with `&`, `|`, `X` (`G F c` holds everywhere or nowhere). Such
//! a state only jumps.
//!
//! **Accepting part.** A state `(γ, c, n)` holds the current batch of obligations
//! `c` and the next batch `n`, progressed as the trace is read; it starts from
//! `(γ, ψ[𝒢] & γ, true)` at the jump. On `σ`, with `c' = progress(c, σ)` and
//! `n' = progress(n, σ)`: no transition if either is `false`; if `c'` is `true` the
//! transition is accepting and leads to `(γ, n' & γ, true)` (the next batch becomes
//! the current one); else it leads to `(γ, c', n' & γ)`. It is deterministic.
//!
//! The recurrent obligations, the conjuncts `F x` of `γ`, are not batched (the
//! batches hold the rest of `γ`): at every step `F x` holds exactly when `x` holds
//! infinitely often, so they are checked in turn, as the degeneralisation of a
//! generalised Büchi condition does. A state also holds a turn: turn 0 waits for a
//! batch to be discharged, turn `k` for the `k`-th `F x` (progressed from the step
//! its turn began at, which may be the step that ended the turn before) to reach
//! `true`; the step that ends the last turn is then the accepting one, and turn 0
//! begins again at the next step, so that rounds end at ever later steps. Every turn ends infinitely often exactly when every batch is
//! discharged and every `x` holds infinitely often.
//!
//! **Why it is right.** If a run jumps at step `i` with guess `𝒢` and is accepting,
//! every batch is discharged, so every obligation holds: by induction on the size
//! of `b`, every `b ∈ 𝒢` holds at every step from `i` (replacing `G b'` by `true`
//! is then sound for `b' ∈ 𝒢`, by `false` always is, in negation normal form), so
//! `ψ[𝒢]` implies `ψ` at step `i`, and `ψ` is what progression left of the task:
//! the trace satisfies it. Conversely, if the trace satisfies the task, each `G b`
//! is eventually always true or always false (once true it stays true); jump at a
//! step `i` past that, guessing the `b` whose `G b` holds: then `χ[𝒢]` is `χ` at
//! every step from `i`, every obligation is a true co-safe formula, which
//! progression brings to `true` after finitely many steps, and every batch is
//! discharged in turn. A state that only jumps loses nothing: there the `G b`
//! already keep their truth, so the jump can be made at once.
//!
//! The states are then trimmed (those from which no accepting cycle is reachable
//! go) and bisimilar ones merged (`Ldba::merge`).

use std::collections::HashMap;

use super::{Ldba, LdbaEdge, LdbaError, LdbaState, MAX_GUESSED, MAX_LDBA_PROPS, MAX_LDBA_STATES};
use crate::ltl::formula::{FormulaId, Node, Semantics, Store};
use crate::ltl::vocab::{Label, Prop, Vocab};

/// A state of the automaton while it is built.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Key {
    /// A state of the initial part: the formula still to do.
    Initial(FormulaId),
    /// A state of the accepting part.
    Accepting(Acc),
}

/// A state of the accepting part: the batches of the obligations of every step,
/// and the turn of the recurrent ones.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
struct Acc {
    /// The obligation of every step, but for the recurrent ones.
    always: FormulaId,
    /// The current batch.
    current: FormulaId,
    /// The next batch.
    next: FormulaId,
    /// The recurrent obligations `F x`, as their conjunction (`true`: none).
    recur: FormulaId,
    /// 0: waiting for the current batch to be discharged; `k`: for the `k`-th
    /// recurrent obligation.
    turn: u32,
    /// The `k`-th recurrent obligation, progressed since its turn began.
    waiting: FormulaId,
}

impl Acc {
    /// The state a jump starts from: the batch `current`, and the obligations
    /// `always` and `recur`, from the first turn.
    fn start(always: FormulaId, current: FormulaId, recur: FormulaId) -> Acc {
        Acc {
            always,
            current,
            next: Store::TRUE,
            recur,
            turn: 0,
            waiting: Store::TRUE,
        }
    }
}

struct Builder<'a> {
    store: &'a mut Store,
    vocab: &'a Vocab,
    letters: Vec<Label>,
    keys: Vec<Key>,
    index: HashMap<Key, usize>,
}

impl Ldba {
    /// The limit-deterministic automaton of `f`, a formula of a store of
    /// [`Semantics::Ltl`] (see the module `build.rs` for the construction and why
    /// it is right), trimmed and with bisimilar states merged.
    ///
    /// Fails past [`MAX_LDBA_PROPS`] propositions, [`MAX_GUESSED`]
    /// `G`-subformulas in a state, or [`MAX_LDBA_STATES`] states.
    pub fn build(store: &mut Store, vocab: &Vocab, f: FormulaId) -> Result<Ldba, LdbaError> {
        if store.semantics() != Semantics::Ltl {
            return Err(LdbaError::NotLtl);
        }
        let props: Vec<Prop> = store.props(f).props().collect();
        if props.len() > MAX_LDBA_PROPS {
            return Err(LdbaError::TooManyProps(props.len()));
        }
        let letters = (0..1usize << props.len())
            .map(|l| {
                props
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| l >> i & 1 == 1)
                    .fold(Label::EMPTY, |acc, (_, &p)| acc.with(p))
            })
            .collect();
        let mut b = Builder {
            store,
            vocab,
            letters,
            keys: Vec::new(),
            index: HashMap::new(),
        };
        let first = b.initial_key(f);
        b.state(first)?;
        let mut delta = Vec::new();
        while delta.len() < b.keys.len() {
            let row = match b.keys[delta.len()] {
                Key::Initial(psi) => b.initial_row(psi)?,
                Key::Accepting(acc) => b.accepting_row(acc)?,
            };
            delta.push(row);
        }
        let states = b.keys.iter().map(|&k| b.describe(k)).collect();
        let mut ldba = Ldba {
            props: props.iter().map(|&p| vocab.name(p).to_string()).collect(),
            states,
            initial: vec![0],
            delta,
        };
        ldba.trim();
        ldba.merge();
        ldba.mark_accepting_part();
        Ok(ldba)
    }
}

impl Builder<'_> {
    /// The number of `key`, added if new.
    fn state(&mut self, key: Key) -> Result<usize, LdbaError> {
        if let Some(&q) = self.index.get(&key) {
            return Ok(q);
        }
        if self.keys.len() >= MAX_LDBA_STATES {
            return Err(LdbaError::TooManyStates {
                state: self.describe(key).name,
            });
        }
        let q = self.keys.len();
        self.keys.push(key);
        self.index.insert(key, q);
        Ok(q)
    }

    fn text(&self, f: FormulaId) -> String {
        self.store.display(f, self.vocab).to_string()
    }

    fn describe(&self, key: Key) -> LdbaState {
        match key {
            Key::Initial(psi) => LdbaState {
                name: self.text(psi),
                accepting_part: false,
            },
            Key::Accepting(a) => {
                let mut name = format!(
                    "{} ; then {} ; always {}",
                    self.text(a.current),
                    self.text(a.next),
                    self.text(a.always)
                );
                if a.recur != Store::TRUE {
                    name += &format!(" ; in turn {} ; turn {}", self.text(a.recur), a.turn);
                    if a.turn > 0 {
                        name += &format!(" ({})", self.text(a.waiting));
                    }
                }
                LdbaState {
                    name,
                    accepting_part: true,
                }
            }
        }
    }

    /// The state of the task `psi` still to do: in the initial part, unless `psi`
    /// has no `G`-subformula (it is co-safe): then the only guess is the empty one,
    /// and jumping at once loses nothing, so its state is that of the accepting
    /// part the jump would lead to.
    fn initial_key(&self, psi: FormulaId) -> Key {
        if self.guessable(psi).is_empty() {
            Key::Accepting(Acc::start(Store::TRUE, psi, Store::TRUE))
        } else {
            Key::Initial(psi)
        }
    }

    /// The transitions of `psi` in the initial part: progression, and the jumps.
    fn initial_row(&mut self, psi: FormulaId) -> Result<Vec<Vec<LdbaEdge>>, LdbaError> {
        let guessed = self.guessable(psi);
        if guessed.len() > MAX_GUESSED {
            return Err(LdbaError::TooManyGuesses {
                state: self.text(psi),
                count: guessed.len(),
            });
        }
        // Whether waiting before the jump can help: not when every `G b` keeps its
        // truth from now on.
        let wait = !guessed.iter().all(|&g| self.settled(psi, g));
        // The accepting states each guess starts from.
        let mut jumps = Vec::new();
        for mask in 0u32..1 << guessed.len() {
            let guess: Vec<FormulaId> = (0..guessed.len())
                .filter(|&i| mask >> i & 1 == 1)
                .map(|i| guessed[i])
                .collect();
            let mut memo = HashMap::new();
            let parts: Vec<FormulaId> = guess
                .iter()
                .map(|&b| self.substitute(b, &guess, &mut memo))
                .collect();
            // The recurrent obligations `F x` go in turn, the others in batches.
            let (recur, rest): (Vec<FormulaId>, Vec<FormulaId>) = parts
                .into_iter()
                .flat_map(|p| self.conjuncts(p))
                .partition(|&p| matches!(self.store.node(p), Node::Until(Store::TRUE, _)));
            let always = self.store.and(rest);
            let recur = self.store.and(recur);
            if always == Store::FALSE || recur == Store::FALSE {
                continue;
            }
            let now = self.substitute(psi, &guess, &mut memo);
            let current = self.store.and2(now, always);
            if current != Store::FALSE {
                jumps.push(Acc::start(always, current, recur));
            }
        }
        let mut row = Vec::with_capacity(self.letters.len());
        for l in 0..self.letters.len() {
            let label = self.letters[l];
            let mut edges = Vec::new();
            let g = self.store.progress(psi, label);
            if wait && g != Store::FALSE {
                let key = self.initial_key(g);
                edges.push(LdbaEdge {
                    to: self.state(key)?,
                    accepting: false,
                });
            }
            for &acc in &jumps {
                if let Some((key, accepting)) = self.accepting_step(acc, label) {
                    // A jump is on no cycle (the accepting part never leads back),
                    // so its acceptance only helps states merge.
                    edges.push(LdbaEdge {
                        to: self.state(key)?,
                        accepting,
                    });
                }
            }
            edges.sort_unstable();
            edges.dedup();
            row.push(edges);
        }
        Ok(row)
    }

    /// The transitions of an accepting state, one at most per letter.
    fn accepting_row(&mut self, acc: Acc) -> Result<Vec<Vec<LdbaEdge>>, LdbaError> {
        let mut row = Vec::with_capacity(self.letters.len());
        for l in 0..self.letters.len() {
            let label = self.letters[l];
            let edges = match self.accepting_step(acc, label) {
                Some((key, accepting)) => vec![LdbaEdge {
                    to: self.state(key)?,
                    accepting,
                }],
                None => Vec::new(),
            };
            row.push(edges);
        }
        Ok(row)
    }

    /// One step of the accepting part on `label`: the state it leads to and
    /// whether the step is accepting; `None` when an obligation fails.
    ///
    /// The batches: `current` and `next` are progressed, the obligations of the
    /// next step join `next`, and when `current` reaches `true` the next batch takes
    /// its place. The turns: turn 0 ends when a batch is discharged, turn `k` when
    /// the `k`-th recurrent obligation `F x`, progressed from the step the turn
    /// began at (included: a turn may begin and end at one step), reaches `true`;
    /// the step that ends the last turn is accepting, and turn 0 begins again at
    /// the next step. Without recurrent obligations, a step that discharges a batch
    /// is accepting.
    fn accepting_step(&mut self, a: Acc, label: Label) -> Option<(Key, bool)> {
        let c = self.store.progress(a.current, label);
        let n = self.store.progress(a.next, label);
        if c == Store::FALSE || n == Store::FALSE {
            return None;
        }
        let pending = self.store.and2(n, a.always);
        if pending == Store::FALSE {
            return None;
        }
        let discharged = c == Store::TRUE;
        let (current, next) = if discharged {
            (pending, Store::TRUE)
        } else {
            (c, pending)
        };
        let mut to = Acc { current, next, ..a };
        if a.recur == Store::TRUE {
            return Some((Key::Accepting(to), discharged));
        }
        let recur = self.conjuncts(a.recur);
        let mut accepting = false;
        let mut ended = if a.turn == 0 {
            discharged
        } else {
            to.waiting = self.store.progress(a.waiting, label);
            to.waiting == Store::TRUE
        };
        // A turn that begins may end at the same step; the last one ends the round.
        while ended {
            if to.turn as usize == recur.len() {
                (to.turn, to.waiting, accepting) = (0, Store::TRUE, true);
                break;
            }
            to.turn += 1;
            to.waiting = self.store.progress(recur[to.turn as usize - 1], label);
            ended = to.waiting == Store::TRUE;
        }
        if to.waiting == Store::FALSE {
            return None;
        }
        Some((Key::Accepting(to), accepting))
    }

    /// The members of `f` if it is a conjunction, else `f` alone (none for `true`).
    fn conjuncts(&self, f: FormulaId) -> Vec<FormulaId> {
        match self.store.node(f) {
            Node::And(xs) => xs.to_vec(),
            Node::True => Vec::new(),
            _ => vec![f],
        }
    }

    /// Whether `G b` (for `b` in `𝔾(psi)`) has, on every trace that satisfies
    /// `psi`, the same truth at every step from now on: when `G b` is a conjunct
    /// of `psi` (it holds now, so for ever), or when `b` is made of `F c` with `&`,
    /// `|` and `X` (`G F c` holds at one step exactly when `c` holds infinitely
    /// often, which does not depend on the step).
    fn settled(&self, psi: FormulaId, b: FormulaId) -> bool {
        let conjunct =
            |x: FormulaId| matches!(self.store.node(x), Node::Release(Store::FALSE, y) if *y == b);
        let top = match self.store.node(psi) {
            Node::And(xs) => xs.iter().any(|&x| conjunct(x)),
            _ => conjunct(psi),
        };
        top || self.recurrent(b)
    }

    /// Whether `G b` is true at every step or at none: `b` is built of `F c` with
    /// `&`, `|` and `X`.
    fn recurrent(&self, b: FormulaId) -> bool {
        match self.store.node(b) {
            Node::Until(Store::TRUE, _) => true,
            Node::And(xs) | Node::Or(xs) => xs.iter().all(|&x| self.recurrent(x)),
            Node::Next(x) => self.recurrent(*x),
            _ => false,
        }
    }

    /// `𝔾(f)`: the operands `b` of every `a R b` (`G b` being `false R b`) in `f`,
    /// each once, in increasing order.
    fn guessable(&self, f: FormulaId) -> Vec<FormulaId> {
        let mut seen = std::collections::HashSet::new();
        let mut out = Vec::new();
        let mut stack = vec![f];
        while let Some(g) = stack.pop() {
            if !seen.insert(g) {
                continue;
            }
            match self.store.node(g) {
                Node::And(xs) | Node::Or(xs) => stack.extend_from_slice(xs),
                Node::Next(a) | Node::WeakNext(a) => stack.push(*a),
                Node::Until(a, b) => stack.extend([*a, *b]),
                Node::Release(a, b) => {
                    out.push(*b);
                    stack.extend([*a, *b]);
                }
                Node::True | Node::False | Node::Prop(_) | Node::NotProp(_) => {}
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// `f[𝒢]` for the guess `guess` (sorted): every `G b` is `true` when `b` is
    /// guessed, else `false`; `a R b` is `(b U (a & b)) | G b`.
    fn substitute(
        &mut self,
        f: FormulaId,
        guess: &[FormulaId],
        memo: &mut HashMap<FormulaId, FormulaId>,
    ) -> FormulaId {
        if let Some(&r) = memo.get(&f) {
            return r;
        }
        let r = match self.store.node(f).clone() {
            Node::True | Node::False | Node::Prop(_) | Node::NotProp(_) => f,
            Node::And(xs) => {
                let ys = xs
                    .iter()
                    .map(|&x| self.substitute(x, guess, memo))
                    .collect();
                self.store.and(ys)
            }
            Node::Or(xs) => {
                let ys = xs
                    .iter()
                    .map(|&x| self.substitute(x, guess, memo))
                    .collect();
                self.store.or(ys)
            }
            Node::Next(a) | Node::WeakNext(a) => {
                let a = self.substitute(a, guess, memo);
                self.store.next(a)
            }
            Node::Until(a, b) => {
                let a = self.substitute(a, guess, memo);
                let b = self.substitute(b, guess, memo);
                self.store.until(a, b)
            }
            Node::Release(a, b) => {
                let always_b = if guess.binary_search(&b).is_ok() {
                    Store::TRUE
                } else {
                    Store::FALSE
                };
                if a == Store::FALSE {
                    always_b
                } else {
                    let a = self.substitute(a, guess, memo);
                    let b = self.substitute(b, guess, memo);
                    let both = self.store.and2(a, b);
                    let until = self.store.until(b, both);
                    self.store.or2(until, always_b)
                }
            }
        };
        memo.insert(f, r);
        r
    }
}
