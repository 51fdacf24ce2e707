//! The craft world: the paper's Minecraft-like grid.
//!
//! ## Description
//! A rectangular grid enclosed by walls holds objects (trees, toolsheds, workbenches,
//! grass, factories, iron, gold, gems) and shelter cells. The agent walks on it; the
//! task, a co-safe LTL formula over the propositions of [`vocab()`], says in which
//! order to visit the objects. Standing on an object's cell makes its proposition
//! true (objects are never consumed). With the clock on, the hour advances every step
//! and `is_night` holds at night (hour < 5 or hour > 21).
//!
//! ## Actions
//! Four discrete actions, in this order: 0 up, 1 right, 2 down, 3 left. Moving into a
//! wall leaves the agent in place. With [`CraftConfig::slip`] `= p > 0`, one of the
//! other three actions (uniformly) happens instead with probability `p`.
//!
//! ## Observation
//! The label (see [`Env::label`]): the proposition of the current cell's letter, plus
//! `is_night` when the clock is on and it is night. The dense state index is the cell
//! index `row * width + col`, times 24 plus the hour when the clock is on. Features
//! (`f32`, for function approximation, as the paper defines them): the Manhattan distance from the
//! agent to every object cell (shelter cells included) in row-major order; with the
//! clock one more, the hours until sunset `1 + 21 − hour` when `4 ≤ hour ≤ 21`, else 0.
//!
//! ## Starting state
//! The map's `A` cell, at hour 12 (day).
//!
//! ## Reward
//! None from the environment: the reward (1 when the task progresses to `true`)
//! comes from the task.
//!
//! ## Episode end
//! The environment never terminates nor truncates by itself: episodes end when the
//! task is satisfied or falsified, or at the learner's step limit. There are no dead
//! ends in this domain ([`Env::is_dead_end`] is always false): every cell can be
//! left and the clock always comes back to day.
//!
//! ```
//! use lpopl::env::craft::{CraftConfig, CraftMap, CraftWorld, AT_SHELTER};
//! use lpopl::env::Env;
//!
//! let map = CraftMap::load("0").unwrap();
//! let mut world = CraftWorld::new(map, CraftConfig::default()).unwrap();
//! world.reset(0);
//! let step = world.step(&1); // right, onto a shelter cell
//! assert!(step.label.contains(AT_SHELTER));
//! ```

mod map;
mod render;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

pub use map::{Cell, CraftMap, MapError, BUILTIN, OBJECT_LETTERS};
pub use render::{draw, LEGEND};

use super::{Env, Model, Step};
use crate::ltl::{Label, Prop, Vocab};

/// `got_wood`, alias `a` (a tree).
pub const GOT_WOOD: Prop = Prop(0);
/// `used_toolshed`, alias `b`.
pub const USED_TOOLSHED: Prop = Prop(1);
/// `used_workbench`, alias `c`.
pub const USED_WORKBENCH: Prop = Prop(2);
/// `got_grass`, alias `d`.
pub const GOT_GRASS: Prop = Prop(3);
/// `used_factory`, alias `e`.
pub const USED_FACTORY: Prop = Prop(4);
/// `got_iron`, alias `f`.
pub const GOT_IRON: Prop = Prop(5);
/// `used_bridge`, alias `g` (gold).
pub const USED_BRIDGE: Prop = Prop(6);
/// `used_axe`, alias `h` (gem).
pub const USED_AXE: Prop = Prop(7);
/// `at_shelter`, alias `s`.
pub const AT_SHELTER: Prop = Prop(8);
/// `is_night` (no alias).
pub const IS_NIGHT: Prop = Prop(9);

/// The hour at reset.
pub const START_HOUR: u8 = 12;

const NAMES: [(&str, Option<char>); 10] = [
    ("got_wood", Some('a')),
    ("used_toolshed", Some('b')),
    ("used_workbench", Some('c')),
    ("got_grass", Some('d')),
    ("used_factory", Some('e')),
    ("got_iron", Some('f')),
    ("used_bridge", Some('g')),
    ("used_axe", Some('h')),
    ("at_shelter", Some('s')),
    ("is_night", None),
];

/// The craft world's propositions, in index order: got_wood (a), used_toolshed (b),
/// used_workbench (c), got_grass (d), used_factory (e), got_iron (f), used_bridge (g),
/// used_axe (h), at_shelter (s), is_night.
pub fn vocab() -> Vocab {
    let mut v = Vocab::new();
    for (name, alias) in NAMES {
        // The names are valid and distinct: adding cannot fail.
        let _ = v.add(name, alias);
    }
    v
}

/// The proposition of an object letter (`a`–`h`, `s`).
pub fn letter_prop(letter: char) -> Option<Prop> {
    OBJECT_LETTERS
        .chars()
        .position(|l| l == letter)
        .map(|i| Prop(i as u8))
}

/// Whether `hour` is night: before 5 or after 21.
pub fn is_night(hour: u8) -> bool {
    !(5..=21).contains(&hour)
}

/// The hours until sunset feature: `1 + 21 − hour` when `4 ≤ hour ≤ 21`, else 0.
pub fn hours_to_sunset(hour: u8) -> f32 {
    if (4..=21).contains(&hour) {
        (22 - hour) as f32
    } else {
        0.0
    }
}

/// The settings of the craft world.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CraftConfig {
    /// Run the day/night clock and report `is_night`. [default: false; the paper runs
    /// it only in the safety experiment]
    pub clock: bool,
    /// The probability that one of the other three actions happens instead.
    /// [default: 0.0; the paper's world is deterministic]
    pub slip: f64,
}

impl Default for CraftConfig {
    fn default() -> Self {
        CraftConfig {
            clock: false,
            slip: 0.0,
        }
    }
}

impl CraftConfig {
    /// The default settings with the clock on iff the tasks (whose propositions are
    /// `mask`) mention `is_night`.
    pub fn for_tasks(mask: Label) -> CraftConfig {
        CraftConfig {
            clock: mask.contains(IS_NIGHT),
            ..CraftConfig::default()
        }
    }
}

/// An error in the settings of a craft world.
#[derive(Debug, Error, PartialEq)]
pub enum ConfigError {
    /// A slip probability outside [0, 1].
    #[error("slip probability {0} is not in [0, 1]")]
    Slip(f64),
}

/// The craft world on one map: implements [`Env`] and [`Model`].
#[derive(Clone, Debug)]
pub struct CraftWorld {
    map: CraftMap,
    vocab: Vocab,
    config: CraftConfig,
    /// `next[cell * 4 + action]`: the cell after the move.
    next: Vec<u32>,
    /// The label of each cell, without the clock.
    cell_label: Vec<Label>,
    /// The `is_night` bit at each hour (all empty without the clock).
    hour_label: [Label; 24],
    /// The object cells, row-major, as `(row, col)`.
    objects: Vec<(i32, i32)>,
    start: u32,
    cell: u32,
    hour: u8,
    rng: ChaCha8Rng,
}

/// The row and column offsets of the actions up, right, down, left.
const MOVES: [(isize, isize); 4] = [(-1, 0), (0, 1), (1, 0), (0, -1)];

impl CraftWorld {
    /// The number of actions: up, right, down, left.
    pub const NUM_ACTIONS: usize = 4;

    /// The world on `map` with `config`.
    pub fn new(map: CraftMap, config: CraftConfig) -> Result<CraftWorld, ConfigError> {
        if !(0.0..=1.0).contains(&config.slip) {
            return Err(ConfigError::Slip(config.slip));
        }
        let (w, h) = (map.width(), map.height());
        let mut next = Vec::with_capacity(w * h * 4);
        let mut cell_label = Vec::with_capacity(w * h);
        for r in 0..h {
            for c in 0..w {
                for (dr, dc) in MOVES {
                    let (nr, nc) = (r as isize + dr, c as isize + dc);
                    let free =
                        nr >= 0 && nc >= 0 && map.cell(nr as usize, nc as usize) != Cell::Wall;
                    next.push(if free {
                        (nr as usize * w + nc as usize) as u32
                    } else {
                        (r * w + c) as u32
                    });
                }
                cell_label.push(match map.cell(r, c) {
                    Cell::Object(l) => letter_prop(l).map_or(Label::EMPTY, Label::single),
                    _ => Label::EMPTY,
                });
            }
        }
        let mut hour_label = [Label::EMPTY; 24];
        if config.clock {
            for (hour, l) in hour_label.iter_mut().enumerate() {
                if is_night(hour as u8) {
                    *l = Label::single(IS_NIGHT);
                }
            }
        }
        let objects = map
            .objects()
            .map(|(r, c, _)| (r as i32, c as i32))
            .collect();
        let (ar, ac) = map.agent();
        let start = (ar * w + ac) as u32;
        Ok(CraftWorld {
            vocab: vocab(),
            next,
            cell_label,
            hour_label,
            objects,
            start,
            cell: start,
            hour: START_HOUR,
            rng: ChaCha8Rng::seed_from_u64(0),
            config,
            map,
        })
    }

    /// The map.
    pub fn map(&self) -> &CraftMap {
        &self.map
    }

    /// The settings.
    pub fn config(&self) -> CraftConfig {
        self.config
    }

    /// The agent's position as `(row, col)`.
    pub fn position(&self) -> (usize, usize) {
        let w = self.map.width();
        (self.cell as usize / w, self.cell as usize % w)
    }

    /// The hour, when the clock is on.
    pub fn hour(&self) -> Option<u8> {
        self.config.clock.then_some(self.hour)
    }

    /// Every label a state of this world can have, sorted and without repeats (an
    /// alphabet for [`crate::ltl::Alphabet::Labels`]).
    pub fn labels(&self) -> Vec<Label> {
        let mut ls: Vec<Label> = self
            .cell_label
            .iter()
            .flat_map(|&l| [l, l.with(IS_NIGHT)])
            .filter(|l| self.config.clock || !l.contains(IS_NIGHT))
            .collect();
        ls.sort_unstable();
        ls.dedup();
        ls
    }

    /// Puts the agent in the state [`Model`] numbers `s` (its cell, and its hour
    /// with the clock), as if it had walked there; returns false (and changes
    /// nothing) when `s` is out of range.
    pub fn set_state(&mut self, s: usize) -> bool {
        let h = self.hours();
        if s / h >= self.cell_label.len() {
            return false;
        }
        self.cell = (s / h) as u32;
        self.hour = if h == 24 { (s % 24) as u8 } else { START_HOUR };
        true
    }

    #[inline]
    fn hours(&self) -> usize {
        if self.config.clock {
            24
        } else {
            1
        }
    }
}

impl Env for CraftWorld {
    type Action = usize;

    fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    fn action_space(&self) -> crate::env::ActionSpace {
        crate::env::ActionSpace::Discrete(Self::NUM_ACTIONS)
    }

    fn save_state(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        crate::checkpoint::put_json(w, &(self.cell, self.hour, &self.rng))
    }

    fn load_state(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        let (cell, hour, rng): (u32, u8, ChaCha8Rng) = crate::checkpoint::get_json(r)?;
        if cell as usize >= self.cell_label.len() || hour >= 24 {
            return Err(crate::checkpoint::invalid("craft world state out of range"));
        }
        (self.cell, self.hour, self.rng) = (cell, hour, rng);
        Ok(true)
    }

    fn fork(&self) -> anyhow::Result<Self> {
        Ok(self.clone())
    }

    /// The map's width + height, which bounds the distance features.
    fn default_feature_divisor(&self) -> f32 {
        (self.map.width() + self.map.height()) as f32
    }

    fn reset(&mut self, seed: u64) -> Label {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.cell = self.start;
        self.hour = START_HOUR;
        self.label()
    }

    /// Moves the agent; an action of 4 or more leaves it in place (the clock still
    /// advances).
    #[inline]
    fn step(&mut self, action: &usize) -> Step {
        let mut a = *action;
        if self.config.slip > 0.0 && self.rng.random::<f64>() < self.config.slip {
            a = (a + 1 + self.rng.random_range(0..3usize)) % 4;
        }
        if a < 4 {
            self.cell = self.next[self.cell as usize * 4 + a];
        }
        if self.config.clock {
            self.hour = if self.hour == 23 { 0 } else { self.hour + 1 };
        }
        Step {
            label: self.label(),
            terminated: false,
            truncated: false,
        }
    }

    #[inline]
    fn label(&self) -> Label {
        Label(self.cell_label[self.cell as usize].0 | self.hour_label[self.hour as usize].0)
    }

    fn num_features(&self) -> usize {
        self.objects.len() + usize::from(self.config.clock)
    }

    /// Writes as many features as `out` holds room for.
    fn features(&self, out: &mut [f32]) {
        let w = self.map.width();
        let (r, c) = (
            (self.cell as usize / w) as i32,
            (self.cell as usize % w) as i32,
        );
        for (o, &(orow, ocol)) in out.iter_mut().zip(&self.objects) {
            *o = ((orow - r).abs() + (ocol - c).abs()) as f32;
        }
        if self.config.clock {
            if let Some(o) = out.get_mut(self.objects.len()) {
                *o = hours_to_sunset(self.hour);
            }
        }
    }

    fn num_states(&self) -> usize {
        self.cell_label.len() * self.hours()
    }

    #[inline]
    fn state_index(&self) -> usize {
        if self.config.clock {
            self.cell as usize * 24 + self.hour as usize
        } else {
            self.cell as usize
        }
    }

    /// Always false: there are no dead ends in the craft world.
    fn is_dead_end(&self) -> bool {
        false
    }
}

impl Model for CraftWorld {
    fn num_states(&self) -> usize {
        Env::num_states(self)
    }

    fn num_actions(&self) -> usize {
        Self::NUM_ACTIONS
    }

    fn start_state(&self) -> usize {
        let h = self.hours();
        self.start as usize * h + if h == 24 { START_HOUR as usize } else { 0 }
    }

    /// The label of state `s`; empty for an index out of range.
    fn state_label(&self, s: usize) -> Label {
        let h = self.hours();
        let hour = if h == 24 { s % 24 } else { START_HOUR as usize };
        match self.cell_label.get(s / h) {
            Some(l) => Label(l.0 | self.hour_label[hour].0),
            None => Label::EMPTY,
        }
    }

    /// The successors of `a` in `s`; nothing for a state or action out of range.
    fn successors(&self, s: usize, a: usize, out: &mut Vec<(usize, f64)>) {
        let h = self.hours();
        let (cell, hour) = (s / h, s % h);
        if cell >= self.cell_label.len() || a >= 4 {
            return;
        }
        let next_hour = if h == 24 { (hour + 1) % 24 } else { 0 };
        let to = |b: usize| self.next[cell * 4 + b] as usize * h + next_hour;
        let p = self.config.slip;
        let start = out.len();
        for b in 0..4 {
            let q = if b == a { 1.0 - p } else { p / 3.0 };
            if q <= 0.0 {
                continue;
            }
            let t = to(b);
            match out[start..].iter_mut().find(|(u, _)| *u == t) {
                Some((_, w)) => *w += q,
                None => out.push((t, q)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(clock: bool, slip: f64) -> CraftWorld {
        CraftWorld::new(CraftMap::load("0").unwrap(), CraftConfig { clock, slip }).unwrap()
    }

    #[test]
    fn vocab_has_the_paper_order() {
        let v = vocab();
        assert_eq!(v.len(), 10);
        for (i, l) in "abcdefghs".chars().enumerate() {
            assert_eq!(v.lookup(&l.to_string()), Some(Prop(i as u8)));
            assert_eq!(letter_prop(l), Some(Prop(i as u8)));
        }
        assert_eq!(v.lookup("is_night"), Some(IS_NIGHT));
        assert_eq!(v.name(AT_SHELTER), "at_shelter");
    }

    #[test]
    fn successors_merge_and_sum_to_one() {
        let w = world(true, 0.3);
        let mut out = Vec::new();
        for s in [w.start_state(), 0, 21 * 24 + 5] {
            for a in 0..4 {
                out.clear();
                w.successors(s, a, &mut out);
                let total: f64 = out.iter().map(|x| x.1).sum();
                assert!((total - 1.0).abs() < 1e-12);
            }
        }
        let w = world(false, 0.0);
        out.clear();
        w.successors(w.start_state(), 0, &mut out);
        assert_eq!(out, vec![(9 * 21 + 10, 1.0)]);
    }

    #[test]
    fn bad_slip_is_refused() {
        let m = CraftMap::load("0").unwrap();
        let c = CraftConfig {
            clock: false,
            slip: 1.5,
        };
        assert_eq!(CraftWorld::new(m, c).unwrap_err(), ConfigError::Slip(1.5));
    }
}
