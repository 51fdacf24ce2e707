//! The zones world: a point robot on a bounded plane among coloured circular zones.
//!
//! ## Description
//! The plane is the square `[-1, 1] × [-1, 1]`, enclosed by walls. Circular zones,
//! each red, green, blue or yellow (several of a colour allowed), lie on it; a
//! [`Layout`] places them and the robot's start (built-in layouts `0`–`3`, random
//! ones by seed, or a layout file). The robot's position and velocity are the
//! state; the task, a co-safe LTL formula over the colours, says which zones to
//! reach, in which order, and which to avoid.
//!
//! [`ZonesWorld::new`] keeps one layout for every episode;
//! [`ZonesWorld::with_random_layouts`] draws a new one at every episode from the
//! episode's seed ([`Layout::field`]: the field's eight zones, scaled to this
//! plane).
//!
//! ## Actions
//! A velocity command `a ∈ [-1, 1]²` (two `f32`), in units of [`MAX_SPEED`]. A
//! command longer than 1 is scaled to length 1 (so the robot is no faster on a
//! diagonal); components outside `[-1, 1]` are clamped first. A NaN or infinite
//! component, or an action of another length than 2, is an error
//! ([`ActionError`]), never clamped.
//!
//! ## Dynamics
//! One step is one unit of time. The velocity moves a fraction [`RESPONSE`] of the
//! way to the command, then the position moves by the new velocity:
//! `v ← v + RESPONSE · (MAX_SPEED · a − v)`, `p ← p + v`. A coordinate that leaves
//! the plane is put back on its edge and that component of the velocity set to 0
//! (the walls stop the robot). The speed never exceeds [`MAX_SPEED`]. There is no
//! noise: the same actions give the same trajectory.
//!
//! ## Observation
//! The label: the colours of the zones whose interior holds the robot. Features
//! (`f32`, [`ZonesWorld::num_features`]): the position `x, y` (in `[-1, 1]`), the
//! velocity over [`MAX_SPEED`] (in `[-1, 1]`; clamped there against rounding),
//! then the zones as the world's [`Observation`] shows them. By default
//! ([`Observation::default_for`]), on a fixed layout, for each zone in the
//! layout's order the offset of its centre from the robot, `cx − x`, `cy − y`
//! (in `[-2, 2]`; `4 + 2 · zones` features): the zone of each feature pair never
//! changes and its colour is known from its index, and the offsets are exact and
//! cost four flops a zone. With a new layout every episode the layout's order
//! means nothing, so the default there is [`Observation::Lidar`]: for each colour
//! 16 bins of direction, the same for any order of the zones
//! ([`Observation::Sorted`], each colour's zones by distance, is the other
//! choice).
//!
//! ## Starting state
//! The layout's start, at rest; with a new layout every episode, the start of
//! the layout of the episode's seed.
//!
//! ## Reward
//! None from the environment: the reward comes from the task.
//!
//! ## Episode end
//! The world never terminates by itself. On a fixed layout it never truncates
//! either; with a new layout every episode it truncates the episode on its
//! [`RANDOM_TIME_LIMIT`]th step (100), so that training sees a new layout at
//! least that often.
//!
//! ```
//! use lpopl::env::zones::{Layout, ZonesWorld, RED};
//!
//! let mut world = ZonesWorld::new(Layout::load("0").unwrap());
//! world.reset(0);
//! // Layout 0 starts at the centre; a red zone is up and to the right.
//! let mut step = world.step(&[1.0, 1.0]).unwrap();
//! for _ in 0..20 {
//!     if step.label.contains(RED) {
//!         break;
//!     }
//!     step = world.step(&[1.0, 1.0]).unwrap();
//! }
//! assert!(step.label.contains(RED));
//! ```

mod layout;
mod observe;
pub mod optimum;
pub mod reference;
mod render;

use thiserror::Error;

pub use layout::{
    Layout, LayoutError, Zone, BUILTIN, FIELD_EXTENT, FIELD_RADIUS, FIELD_SCALE, MAX_ZONES,
};
pub use observe::{Observation, ZonesConfig, LIDAR_BINS, LIDAR_RANGE};
pub use render::{draw, draw_path};

use super::{ActionSpace, Env, Step};
use crate::ltl::{Label, Prop, Vocab};

/// Half the side of the plane: it is `[-HALF, HALF]²`.
pub const HALF: f64 = 1.0;
/// The fastest the robot moves, in plane units a step (the command's unit).
pub const MAX_SPEED: f64 = 0.1;
/// The fraction of the way from the velocity to the command that one step goes.
pub const RESPONSE: f64 = 0.75;
/// The number of action components.
pub const ACTION_DIM: usize = 2;
/// The step on which a world with a new layout every episode truncates the
/// episode: a test episode's default limit (`train.test_steps`), four times the
/// longest optimum of the field's tasks on its layouts.
pub const RANDOM_TIME_LIMIT: u32 = 100;

/// The colour names, in proposition order.
pub const COLOURS: [&str; 4] = ["red", "green", "blue", "yellow"];

/// `red`, alias `r`.
pub const RED: Prop = Prop(0);
/// `green`, alias `g`.
pub const GREEN: Prop = Prop(1);
/// `blue`, alias `b`.
pub const BLUE: Prop = Prop(2);
/// `yellow`, alias `y`.
pub const YELLOW: Prop = Prop(3);

/// A zone's colour: its proposition's index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Colour(pub u8);

impl Colour {
    /// The colour of a name (`red`, …) or one-letter alias (`r`, …).
    pub fn from_name(s: &str) -> Option<Colour> {
        COLOURS
            .iter()
            .position(|&c| c == s || (s.len() == 1 && c.starts_with(s)))
            .map(|i| Colour(i as u8))
    }

    /// The colour's name.
    pub fn name(self) -> &'static str {
        COLOURS[self.0 as usize]
    }

    /// The colour's proposition.
    pub fn prop(self) -> Prop {
        Prop(self.0)
    }
}

/// The zones world's propositions, in index order: red (r), green (g), blue (b),
/// yellow (y).
pub fn vocab() -> Vocab {
    let mut v = Vocab::new();
    for name in COLOURS {
        // The names are valid and distinct: adding cannot fail.
        let _ = v.add(name, name.chars().next());
    }
    v
}

/// A bad action.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ActionError {
    /// Not two components.
    #[error("a zones action has {ACTION_DIM} components (a velocity command), not {0}")]
    Length(usize),
    /// A NaN or infinite component.
    #[error("action component {index} is {value}: a zones action must be finite")]
    NotFinite {
        /// The component.
        index: usize,
        /// Its value.
        value: f32,
    },
}

/// `Observation::Layout` asked of a world whose layout changes every episode.
#[derive(Clone, Debug, Error, PartialEq)]
#[error(
    "observation \"layout\" lists the zones in the layout's order, which means nothing when \
     the layout changes every episode: use \"sorted\" or \"lidar\""
)]
pub struct LayoutOrderError;

/// The zones world on one layout, or on a new one every episode.
#[derive(Clone, Debug)]
pub struct ZonesWorld {
    layout: Layout,
    /// Whether the layout stays for every episode.
    fixed: bool,
    observation: Observation,
    vocab: Vocab,
    pos: [f64; 2],
    vel: [f64; 2],
    /// The steps taken in the episode (counted with a new layout every episode).
    steps: u32,
    /// The error of the last step through [`crate::env::Env`], if it failed.
    error: Option<ActionError>,
}

impl ZonesWorld {
    /// The world on `layout` for every episode, the robot at its start, at rest;
    /// the features of [`Observation::Layout`].
    pub fn new(layout: Layout) -> ZonesWorld {
        let (x, y) = layout.start;
        ZonesWorld {
            layout,
            fixed: true,
            observation: Observation::Layout,
            vocab: vocab(),
            pos: [x, y],
            vel: [0.0; 2],
            steps: 0,
            error: None,
        }
    }

    /// The world with a new layout at every episode: a reset with seed `s` puts
    /// the robot at the start of [`Layout::field`]`(s)`, at rest. Before the
    /// first reset the layout is that of seed 0. The features of
    /// [`Observation::Lidar`].
    pub fn with_random_layouts() -> ZonesWorld {
        ZonesWorld {
            fixed: false,
            observation: Observation::Lidar,
            ..ZonesWorld::new(Layout::field(0))
        }
    }

    /// The world with the features of `observation`; refuses
    /// [`Observation::Layout`] when the layout changes every episode.
    pub fn with_observation(
        self,
        observation: Observation,
    ) -> Result<ZonesWorld, LayoutOrderError> {
        if !self.fixed && observation == Observation::Layout {
            return Err(LayoutOrderError);
        }
        Ok(ZonesWorld {
            observation,
            ..self
        })
    }

    /// The layout (with a new one every episode, the last reset's).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Whether the layout is the same at every episode ([`ZonesWorld::new`]).
    pub fn fixed_layout(&self) -> bool {
        self.fixed
    }

    /// How the features show the zones.
    pub fn observation(&self) -> Observation {
        self.observation
    }

    /// The propositions.
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// The robot's position `(x, y)`.
    pub fn position(&self) -> (f64, f64) {
        (self.pos[0], self.pos[1])
    }

    /// The robot's velocity `(vx, vy)`, in plane units a step.
    pub fn velocity(&self) -> (f64, f64) {
        (self.vel[0], self.vel[1])
    }

    /// The bounds of each action component: `[-1, 1]`.
    pub fn action_bounds(&self) -> ([f32; ACTION_DIM], [f32; ACTION_DIM]) {
        ([-1.0; ACTION_DIM], [1.0; ACTION_DIM])
    }

    /// The robot back at the start, at rest; with a new layout every episode, on
    /// the layout of `seed` ([`Layout::field`]). On a fixed layout there is no
    /// randomness in the world, so `seed` changes nothing (it is there for the
    /// `Env` contract). Returns the start's label.
    pub fn reset(&mut self, seed: u64) -> Label {
        if !self.fixed {
            self.layout = Layout::field(seed);
        }
        let (x, y) = self.layout.start;
        self.pos = [x, y];
        self.vel = [0.0; 2];
        self.steps = 0;
        self.error = None;
        self.label()
    }

    /// One step with the velocity command `action` (see the module's doc). On a bad
    /// action nothing moves. With a new layout every episode, the step is
    /// truncated from the [`RANDOM_TIME_LIMIT`]th of the episode on.
    #[inline]
    pub fn step(&mut self, action: &[f32]) -> Result<Step, ActionError> {
        if action.len() != ACTION_DIM {
            return Err(ActionError::Length(action.len()));
        }
        let mut cmd = [0.0f64; ACTION_DIM];
        for (i, (&a, c)) in action.iter().zip(&mut cmd).enumerate() {
            if !a.is_finite() {
                return Err(ActionError::NotFinite { index: i, value: a });
            }
            *c = f64::from(a).clamp(-1.0, 1.0);
        }
        let norm = cmd[0].hypot(cmd[1]);
        if norm > 1.0 {
            cmd[0] /= norm;
            cmd[1] /= norm;
        }
        for (i, &c) in cmd.iter().enumerate() {
            self.vel[i] += RESPONSE * (MAX_SPEED * c - self.vel[i]);
            let p = self.pos[i] + self.vel[i];
            if !(-HALF..=HALF).contains(&p) {
                self.pos[i] = p.clamp(-HALF, HALF);
                self.vel[i] = 0.0;
            } else {
                self.pos[i] = p;
            }
        }
        let truncated = !self.fixed && {
            self.steps = self.steps.saturating_add(1);
            self.steps >= RANDOM_TIME_LIMIT
        };
        Ok(Step {
            label: self.label(),
            terminated: false,
            truncated,
        })
    }

    /// The colours of the zones the robot is in.
    #[inline]
    pub fn label(&self) -> Label {
        label_at(&self.layout, self.pos[0], self.pos[1])
    }

    /// The length of the feature vector: `4 + 2 · zones`, or `4 + 64` with
    /// [`Observation::Lidar`] (the same for every layout of
    /// [`Layout::field`]: 20 or 68).
    pub fn num_features(&self) -> usize {
        self.observation.num_features(&self.layout)
    }

    /// Writes the features (see the module's doc) into `out`, as many as it holds
    /// room for.
    #[inline]
    pub fn features(&self, out: &mut [f32]) {
        observe::write(self.observation, &self.layout, self.pos, self.vel, out);
    }

    /// The exact range of each feature: `(low, high)`; with a new layout every
    /// episode, the range over every layout of [`Layout::field`].
    pub fn feature_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        observe::bounds(self.observation, &self.layout, self.fixed)
    }

    /// A second world like this one, in the same state.
    pub fn fork(&self) -> ZonesWorld {
        self.clone()
    }

    /// Every label a state can have, sorted: without overlapping zones the empty
    /// label and each colour of the layout alone (exact); with overlaps, every
    /// subset of the layout's colours (a superset of those that occur).
    pub fn labels(&self) -> Vec<Label> {
        let colours = self
            .layout
            .zones
            .iter()
            .fold(0u64, |m, z| m | Label::single(z.colour.prop()).0);
        let mut ls: Vec<Label> = if self.layout.overlaps() {
            (0..=colours)
                .filter(|s| s & !colours == 0)
                .map(Label)
                .collect()
        } else {
            std::iter::once(Label::EMPTY)
                .chain(Label(colours).props().map(Label::single))
                .collect()
        };
        ls.sort_unstable();
        ls.dedup();
        ls
    }

    /// Writes the robot's state (position and velocity, bit for bit); with a new
    /// layout every episode, then the layout (in the file format) and the steps
    /// of the episode.
    pub fn save_state(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        crate::checkpoint::put_f64s(w, &[self.pos[0], self.pos[1], self.vel[0], self.vel[1]])?;
        if !self.fixed {
            crate::checkpoint::put_json(w, &(self.layout.to_string(), self.steps))?;
        }
        Ok(())
    }

    /// Restores a state written by [`ZonesWorld::save_state`]; refuses one off the
    /// plane or faster than [`MAX_SPEED`].
    pub fn load_state(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        let mut s = [0.0f64; 4];
        crate::checkpoint::get_f64s_into(r, &mut s)?;
        let layout = if self.fixed {
            None
        } else {
            let (text, steps): (String, u32) = crate::checkpoint::get_json(r)?;
            let l = Layout::parse("saved state", &text)
                .map_err(|e| crate::checkpoint::invalid(format!("zones world state: {e}")))?;
            Some((l, steps))
        };
        let on_plane = s[..2].iter().all(|p| (-HALF..=HALF).contains(p));
        let speed_ok = s[2].hypot(s[3]) <= MAX_SPEED * (1.0 + 1e-9);
        if !on_plane || !speed_ok {
            return Err(crate::checkpoint::invalid(
                "zones world state off the plane or too fast",
            ));
        }
        if let Some((l, steps)) = layout {
            (self.layout, self.steps) = (l, steps);
        }
        self.pos = [s[0], s[1]];
        self.vel = [s[2], s[3]];
        Ok(true)
    }

    /// The error of the last step taken through [`crate::env::Env`], if it failed.
    pub fn take_error(&mut self) -> Option<ActionError> {
        self.error.take()
    }
}

/// The zones world as an environment: each method forwards to the inherent one
/// of the same name. A bad action ([`ActionError`]) moves nothing; the step then
/// reports `terminated`, and [`Env::take_error`] hands the error to the training
/// loop, which stops with it before it learns from the step.
impl Env for ZonesWorld {
    type Action = Vec<f32>;

    fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// A box of 2 dimensions, each `[-1, 1]`.
    fn action_space(&self) -> ActionSpace {
        let (low, high) = self.action_bounds();
        ActionSpace::Box {
            low: low.to_vec(),
            high: high.to_vec(),
        }
    }

    fn reset(&mut self, seed: u64) -> Label {
        ZonesWorld::reset(self, seed)
    }

    #[inline]
    fn step(&mut self, action: &Vec<f32>) -> Step {
        match ZonesWorld::step(self, action) {
            Ok(step) => step,
            Err(e) => {
                self.error = Some(e);
                Step {
                    label: self.label(),
                    terminated: true,
                    truncated: false,
                }
            }
        }
    }

    fn label(&self) -> Label {
        ZonesWorld::label(self)
    }

    fn num_features(&self) -> usize {
        ZonesWorld::num_features(self)
    }

    fn features(&self, out: &mut [f32]) {
        ZonesWorld::features(self, out)
    }

    /// 1: the world's states are not enumerated (no tabular learner takes it).
    fn num_states(&self) -> usize {
        1
    }

    /// 0 (see [`Env::num_states`]).
    fn state_index(&self) -> usize {
        0
    }

    /// Always false: the robot can always move on.
    fn is_dead_end(&self) -> bool {
        false
    }

    fn fork(&self) -> anyhow::Result<Self> {
        Ok(ZonesWorld::fork(self))
    }

    fn take_error(&mut self) -> Option<anyhow::Error> {
        ZonesWorld::take_error(self).map(anyhow::Error::new)
    }

    fn save_state(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        ZonesWorld::save_state(self, w)
    }

    fn load_state(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<bool> {
        ZonesWorld::load_state(self, r)
    }
}

/// The colours of the zones of `layout` that hold the point `(x, y)`.
#[inline]
pub fn label_at(layout: &Layout, x: f64, y: f64) -> Label {
    let mut bits = 0u64;
    for z in &layout.zones {
        if z.contains(x, y) {
            bits |= 1 << z.colour.0;
        }
    }
    Label(bits)
}

#[cfg(test)]
mod tests;
