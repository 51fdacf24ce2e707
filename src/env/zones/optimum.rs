//! The optimum of a task on a layout: the fewest steps in which any run of the
//! world satisfies it, bounded from both sides and, on the built-in tasks, found
//! exactly.
//!
//! The world's dynamics are linear away from the walls. From rest, with commands
//! `a_1 … a_T` (each of length at most 1), the position after step `t` is
//!
//! `p_t = p_0 + MAX_SPEED · Σ_{u ≤ t} (1 − (1 − RESPONSE)^(t−u+1)) · a_u`,
//!
//! so for one order of zones `z_1 … z_k` (step 1 of [`super::reference`]'s doc)
//! and one choice of the steps `t_1 < … < t_k` at which the robot is in them, the
//! question "is there a run with `p_{t_i}` in zone `z_i` for every i?" is a convex
//! feasibility problem: discs of commands, discs of positions, linear maps
//! between. Each such problem is decided in one of two ways:
//!
//! - **Feasible**: projected gradient descent (accelerated) on the squared
//!   distances of the `p_{t_i}` outside their discs finds commands that put each
//!   `p_{t_i}` at least 10⁻⁶ inside its zone. The commands are then run on the
//!   world itself (walls, `f32` actions and all) and the task's automaton checked
//!   on the labels met: a **witness**, so the optimum takes at most `t_k` steps.
//! - **Infeasible**: a certificate from convex duality. For weights `λ_i ≥ 0`
//!   summing to 1 and unit vectors `y_i`, every choice of commands has
//!   `max_i (|p_{t_i} − c_i| − r_i) ≥ Σ_i λ_i (y_i·(p_0 − c_i) − r_i) −
//!   MAX_SPEED · Σ_u |Σ_{i: t_i ≥ u} λ_i w_{t_i−u} y_i|` (w the weights above);
//!   when the right side is positive (above 10⁻⁹), no run puts every `p_{t_i}` in
//!   its closed disc. The weights and vectors are read off the descent's last
//!   iterate (`λ` proportional to the distances outside, `y` their directions),
//!   which makes the bound tight at the penalty's minimum.
//!
//! A problem that neither way settles within the iteration budget is *unknown*.
//! Every order and every choice of steps with `t_k = T` is examined for `T` from
//! a lower bound up: the first `T` with a witness is the upper bound, and the
//! lower bound is the first `T` not proven impossible (every problem of every
//! smaller `T` certified infeasible). They meet unless a problem was unknown.
//!
//! **What the lower bound rests on.** Any run that satisfies the task meets, in
//! the steps where the automaton's state changes, the zones of one of the orders
//! (so that an order's visit steps are distinct); this holds when the zones do
//! not overlap and, in every state an order passes, empty ground changes nothing
//! and staying in a zone changes nothing after entering it. Both are checked; when
//! they fail, no lower bound beyond [`super::reference::Reference::steps`] is
//! claimed (`lower` is that, `certified` false). The walls make the dynamics
//! non-linear (they stop the robot), so the certificate speaks of runs that keep
//! off them; a run that touches a wall before its last zone has a path at least as
//! long as the distances start → zones → wall → zones summed, and when that length
//! needs at least `lower` steps for every order and every place of the wall, no
//! run beats `lower` ([`Optimum::walls_excluded`]).
//!
//! The search's cost grows with the slack between the path-length bound and the
//! optimum; the built-in tasks take well under a second each.

use super::reference::{
    dist, orders, pursuit, reference, start_state, steps_of, Reference, MAX_ORDER, MAX_ORDERS,
};
use super::{Layout, ZonesWorld, HALF, MAX_SPEED, RESPONSE};
use crate::ltl::{Automaton, Label, StateId};

/// The optimum's bounds for one task on one layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Optimum {
    /// No run satisfies the task in fewer steps (among runs that keep off the
    /// walls, unless [`Optimum::walls_excluded`]); 0 when `certified` is false (no
    /// bound claimed); `u32::MAX` when no order of zones satisfies the task.
    pub lower: u32,
    /// The steps of the best witness found (None: none within the steps given, or
    /// the task is unsatisfiable).
    pub upper: Option<u32>,
    /// The witness's commands, one a step (empty when `upper` is None).
    pub actions: Vec<[f32; 2]>,
    /// Whether the lower bound rests on the certificates (see the module's doc).
    pub certified: bool,
    /// Whether touching a wall is proven not to help (see the module's doc).
    pub walls_excluded: bool,
}

impl Optimum {
    /// The optimal steps, when the bounds meet and rest on the certificates.
    pub fn exact(&self) -> Option<u32> {
        (self.certified && self.upper == Some(self.lower)).then_some(self.lower)
    }
}

/// A task's three measures on a layout: the reference (a path-length bound), the
/// pursuit controller's steps (a real run), and the optimum's bounds between.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    /// See [`super::reference::reference`].
    pub reference: Reference,
    /// See [`super::reference::pursuit`].
    pub pursuit: Option<u32>,
    /// See [`optimum`].
    pub optimum: Optimum,
}

impl Bounds {
    /// The steps a test is scored against: the best run known (the optimum where
    /// [`Optimum::exact`]), else the reference's (no run within the steps given).
    pub fn scoring_steps(&self) -> Option<u32> {
        self.optimum.upper.or(self.reference.steps)
    }
}

/// The [`Bounds`] of every task of `automaton` on `layout`, runs of at most
/// `max_steps` steps.
pub fn bounds(layout: &Layout, automaton: &Automaton, max_steps: u32) -> Vec<Bounds> {
    let each = |&t: &StateId| task_bounds(layout, automaton, t, max_steps);
    automaton.tasks().iter().map(each).collect()
}

/// The [`Bounds`] of the automaton `a`'s `task` (a state) on `layout`, runs of
/// at most `max_steps` steps.
pub fn task_bounds(layout: &Layout, a: &Automaton, task: StateId, max_steps: u32) -> Bounds {
    let reference = reference(layout, a, task);
    let pursuit = pursuit(layout, a, task, &reference, max_steps);
    let optimum = optimum(layout, a, task, pursuit, max_steps);
    Bounds {
        reference,
        pursuit,
        optimum,
    }
}

/// The most iterations of the descent on one problem.
const MAX_ITERATIONS: usize = 4000;
/// How often the descent checks for a witness and a certificate.
const CHECK_EVERY: usize = 10;
/// How far inside its zone a witness's position must be.
const INSIDE: f64 = 1e-6;
/// How positive a certificate's bound must be.
const CERTAIN: f64 = 1e-9;
/// The most problems (an order and its visit steps) one task's search examines.
pub const MAX_PROBLEMS: usize = 50_000;

/// The bounds of the automaton's `task` (a state) on `layout`. `known` is the
/// steps of a run already found (the [`super::reference::pursuit`]
/// controller's): the
/// search looks for witnesses of fewer steps, up to `max_steps`, and examines at
/// most [`MAX_PROBLEMS`] problems (then the lower bound is where it stopped).
pub fn optimum(
    layout: &Layout,
    automaton: &Automaton,
    task: StateId,
    known: Option<u32>,
    max_steps: u32,
) -> Optimum {
    let start = [layout.start.0, layout.start.1];
    let q0 = start_state(layout, automaton, task);
    let mut out = Optimum {
        lower: 0,
        upper: known,
        actions: Vec::new(),
        certified: true,
        walls_excluded: true,
    };
    match q0 {
        Automaton::TRUE => {
            out.upper = Some(0);
            return out;
        }
        Automaton::FALSE => {
            out.lower = u32::MAX;
            out.upper = None;
            return out;
        }
        _ => {}
    }
    let orders = orders(layout, automaton, q0);
    if orders.is_empty() {
        out.lower = u32::MAX;
        out.upper = None;
        return out;
    }
    // The orders are all there (the search was not cut short) and cover every run.
    out.certified =
        orders.len() < MAX_ORDERS && !layout.overlaps() && orders_cover_runs(layout, automaton, q0);
    let discs: Vec<Vec<Disc>> = orders.iter().map(|o| order_discs(layout, o)).collect();
    let gaps: Vec<Vec<f64>> = discs.iter().map(|d| disc_gaps(start, d)).collect();
    let first = gaps
        .iter()
        .map(|g| fewest_steps(g.iter().sum()))
        .min()
        .unwrap_or(0)
        .max(1);
    let last = max_steps.min(known.map_or(u32::MAX, |k| k.saturating_sub(1)));
    let search = Search {
        layout,
        automaton,
        task,
        start,
        discs: &discs,
        gaps: &gaps,
    };
    let found = search.run(first, last);
    let mut lower = found.lower;
    if let Some((t, actions)) = found.witness {
        out.upper = Some(t);
        out.actions = actions;
    }
    if let Some(u) = out.upper {
        lower = lower.min(u);
    }
    out.lower = if out.certified { lower } else { 0 };
    out.walls_excluded = discs
        .iter()
        .zip(&gaps)
        .all(|(d, g)| fewest_steps(wall_path(layout, d, g)) >= out.lower);
    out
}

/// A zone as a disc: its centre and radius.
type Disc = ([f64; 2], f64);

/// The discs of an order's zones, in the order's order.
fn order_discs(layout: &Layout, order: &[usize]) -> Vec<Disc> {
    order
        .iter()
        .map(|&i| ([layout.zones[i].x, layout.zones[i].y], layout.zones[i].r))
        .collect()
}

/// The gaps between consecutive discs (the first from the start): lower bounds on
/// the path between visits.
fn disc_gaps(start: [f64; 2], discs: &[Disc]) -> Vec<f64> {
    let mut prev = (start, 0.0);
    discs
        .iter()
        .map(|&(c, r)| {
            let g = (dist(prev.0, c) - prev.1 - r).max(0.0);
            prev = (c, r);
            g
        })
        .collect()
}

/// One task's search over the orders' problems, `T` by `T`.
struct Search<'a> {
    layout: &'a Layout,
    automaton: &'a Automaton,
    task: StateId,
    start: [f64; 2],
    /// Each order's discs.
    discs: &'a [Vec<Disc>],
    /// Each order's gaps ([`disc_gaps`]).
    gaps: &'a [Vec<f64>],
}

/// What the search found.
struct Found {
    /// The first `T` not proven impossible (or where the search stopped).
    lower: u32,
    /// The first witness's steps and commands.
    witness: Option<(u32, Vec<[f32; 2]>)>,
}

/// What one order's problems of one `T` came to.
enum Examined {
    /// A witness of `T` steps, its commands.
    Witness(Vec<[f32; 2]>),
    /// The budget of [`MAX_PROBLEMS`] is spent.
    BudgetSpent,
    /// No witness; `true` when every problem was certified infeasible.
    Settled(bool),
}

impl Search<'_> {
    /// Examines every order's problems with `t_k = T`, for `T` from `first` to
    /// `last`, until a witness is found or the budget is spent.
    fn run(&self, first: u32, last: u32) -> Found {
        let mut lower = first;
        let mut lower_frozen = false;
        let mut problems = 0usize;
        for t in first..=last {
            let mut all_infeasible = true;
            for (d, gap) in self.discs.iter().zip(self.gaps) {
                match self.examine(d, gap, t, &mut problems) {
                    Examined::Witness(actions) => {
                        return Found {
                            lower,
                            witness: Some((t, actions)),
                        }
                    }
                    // The budget is spent: the lower bound stays where it is.
                    Examined::BudgetSpent => {
                        return Found {
                            lower,
                            witness: None,
                        }
                    }
                    Examined::Settled(settled) => all_infeasible &= settled,
                }
            }
            lower_frozen |= !all_infeasible;
            if !lower_frozen {
                lower = t + 1;
            }
        }
        Found {
            lower,
            witness: None,
        }
    }

    /// Solves the problems of one order (`discs`, `gap`) whose last visit is at
    /// step `t`, counting them in `problems`; a feasible one is a witness when its
    /// commands, run on the world, satisfy the task at step `t`.
    fn examine(&self, discs: &[Disc], gap: &[f64], t: u32, problems: &mut usize) -> Examined {
        let mut settled = true;
        let found = for_each_times(gap, t, &mut |times| {
            *problems += 1;
            if *problems > MAX_PROBLEMS {
                settled = false;
                return Some(None);
            }
            match solve(self.start, discs, times) {
                Verdict::Infeasible => None,
                Verdict::Unknown => {
                    settled = false;
                    None
                }
                Verdict::Feasible(a) => {
                    let actions: Vec<[f32; 2]> =
                        a.iter().map(|c| [c[0] as f32, c[1] as f32]).collect();
                    if replay(self.layout, self.automaton, self.task, &actions) == Some(t) {
                        Some(Some(actions))
                    } else {
                        settled = false;
                        None
                    }
                }
            }
        });
        match found {
            Some(Some(actions)) => Examined::Witness(actions),
            Some(None) => Examined::BudgetSpent,
            None => Examined::Settled(settled),
        }
    }
}

/// Whether every run that satisfies the task meets the zones of one of the
/// `orders` at distinct steps where the automaton's state changes: in every state
/// they pass, empty ground keeps the state, and so does staying in a zone.
fn orders_cover_runs(layout: &Layout, automaton: &Automaton, q0: StateId) -> bool {
    let step = |q: StateId, l: Label| automaton.step(q, l).unwrap_or(Automaton::FALSE);
    let idempotent = |q: StateId| {
        step(q, Label::EMPTY) == q
            && layout.zones.iter().all(|z| {
                let l = Label::single(z.colour.prop());
                let once = step(q, l);
                once == Automaton::FALSE || step(once, l) == once
            })
    };
    // Every state reachable from q0 through single-colour and empty labels.
    let mut seen = vec![q0];
    let mut i = 0;
    while let Some(&q) = seen.get(i) {
        i += 1;
        if q == Automaton::TRUE || q == Automaton::FALSE {
            continue;
        }
        if !idempotent(q) {
            return false;
        }
        for z in &layout.zones {
            let n = step(q, Label::single(z.colour.prop()));
            if !seen.contains(&n) {
                seen.push(n);
            }
        }
    }
    // An order passes each state once: no order was cut at MAX_ORDER zones.
    seen.len() <= MAX_ORDER + 2
}

/// The farthest the robot goes in `t` steps from rest: `MAX_SPEED · Σ_{s=1}^{t}
/// (1 − (1 − RESPONSE)^s)` (its speed after s steps is at most that term).
pub fn reach(t: u32) -> f64 {
    let k = 1.0 - RESPONSE;
    let mut sum = 0.0;
    let mut decay = 1.0;
    for _ in 0..t {
        decay *= k;
        sum += 1.0 - decay;
    }
    MAX_SPEED * sum
}

/// The fewest steps whose [`reach`] covers `length` (within 1e-12).
fn fewest_steps(length: f64) -> u32 {
    let mut t = steps_of(length);
    while reach(t) < length - 1e-12 {
        t += 1;
    }
    t
}

/// The shortest a path can be that visits the discs in order (by `gaps`, the
/// distances between consecutive ones) and touches a wall before the last: the
/// wall put in each place in turn, the least. A leg from disc A to a wall to disc
/// B is at least as long as from A to B's mirror image in that wall.
fn wall_path(layout: &Layout, discs: &[Disc], gaps: &[f64]) -> f64 {
    let start = ([layout.start.0, layout.start.1], 0.0);
    let mirrors = |c: [f64; 2]| {
        [
            [2.0 * HALF - c[0], c[1]],
            [-2.0 * HALF - c[0], c[1]],
            [c[0], 2.0 * HALF - c[1]],
            [c[0], -2.0 * HALF - c[1]],
        ]
    };
    let total: f64 = gaps.iter().sum();
    let mut best = f64::INFINITY;
    for i in 0..discs.len() {
        // The wall between the place before disc i (the start or disc i − 1) and disc i.
        let (a, ra) = if i == 0 { start } else { discs[i - 1] };
        let (b, rb) = discs[i];
        let via = mirrors(b)
            .iter()
            .map(|&m| (dist(a, m) - ra - rb).max(0.0))
            .fold(f64::INFINITY, f64::min);
        best = best.min(total - gaps[i] + via.max(gaps[i]));
    }
    best
}

/// Calls `f` with every choice of steps `t_1 < … < t_k = t` that the gaps allow
/// (the path from one visit to the next is at least its gap, and the robot covers
/// at most `MAX_SPEED` a step, at most [`reach`] in the first steps), until `f`
/// returns something.
fn for_each_times<R>(gaps: &[f64], t: u32, f: &mut dyn FnMut(&[u32]) -> Option<R>) -> Option<R> {
    let k = gaps.len();
    // The fewest steps from visit i − 1 to visit i (at least one: distinct steps).
    let between: Vec<u32> = gaps.iter().map(|&g| steps_of(g).max(1)).collect();
    // The fewest steps from the start to visit i.
    let mut prefix = 0.0;
    let earliest: Vec<u32> = gaps
        .iter()
        .map(|&g| {
            prefix += g;
            fewest_steps(prefix).max(1)
        })
        .collect();
    // The latest visit i can be for visit k to be at t.
    let mut latest = vec![t; k];
    for i in (0..k.saturating_sub(1)).rev() {
        latest[i] = latest[i + 1].saturating_sub(between[i + 1]);
    }
    if earliest[k - 1] > t {
        return None;
    }
    let mut times = vec![0u32; k];
    fn go<R>(
        i: usize,
        times: &mut Vec<u32>,
        earliest: &[u32],
        latest: &[u32],
        between: &[u32],
        t: u32,
        f: &mut dyn FnMut(&[u32]) -> Option<R>,
    ) -> Option<R> {
        let k = times.len();
        let lo = if i == 0 {
            earliest[0]
        } else {
            earliest[i].max(times[i - 1] + between[i])
        };
        let hi = if i == k - 1 { t } else { latest[i] };
        let lo = if i == k - 1 { lo.max(t) } else { lo };
        for ti in lo..=hi {
            times[i] = ti;
            let r = if i == k - 1 {
                f(times)
            } else {
                go(i + 1, times, earliest, latest, between, t, f)
            };
            if r.is_some() {
                return r;
            }
        }
        None
    }
    go(0, &mut times, &earliest, &latest, &between, t, f)
}

/// What the descent found for one order and one choice of steps.
enum Verdict {
    /// Commands that put every visit inside its zone (in the linear model).
    Feasible(Vec<[f64; 2]>),
    /// A certificate that no commands do.
    Infeasible,
    /// Neither within the budget.
    Unknown,
}

/// Decides whether commands exist that put the position after step `times[i]` in
/// disc `discs[i]` for every i (see the module's doc).
fn solve(start: [f64; 2], discs: &[Disc], times: &[u32]) -> Verdict {
    let k = discs.len();
    let n = *times.last().expect("one visit at least") as usize;
    let w = visit_weights(times, n);
    let lipschitz: f64 = w
        .iter()
        .map(|wi| wi.iter().map(|x| x * x).sum::<f64>())
        .sum();
    let step_size = 1.0 / lipschitz.max(1e-300);
    let mut x = first_commands(start, discs, times, n);
    let mut y = x.clone();
    let mut theta = 1.0f64;
    let mut pos = vec![[0.0f64; 2]; k];
    let mut grad = vec![[0.0f64; 2]; n];
    let mut last_penalty = f64::INFINITY;
    for it in 0..MAX_ITERATIONS {
        if it % CHECK_EVERY == 0 {
            positions(start, &w, &x, &mut pos);
            let penalty = match check(start, discs, &w, &pos) {
                Checked::Inside => return Verdict::Feasible(x),
                Checked::Certified => return Verdict::Infeasible,
                Checked::Outside(penalty) => penalty,
            };
            if penalty > last_penalty {
                // Restart the momentum when it stops helping.
                y.clone_from(&x);
                theta = 1.0;
            }
            last_penalty = penalty;
        }
        positions(start, &w, &y, &mut pos);
        penalty_gradient(discs, &w, &pos, &mut grad);
        let theta_next = (1.0 + (1.0 + 4.0 * theta * theta).sqrt()) / 2.0;
        let momentum = (theta - 1.0) / theta_next;
        for ((xu, yu), g) in x.iter_mut().zip(y.iter_mut()).zip(&grad) {
            let next = project([yu[0] - step_size * g[0], yu[1] - step_size * g[1]]);
            *yu = [
                next[0] + momentum * (next[0] - xu[0]),
                next[1] + momentum * (next[1] - xu[1]),
            ];
            *xu = next;
        }
        theta = theta_next;
    }
    Verdict::Unknown
}

/// `w[i][u]`: the weight of command u (step u + 1) in the position after
/// `times[i]`, for commands `0..n`.
fn visit_weights(times: &[u32], n: usize) -> Vec<Vec<f64>> {
    let keep = 1.0 - RESPONSE;
    times
        .iter()
        .map(|&ti| {
            (0..n)
                .map(|u| {
                    if u < ti as usize {
                        MAX_SPEED * (1.0 - keep.powi((ti as usize - u) as i32))
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect()
}

/// The descent's first iterate: each command heads for its visit's zone from the
/// last one's centre.
fn first_commands(start: [f64; 2], discs: &[Disc], times: &[u32], n: usize) -> Vec<[f64; 2]> {
    let k = discs.len();
    (0..n)
        .map(|u| {
            let i = times
                .iter()
                .position(|&ti| u < ti as usize)
                .unwrap_or(k - 1);
            let from = if i == 0 { start } else { discs[i - 1].0 };
            unit([discs[i].0[0] - from[0], discs[i].0[1] - from[1]])
        })
        .collect()
}

/// The positions at the visits of commands `a`, by the weights `w`, into `pos`.
fn positions(start: [f64; 2], w: &[Vec<f64>], a: &[[f64; 2]], pos: &mut [[f64; 2]]) {
    for (p, wi) in pos.iter_mut().zip(w) {
        *p = start;
        for (au, &wu) in a.iter().zip(wi) {
            p[0] += wu * au[0];
            p[1] += wu * au[1];
        }
    }
}

/// What the check of an iterate's positions found.
enum Checked {
    /// Every visit at least [`INSIDE`] inside its zone.
    Inside,
    /// The [`certificate`] proves no commands reach every disc.
    Certified,
    /// Neither; the squared distances outside the shrunk discs, summed.
    Outside(f64),
}

/// Checks the positions `pos` of an iterate for a witness and a certificate.
fn check(start: [f64; 2], discs: &[Disc], w: &[Vec<f64>], pos: &[[f64; 2]]) -> Checked {
    let mut inside = true;
    let mut penalty = 0.0;
    for (p, &(c, r)) in pos.iter().zip(discs) {
        let d = dist(*p, c);
        inside &= d <= r - INSIDE;
        penalty += (d - (r - INSIDE)).max(0.0).powi(2);
    }
    if inside {
        return Checked::Inside;
    }
    if certificate(start, discs, w, pos) > CERTAIN {
        return Checked::Certified;
    }
    Checked::Outside(penalty)
}

/// The gradient, with respect to the commands, of half the squared distances of
/// the positions `pos` outside their shrunk discs, into `grad`.
fn penalty_gradient(discs: &[Disc], w: &[Vec<f64>], pos: &[[f64; 2]], grad: &mut [[f64; 2]]) {
    for g in grad.iter_mut() {
        *g = [0.0; 2];
    }
    for ((p, &(c, r)), wi) in pos.iter().zip(discs).zip(w) {
        let d = dist(*p, c);
        let e = d - (r - INSIDE);
        if e <= 0.0 || d <= 0.0 {
            continue;
        }
        let (gx, gy) = (e * (p[0] - c[0]) / d, e * (p[1] - c[1]) / d);
        for (g, &wu) in grad.iter_mut().zip(wi) {
            g[0] += wu * gx;
            g[1] += wu * gy;
        }
    }
}

/// The duality bound of the module's doc at the positions `pos` of an iterate:
/// positive means no commands put every visit in its closed disc.
fn certificate(start: [f64; 2], discs: &[Disc], w: &[Vec<f64>], pos: &[[f64; 2]]) -> f64 {
    let mut lambda: Vec<f64> = pos
        .iter()
        .zip(discs)
        .map(|(p, &(c, r))| (dist(*p, c) - r).max(0.0))
        .collect();
    let total: f64 = lambda.iter().sum();
    if total <= 0.0 {
        return f64::NEG_INFINITY;
    }
    for l in &mut lambda {
        *l /= total;
    }
    let ys: Vec<[f64; 2]> = pos
        .iter()
        .zip(discs)
        .map(|(p, &(c, _))| unit([p[0] - c[0], p[1] - c[1]]))
        .collect();
    let mut bound = 0.0;
    for ((&l, y), &(c, r)) in lambda.iter().zip(&ys).zip(discs) {
        bound += l * (y[0] * (start[0] - c[0]) + y[1] * (start[1] - c[1]) - r);
    }
    let n = w.first().map_or(0, Vec::len);
    for u in 0..n {
        let mut s = [0.0f64; 2];
        for ((&l, y), wi) in lambda.iter().zip(&ys).zip(w) {
            s[0] += l * wi[u] * y[0];
            s[1] += l * wi[u] * y[1];
        }
        bound -= s[0].hypot(s[1]);
    }
    bound
}

/// Runs `actions` on the world from the layout's start: the step at which the
/// automaton's `task` becomes true (None: never, or false first).
pub fn replay(
    layout: &Layout,
    automaton: &Automaton,
    task: StateId,
    actions: &[[f32; 2]],
) -> Option<u32> {
    let mut world = ZonesWorld::new(layout.clone());
    let mut q = start_state(layout, automaton, task);
    for (t, a) in actions.iter().enumerate() {
        let s = world.step(a).ok()?;
        q = automaton.step(q, s.label).unwrap_or(Automaton::FALSE);
        match q {
            Automaton::TRUE => return Some(t as u32 + 1),
            Automaton::FALSE => return None,
            _ => {}
        }
    }
    None
}

fn unit(v: [f64; 2]) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    if n > 0.0 {
        [v[0] / n, v[1] / n]
    } else {
        [1.0, 0.0]
    }
}

fn project(a: [f64; 2]) -> [f64; 2] {
    let n = a[0].hypot(a[1]);
    if n > 1.0 {
        [a[0] / n, a[1] / n]
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The positions after each step of `a`, stepped one at a time as the world
    /// does (no walls), not by the closed form the solver uses.
    fn stepped(start: [f64; 2], a: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let (mut p, mut v) = (start, [0.0f64; 2]);
        a.iter()
            .map(|c| {
                for i in 0..2 {
                    v[i] += RESPONSE * (MAX_SPEED * c[i] - v[i]);
                    p[i] += v[i];
                }
                p
            })
            .collect()
    }

    #[test]
    fn every_verdict_is_true_of_the_dynamics() {
        // Random problems of two or three discs: a feasible verdict's commands put
        // each visit inside its disc when stepped; after an infeasible one no
        // command sequence tried (random, and full speed at each disc in turn)
        // does. Both verdicts occur.
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (mut feasible, mut infeasible) = (0, 0);
        for _ in 0..300 {
            let k = rng.random_range(2..=3);
            let discs: Vec<([f64; 2], f64)> = (0..k)
                .map(|_| {
                    let c = [rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8)];
                    (c, rng.random_range(0.05..0.25))
                })
                .collect();
            let mut times: Vec<u32> = (0..k).map(|_| rng.random_range(1..25)).collect();
            times.sort_unstable();
            times.dedup();
            if times.len() < k {
                continue;
            }
            let n = *times.last().unwrap() as usize;
            let inside = |a: &[[f64; 2]], slack: f64| {
                let p = stepped([0.0, 0.0], a);
                times
                    .iter()
                    .zip(&discs)
                    .all(|(&t, &(c, r))| dist(p[t as usize - 1], c) <= r + slack)
            };
            match solve([0.0, 0.0], &discs, &times) {
                Verdict::Feasible(a) => {
                    feasible += 1;
                    assert!(a.iter().all(|c| c[0].hypot(c[1]) <= 1.0 + 1e-12));
                    assert!(inside(&a, -INSIDE / 2.0), "{discs:?} {times:?}");
                }
                Verdict::Infeasible => {
                    infeasible += 1;
                    for _ in 0..200 {
                        let a: Vec<[f64; 2]> = (0..n)
                            .map(|_| {
                                project([rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)])
                            })
                            .collect();
                        assert!(!inside(&a, 0.0), "{discs:?} {times:?}");
                    }
                    let greedy: Vec<[f64; 2]> = (0..n)
                        .map(|u| {
                            let i = times.iter().position(|&t| u < t as usize).unwrap();
                            let from = if i == 0 { [0.0, 0.0] } else { discs[i - 1].0 };
                            unit([discs[i].0[0] - from[0], discs[i].0[1] - from[1]])
                        })
                        .collect();
                    assert!(!inside(&greedy, 0.0), "{discs:?} {times:?}");
                }
                Verdict::Unknown => {}
            }
        }
        assert!(feasible > 20 && infeasible > 20, "{feasible} {infeasible}");
    }
}
