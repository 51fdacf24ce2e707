//! The letter world: a 7×7 torus of letters, the discrete benchmark of LTL2Action
//! (ICML 2021) and DeepLTL (ICLR 2025).
//!
//! ## Description
//! A 7×7 grid whose edges wrap (a torus) holds twelve letters `a`–`l`, each on two
//! cells; the other 25 cells are empty. The agent walks on it; the task, a co-safe
//! LTL formula over the letters ([`vocab()`]), says which letters to step on, in
//! which order, and which to avoid. Standing on a letter's cell makes its
//! proposition true (letters are never consumed).
//!
//! A [`Layout`] says where the letters lie. [`LetterWorld::new`] draws a new one
//! at every episode from the episode's seed ([`Layout::random`]: rejection
//! sampling, so that every letter can be reached from the start without stepping
//! on another letter); [`LetterWorld::with_layout`] keeps one layout for every
//! episode (for tabular learning and exact planning).
//!
//! ## Actions
//! Four discrete actions, in this order: 0 up, 1 down, 2 left, 3 right
//! ([`UP`], [`DOWN`], [`LEFT`], [`RIGHT`]); up is row − 1. Moves are deterministic
//! and wrap at the edges: up from row 0 goes to row 6, left from column 0 to
//! column 6. An action of 4 or more leaves the agent in place (the step still
//! counts).
//!
//! ## Observation
//! The label (see [`Env::label`]): the proposition of the letter under the agent,
//! or the empty label. Features (`f32`, [`NUM_FEATURES`] = 7 × 7 × 13 = 637): a
//! one-hot picture of the grid centred on the agent, channel-major: feature
//! `channel * 49 + row * 7 + col` ([`feature_index`]) is 1 when view cell
//! `(row, col)` holds channel `channel`, else 0. Channels 0–11 are the letters
//! `a`–`l`, channel 12 ([`AGENT_CHANNEL`]) the agent, always at the view's centre
//! (3, 3). View cell `(row, col)` shows grid cell
//! `((r + row − 3) mod 7, (c + col − 3) mod 7)` for the agent on `(r, c)`: the
//! grid is a torus of side 7, so the view shows every cell once.
//!
//! The dense state index ([`Env::state_index`], [`Model`]) is the agent's cell,
//! `row * 7 + col` (49 states). It says nothing of the layout, so it is only
//! meaningful within one layout: a tabular learner or an exact planner needs a
//! world built with [`LetterWorld::with_layout`].
//!
//! ## Starting state
//! The agent on cell (0, 0) ([`START`]), which holds no letter; with
//! [`LetterWorld::new`], on the layout of the episode's seed.
//!
//! ## Reward
//! None from the environment: the reward (1 when the task progresses to `true`)
//! comes from the task.
//!
//! ## Episode end
//! The world never terminates by itself: episodes end when the task is satisfied
//! or falsified. It truncates the episode on its [`TIME_LIMIT`]th step (75). There
//! are no dead ends ([`Env::is_dead_end`] is always false): every cell can be left.
//!
//! ```
//! use lpopl::env::letter::{Layout, LetterWorld, RIGHT};
//! use lpopl::env::Env;
//!
//! let layout = Layout::parse(
//!     ".a.....
//!      .......
//!      .......
//!      .......
//!      .......
//!      .......
//!      .......",
//! )
//! .unwrap();
//! let mut world = LetterWorld::with_layout(layout);
//! world.reset(0);
//! let step = world.step(&RIGHT);
//! assert_eq!(world.vocab().format_label(step.label), "a");
//! assert_eq!(world.position(), (0, 1));
//! ```

mod layout;
mod optimum;
mod render;
#[cfg(test)]
mod tests;

pub use layout::{
    letter_prop, moved, path_of, Layout, LayoutError, ACTION_NAMES, CELLS, COPIES, DOWN, LEFT,
    LETTERS, RIGHT, SIZE, START, UP,
};
pub use optimum::{first_choice, optimal_path, FirstChoice};
pub use render::{draw, draw_path, svg, COLOURS};

use super::{ActionSpace, Env, Model, Step};
use crate::ltl::{Label, Prop, Vocab};

/// The step on which the world truncates an episode.
pub const TIME_LIMIT: u32 = 75;
/// The number of feature channels: the twelve letters, then the agent.
pub const CHANNELS: usize = LETTERS.len() + 1;
/// The agent's channel.
pub const AGENT_CHANNEL: usize = LETTERS.len();
/// The view cell of the agent, `(3, 3)`.
pub const CENTRE: (usize, usize) = (SIZE / 2, SIZE / 2);
/// The number of features: `7 × 7 × 13`.
pub const NUM_FEATURES: usize = CHANNELS * CELLS;

/// The index of the feature of `channel` at view cell `(row, col)`:
/// `channel * 49 + row * 7 + col`.
#[inline]
pub fn feature_index(channel: usize, row: usize, col: usize) -> usize {
    channel * CELLS + row * SIZE + col
}

/// The letter world's propositions, in index order: `a`, …, `l` (the names are
/// the letters; no aliases).
pub fn vocab() -> Vocab {
    let mut v = Vocab::new();
    for l in LETTERS {
        // The names are valid and distinct: adding cannot fail.
        let _ = v.add(&l.to_string(), None);
    }
    v
}

/// The letter world: implements [`Env`], and [`Model`] on its current layout.
#[derive(Clone, Debug)]
pub struct LetterWorld {
    layout: Layout,
    /// Whether the layout stays for every episode.
    fixed: bool,
    vocab: Vocab,
    /// The agent's cell, `row * 7 + col`.
    cell: u8,
    /// The steps taken in the episode.
    steps: u32,
}

impl Default for LetterWorld {
    fn default() -> Self {
        LetterWorld::new()
    }
}

impl LetterWorld {
    /// The number of actions: up, down, left, right.
    pub const NUM_ACTIONS: usize = 4;

    /// The world with a new random layout at every episode: [`Env::reset`] with
    /// seed `s` puts the agent at the start of [`Layout::random`]`(s)`. Before the
    /// first reset the layout is that of seed 0.
    pub fn new() -> LetterWorld {
        LetterWorld {
            fixed: false,
            ..LetterWorld::with_layout(Layout::random(0))
        }
    }

    /// The world on `layout` for every episode (the seed of a reset changes
    /// nothing: the world holds no other randomness).
    pub fn with_layout(layout: Layout) -> LetterWorld {
        LetterWorld {
            layout,
            fixed: true,
            vocab: vocab(),
            cell: (START.0 * SIZE + START.1) as u8,
            steps: 0,
        }
    }

    /// The current layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Whether the layout is the same at every episode ([`LetterWorld::with_layout`]).
    pub fn fixed_layout(&self) -> bool {
        self.fixed
    }

    /// The agent's position as `(row, col)`.
    pub fn position(&self) -> (usize, usize) {
        (self.cell as usize / SIZE, self.cell as usize % SIZE)
    }

    /// The steps taken in the episode so far.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Every label a state of the world can have, sorted: the empty label and each
    /// letter alone (an alphabet for [`crate::ltl::Alphabet::Labels`]; the same
    /// for every layout).
    pub fn labels(&self) -> Vec<Label> {
        let mut ls: Vec<Label> = std::iter::once(Label::EMPTY)
            .chain((0..LETTERS.len()).map(|i| Label::single(Prop(i as u8))))
            .collect();
        ls.sort_unstable();
        ls
    }

    /// Puts the agent on the cell that [`Model`] numbers `s` (`row * 7 + col`), as
    /// if it had walked there (the step count stays); returns false (and changes
    /// nothing) when `s` is not below 49.
    pub fn set_state(&mut self, s: usize) -> bool {
        if s >= CELLS {
            return false;
        }
        self.cell = s as u8;
        true
    }
}

impl Env for LetterWorld {
    type Action = usize;

    fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(Self::NUM_ACTIONS)
    }

    /// The agent at the start, the step count at 0; with a random layout at every
    /// episode, the layout of `seed` ([`Layout::random`]).
    fn reset(&mut self, seed: u64) -> Label {
        if !self.fixed {
            self.layout = Layout::random(seed);
        }
        self.cell = (START.0 * SIZE + START.1) as u8;
        self.steps = 0;
        self.label()
    }

    /// Moves the agent (an action of 4 or more leaves it in place); truncates on
    /// the [`TIME_LIMIT`]th step of the episode and on every step after it.
    #[inline]
    fn step(&mut self, action: &usize) -> Step {
        let (r, c) = moved(self.position(), *action);
        self.cell = (r * SIZE + c) as u8;
        self.steps = self.steps.saturating_add(1);
        Step {
            label: self.label(),
            terminated: false,
            truncated: self.steps >= TIME_LIMIT,
        }
    }

    #[inline]
    fn label(&self) -> Label {
        self.layout.label_of(self.cell as usize)
    }

    fn num_features(&self) -> usize {
        NUM_FEATURES
    }

    /// Writes as many features as `out` holds room for (all [`NUM_FEATURES`]
    /// when it is long enough).
    fn features(&self, out: &mut [f32]) {
        let n = out.len().min(NUM_FEATURES);
        out[..n].fill(0.0);
        let (ar, ac) = self.position();
        let mut set = |i: usize| {
            if let Some(o) = out.get_mut(i) {
                *o = 1.0;
            }
        };
        for r in 0..SIZE {
            for c in 0..SIZE {
                if let Some(l) = letter_prop_at(&self.layout, r, c) {
                    let vr = (r + SIZE + CENTRE.0 - ar) % SIZE;
                    let vc = (c + SIZE + CENTRE.1 - ac) % SIZE;
                    set(feature_index(l, vr, vc));
                }
            }
        }
        set(feature_index(AGENT_CHANNEL, CENTRE.0, CENTRE.1));
    }

    fn num_states(&self) -> usize {
        CELLS
    }

    /// The agent's cell, `row * 7 + col`: meaningful within one layout only.
    #[inline]
    fn state_index(&self) -> usize {
        self.cell as usize
    }

    /// Always false: every cell of the torus can be left.
    fn is_dead_end(&self) -> bool {
        false
    }

    fn fork(&self) -> anyhow::Result<Self> {
        Ok(self.clone())
    }

    /// The layout (in its text format), the agent's cell and the step count.
    fn save_state(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        crate::checkpoint::put_json(w, &(self.layout.to_string(), self.cell, self.steps))
    }

    /// Restores a state of [`Env::save_state`]; a world with a fixed layout takes
    /// only a state of that layout.
    fn load_state(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        use crate::checkpoint::invalid;
        let (text, cell, steps): (String, u8, u32) = crate::checkpoint::get_json(r)?;
        let layout =
            Layout::parse(&text).map_err(|e| invalid(format!("letter world state: {e}")))?;
        if cell as usize >= CELLS {
            return Err(invalid("letter world state out of range"));
        }
        if self.fixed && layout != self.layout {
            return Err(invalid(
                "letter world state of another layout than the world's fixed one",
            ));
        }
        (self.layout, self.cell, self.steps) = (layout, cell, steps);
        Ok(true)
    }
}

/// The channel of the letter at `(row, col)`.
#[inline]
fn letter_prop_at(layout: &Layout, row: usize, col: usize) -> Option<usize> {
    layout.label(row, col).props().next().map(|p| p.0 as usize)
}

/// The dynamics on the current layout (the layout of the last reset, or the fixed
/// one): 49 cells, 4 actions, deterministic.
impl Model for LetterWorld {
    fn num_states(&self) -> usize {
        CELLS
    }

    fn num_actions(&self) -> usize {
        Self::NUM_ACTIONS
    }

    fn start_state(&self) -> usize {
        START.0 * SIZE + START.1
    }

    /// The label of cell `s`; empty for an index out of range.
    fn state_label(&self, s: usize) -> Label {
        self.layout.label_of(s)
    }

    /// The one successor of `a` in `s`, with probability 1; nothing for a state or
    /// action out of range.
    fn successors(&self, s: usize, a: usize, out: &mut Vec<(usize, f64)>) {
        if s >= CELLS || a >= Self::NUM_ACTIONS {
            return;
        }
        let (r, c) = moved((s / SIZE, s % SIZE), a);
        out.push((r * SIZE + c, 1.0));
    }
}
