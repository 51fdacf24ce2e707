//! The reference that test scores on the zones world are divided by, since exact
//! optima of a continuous world are out of reach.
//!
//! For one task on one layout the reference is computed so:
//!
//! 1. **Orders.** Every sequence of zones `z1 … zk` whose colours satisfy the task
//!    when the robot goes from zone to zone through empty ground: the start's
//!    label, then for each zone the empty label and the zone's colour, progressed
//!    through the task's automaton, end in `true` and never pass `false`. The
//!    search skips a zone whose entry changes nothing and an automaton state met
//!    twice on one sequence, so it is finite.
//! 2. **The shortest chain.** For each sequence, the shortest polyline from the
//!    start through one point of each zone's disc in order (a convex problem,
//!    solved by coordinate descent: each point in turn moves to the best point of
//!    its disc given its neighbours, until a sweep shortens the chain by less
//!    than 1e-13, at most 1000 sweeps).
//! 3. **Avoidance, where it can.** A leg of the chain that crosses a zone whose
//!    colour would falsify the task at that point (entered from the automaton
//!    state of that leg) is replaced by the shortest way around that disc: the
//!    tangent from the leg's start, an arc of the circle, the tangent to the leg's
//!    end (on the shorter side; repeated on the new straight pieces, at most three
//!    times). The entry points stay those of step 2, so this is a good path, not
//!    always the shortest one.
//! 4. **Check.** The path is walked in steps of `MAX_SPEED / 10` (and through each
//!    entry point, nudged 1e-6 into its zone); the labels met are progressed
//!    through the automaton. A path that reaches `true` and never `false` is
//!    *checked*.
//! 5. **Steps and value.** The reference path is the shortest checked path (if no
//!    path is checked, the shortest chain of step 2, which ignores forbidden
//!    zones, and [`Reference::checked`] is false). The robot covers it at
//!    [`MAX_SPEED`] in `T = ⌈L / MAX_SPEED⌉` steps (L its length; a tolerance of
//!    1e-9 steps for rounding), and the reference value is `γ^(T−1)` (1 for
//!    `T = 0`, a task the start satisfies; 0 and no steps when no sequence
//!    satisfies the task).
//!
//! Without forbidden zones no robot does better: its speed never exceeds
//! [`MAX_SPEED`] and it starts at rest, so any run that satisfies the task has
//! visited the discs in one of those orders along a path at least as long as the
//! shortest chain. With avoidance the detour of step 3 may be longer than the best
//! path, so a score above 1 is possible there.
//!
//! [`pursuit`] bounds the optimum from the other side: the fewest steps of a few
//! simple controllers that drive the reference's path on the world's dynamics.

use std::f64::consts::TAU;

use super::{label_at, Layout, ZonesWorld, MAX_SPEED, RESPONSE};
use crate::ltl::{Automaton, Label, StateId};

/// The reference of one task on one layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// The steps `T` (None: no order of zones satisfies the task).
    pub steps: Option<u32>,
    /// The path's length, in plane units.
    pub length: f64,
    /// The zones visited, as indices into the layout's zones.
    pub order: Vec<usize>,
    /// Whether the path was checked to satisfy the task (step 4 of the module's
    /// doc); false when the task needs no zone (the start satisfies it) too.
    pub checked: bool,
    /// Whether a leg goes around a forbidden zone.
    pub detour: bool,
}

impl Reference {
    /// The reference value `γ^(T−1)` (1 for `T = 0`; 0 when unsatisfiable).
    pub fn value(&self, gamma: f64) -> f64 {
        value_of(self.steps, gamma)
    }
}

/// The discounted reward of satisfying a task in `steps` steps, `γ^(steps−1)`
/// (1 for 0 steps; 0 for None, never).
pub fn value_of(steps: Option<u32>, gamma: f64) -> f64 {
    match steps {
        Some(t) => gamma.powi(t.saturating_sub(1) as i32),
        None => 0.0,
    }
}

/// The most zones one order visits.
pub(super) const MAX_ORDER: usize = 12;
/// The most orders examined (the search stops there; orders are found shortest
/// sequence first within each depth).
pub(super) const MAX_ORDERS: usize = 100_000;

/// The reference of the automaton's `task` (a state) on `layout`.
pub fn reference(layout: &Layout, automaton: &Automaton, task: StateId) -> Reference {
    let q0 = start_state(layout, automaton, task);
    let none = Reference {
        steps: None,
        length: 0.0,
        order: Vec::new(),
        checked: false,
        detour: false,
    };
    match q0 {
        Automaton::TRUE => {
            return Reference {
                steps: Some(0),
                ..none
            }
        }
        Automaton::FALSE => return none,
        _ => {}
    }
    // 1. The orders.
    let orders = orders(layout, automaton, q0);
    if orders.is_empty() {
        return none;
    }
    // 2.–4. The chains, their detours, their checks.
    let mut best_checked: Option<(f64, Vec<usize>, bool)> = None;
    let mut best_any: Option<(f64, Vec<usize>)> = None;
    for order in &orders {
        let points = chain(layout, order);
        let length = polyline_length(layout.start, &points);
        if best_any.as_ref().is_none_or(|(l, _)| length < *l) {
            best_any = Some((length, order.clone()));
        }
        if best_checked.as_ref().is_some_and(|(l, _, _)| *l <= length) {
            continue; // a detour only makes it longer
        }
        if let Some((path, detour)) = avoiding_path(layout, automaton, q0, order, &points) {
            let l = path_length(&path);
            if best_checked.as_ref().is_none_or(|(b, _, _)| l < *b)
                && check(layout, automaton, q0, &path)
            {
                best_checked = Some((l, order.clone(), detour));
            }
        }
    }
    let (length, order, checked, detour) = match best_checked {
        Some((l, o, d)) => (l, o, true, d),
        None => {
            let (l, o) = best_any.expect("one order at least");
            (l, o, false, false)
        }
    };
    Reference {
        steps: Some(steps_of(length)),
        length,
        order,
        checked,
        detour,
    }
}

/// The automaton's state once the robot stands at the layout's start: `task`
/// progressed through the start's label (`false` where it has no transition).
pub(super) fn start_state(layout: &Layout, automaton: &Automaton, task: StateId) -> StateId {
    let (sx, sy) = layout.start;
    automaton
        .step(task, label_at(layout, sx, sy))
        .unwrap_or(Automaton::FALSE)
}

/// The orders of step 1 of the module's doc: every sequence of zones (indices
/// into the layout's zones) whose entries, each from empty ground, take the
/// automaton from `q0` to `true` without passing `false`, skipping entries that
/// change nothing and states met twice on one sequence.
pub(super) fn orders(layout: &Layout, automaton: &Automaton, q0: StateId) -> Vec<Vec<usize>> {
    let step = |q: StateId, l: Label| automaton.step(q, l).unwrap_or(Automaton::FALSE);
    let mut orders: Vec<Vec<usize>> = Vec::new();
    let mut stack: Vec<(Vec<usize>, Vec<StateId>)> = vec![(Vec::new(), vec![q0])];
    while let Some((seq, qs)) = stack.pop() {
        if orders.len() >= MAX_ORDERS {
            break;
        }
        let q = *qs.last().expect("a state");
        let out = step(q, Label::EMPTY);
        if out == Automaton::FALSE || seq.len() >= MAX_ORDER {
            continue;
        }
        for (j, z) in layout.zones.iter().enumerate() {
            if seq.last() == Some(&j) {
                continue;
            }
            let inside = step(out, Label::single(z.colour.prop()));
            if inside == Automaton::FALSE {
                continue;
            }
            let mut next = seq.clone();
            next.push(j);
            if inside == Automaton::TRUE {
                orders.push(next);
            } else if !qs.contains(&inside) {
                let mut nqs = qs.clone();
                nqs.push(inside);
                stack.push((next, nqs));
            }
        }
    }
    orders
}

/// The fewest steps in which one of a few simple controllers satisfies the task
/// on the world's own dynamics (start at rest, velocity response
/// [`RESPONSE`]), following the reference's path: a bound from the other side.
///
/// Each controller heads for the next point of the reference path at full
/// command: the path's entry points pulled `depth` into their zones (0.005, 0.02
/// or 0.05), the arcs of its detours sampled a step apart and pushed 0.02 out of
/// the forbidden disc; the next point is taken when the robot is in that zone or
/// within a step of that point. It commands either the direction itself or the
/// command that brings the velocity closest to full speed in that direction
/// (which cancels the velocity across it). Every candidate is a trajectory the
/// world really produces, so the optimum takes at most the steps returned and at
/// least [`Reference::steps`] (without forbidden zones). None when the task is
/// unsatisfiable or no controller satisfies it within `max_steps` (for instance
/// a goal enclosed by a forbidden zone). `r` is the task's [`reference()`].
pub fn pursuit(
    layout: &Layout,
    automaton: &Automaton,
    task: StateId,
    r: &Reference,
    max_steps: u32,
) -> Option<u32> {
    match r.steps {
        None => return None,
        Some(0) => return Some(0),
        Some(_) => {}
    }
    let q0 = start_state(layout, automaton, task);
    let points = chain(layout, &r.order);
    let path = match avoiding_path(layout, automaton, q0, &r.order, &points) {
        Some((path, _)) if r.checked => path,
        _ => points.iter().map(|&p| Piece::Entry(p)).collect(),
    };
    let mut best: Option<u32> = None;
    for depth in [0.005, 0.02, 0.05] {
        let targets = targets(layout, &r.order, &path, depth);
        for matching in [false, true] {
            if let Some(t) = drive(layout, automaton, q0, &targets, matching, max_steps) {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
    }
    best
}

/// A point a pursuing controller heads for.
#[derive(Clone, Copy)]
enum Target {
    /// Taken when the robot is within a step of it.
    Pass([f64; 2]),
    /// Taken when the robot is in the zone (an index into the layout's zones).
    Enter([f64; 2], usize),
}

/// The targets along `path` (the pieces of [`avoiding_path`] for `order`).
fn targets(layout: &Layout, order: &[usize], path: &[Piece], depth: f64) -> Vec<Target> {
    let mut out = Vec::new();
    let mut zones = order.iter();
    for piece in path {
        match *piece {
            // A line ends where an arc or an entry begins, which are targets.
            Piece::Line(..) => {}
            Piece::Arc(c, r, from, turn) => {
                let n = (r * turn.abs() / MAX_SPEED).ceil().max(1.0) as usize;
                let rr = r + 0.02;
                for k in 0..=n {
                    let th = from + turn * k as f64 / n as f64;
                    out.push(Target::Pass([c[0] + rr * th.cos(), c[1] + rr * th.sin()]));
                }
            }
            Piece::Entry(p) => {
                let zi = *zones.next().expect("one entry per zone of the order");
                let z = &layout.zones[zi];
                let d = dist(p, [z.x, z.y]);
                let k = if d > 1e-12 {
                    (d - depth.min(d)) / d
                } else {
                    0.0
                };
                out.push(Target::Enter(
                    [z.x + (p[0] - z.x) * k, z.y + (p[1] - z.y) * k],
                    zi,
                ));
            }
        }
    }
    out
}

/// The steps in which the controller satisfies the task, if it does.
fn drive(
    layout: &Layout,
    automaton: &Automaton,
    q0: StateId,
    targets: &[Target],
    matching: bool,
    max_steps: u32,
) -> Option<u32> {
    let mut world = ZonesWorld::new(layout.clone());
    let mut q = q0;
    let mut i = 0;
    for t in 1..=max_steps {
        let (x, y) = world.position();
        let (vx, vy) = world.velocity();
        let aim = match targets[i.min(targets.len() - 1)] {
            Target::Pass(p) | Target::Enter(p, _) => p,
        };
        let (dx, dy) = (aim[0] - x, aim[1] - y);
        let d = dx.hypot(dy).max(1e-12);
        let (ux, uy) = (dx / d, dy / d);
        let mut a = if matching {
            // The command whose response is closest to full speed along (ux, uy).
            [
                (vx + (MAX_SPEED * ux - vx) / RESPONSE) / MAX_SPEED,
                (vy + (MAX_SPEED * uy - vy) / RESPONSE) / MAX_SPEED,
            ]
        } else {
            [ux, uy]
        };
        let n = a[0].hypot(a[1]);
        if n > 1.0 {
            a = [a[0] / n, a[1] / n];
        }
        let s = world.step(&[a[0] as f32, a[1] as f32]).ok()?;
        q = automaton.step(q, s.label).unwrap_or(Automaton::FALSE);
        match q {
            Automaton::TRUE => return Some(t),
            Automaton::FALSE => return None,
            _ => {}
        }
        let (x, y) = world.position();
        while let Some(target) = targets.get(i) {
            let taken = match *target {
                Target::Pass(p) => dist(p, [x, y]) < MAX_SPEED,
                Target::Enter(_, zi) => layout.zones[zi].contains(x, y),
            };
            if !taken {
                break;
            }
            i += 1;
        }
    }
    None
}

/// The steps to cover `length` at [`MAX_SPEED`], rounded up (within 1e-9 steps).
pub fn steps_of(length: f64) -> u32 {
    (length / MAX_SPEED - 1e-9).ceil().max(0.0) as u32
}

/// The best entry point of each zone of `order`, in order (step 2).
fn chain(layout: &Layout, order: &[usize]) -> Vec<[f64; 2]> {
    let start = [layout.start.0, layout.start.1];
    let discs: Vec<([f64; 2], f64)> = order
        .iter()
        .map(|&i| {
            let z = &layout.zones[i];
            ([z.x, z.y], z.r)
        })
        .collect();
    // Start from the greedy chain: each point the closest of its disc to the last.
    let mut pts: Vec<[f64; 2]> = Vec::with_capacity(discs.len());
    let mut prev = start;
    for &(c, r) in &discs {
        let p = closest_in_disc(prev, c, r);
        pts.push(p);
        prev = p;
    }
    let mut length = polyline_length(layout.start, &pts);
    for _ in 0..1000 {
        for i in 0..pts.len() {
            let a = if i == 0 { start } else { pts[i - 1] };
            let (c, r) = discs[i];
            pts[i] = match pts.get(i + 1) {
                None => closest_in_disc(a, c, r),
                Some(&b) => best_between(a, b, c, r),
            };
        }
        let now = polyline_length(layout.start, &pts);
        let gain = length - now;
        length = now;
        if gain < 1e-13 {
            break;
        }
    }
    pts
}

pub(super) fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The point of the disc `(c, r)` closest to `p`.
fn closest_in_disc(p: [f64; 2], c: [f64; 2], r: f64) -> [f64; 2] {
    let d = dist(p, c);
    if d <= r {
        return p;
    }
    [c[0] + (p[0] - c[0]) * r / d, c[1] + (p[1] - c[1]) * r / d]
}

/// The point `x` of the disc `(c, r)` that minimises `|a − x| + |x − b|`.
fn best_between(a: [f64; 2], b: [f64; 2], c: [f64; 2], r: f64) -> [f64; 2] {
    // The segment a–b meets the disc: its point closest to the centre will do.
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let on = [a[0] + t * dx, a[1] + t * dy];
    if dist(on, c) <= r {
        return on;
    }
    // Else the best point is on the circle: a scan of angles, then golden-section
    // search in the best bracket (the sum is unimodal near its minimum).
    let f = |th: f64| {
        let x = [c[0] + r * th.cos(), c[1] + r * th.sin()];
        dist(a, x) + dist(x, b)
    };
    const SCAN: usize = 36;
    let step = TAU / SCAN as f64;
    let best = (0..SCAN)
        .map(|k| k as f64 * step)
        .min_by(|x, y| f(*x).total_cmp(&f(*y)))
        .unwrap_or(0.0);
    let (mut lo, mut hi) = (best - step, best + step);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let m1 = hi - g * (hi - lo);
        let m2 = lo + g * (hi - lo);
        if f(m1) < f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let th = (lo + hi) / 2.0;
    [c[0] + r * th.cos(), c[1] + r * th.sin()]
}

fn polyline_length(start: (f64, f64), pts: &[[f64; 2]]) -> f64 {
    let mut prev = [start.0, start.1];
    let mut l = 0.0;
    for &p in pts {
        l += dist(prev, p);
        prev = p;
    }
    l
}

/// A piece of a path.
#[derive(Clone, Copy, Debug)]
enum Piece {
    /// A straight segment.
    Line([f64; 2], [f64; 2]),
    /// An arc of the circle `(centre, radius)` from angle `from`, turning by
    /// `turn` radians (signed).
    Arc([f64; 2], f64, f64, f64),
    /// The end of a leg: an entry point, nudged into its zone.
    Entry([f64; 2]),
}

fn path_length(path: &[Piece]) -> f64 {
    path.iter()
        .map(|p| match *p {
            Piece::Line(a, b) => dist(a, b),
            Piece::Arc(_, r, _, turn) => r * turn.abs(),
            Piece::Entry(_) => 0.0,
        })
        .sum()
}

/// The path of step 3: each leg straight, or around the zones it crosses whose
/// colour would falsify the task on that leg. None when a detour is impossible (a
/// leg starts or ends inside a forbidden zone).
fn avoiding_path(
    layout: &Layout,
    automaton: &Automaton,
    q0: StateId,
    order: &[usize],
    points: &[[f64; 2]],
) -> Option<(Vec<Piece>, bool)> {
    let step = |q: StateId, l: Label| automaton.step(q, l).unwrap_or(Automaton::FALSE);
    let mut path = Vec::new();
    let mut detour = false;
    let mut q = q0;
    let mut prev = [layout.start.0, layout.start.1];
    for (&zi, &p) in order.iter().zip(points) {
        let out = step(q, Label::EMPTY);
        let forbidden: Vec<usize> = (0..layout.zones.len())
            .filter(|&j| {
                j != zi
                    && step(out, Label::single(layout.zones[j].colour.prop())) == Automaton::FALSE
            })
            .collect();
        let mut leg = vec![Piece::Line(prev, p)];
        for _ in 0..3 {
            let mut changed = false;
            let mut next = Vec::with_capacity(leg.len() + 2);
            for piece in leg {
                match piece {
                    Piece::Line(a, b) => match first_crossed(layout, &forbidden, a, b) {
                        Some(j) => {
                            let z = &layout.zones[j];
                            next.extend(around(a, b, [z.x, z.y], z.r * (1.0 + 1e-6))?);
                            changed = true;
                        }
                        None => next.push(piece),
                    },
                    other => next.push(other),
                }
            }
            leg = next;
            if !changed {
                break;
            }
            detour = true;
        }
        path.extend(leg);
        path.push(Piece::Entry(nudge(p, &layout.zones[zi])));
        q = step(out, Label::single(layout.zones[zi].colour.prop()));
        prev = p;
    }
    Some((path, detour))
}

fn nudge(p: [f64; 2], z: &super::Zone) -> [f64; 2] {
    let d = dist(p, [z.x, z.y]);
    if d < 1e-12 {
        return p;
    }
    let k = (d - (1e-6f64).min(d)) / d;
    [z.x + (p[0] - z.x) * k, z.y + (p[1] - z.y) * k]
}

/// The forbidden zone the segment a–b enters first (in its interior), if any.
fn first_crossed(layout: &Layout, forbidden: &[usize], a: [f64; 2], b: [f64; 2]) -> Option<usize> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let mut first: Option<(f64, usize)> = None;
    for &j in forbidden {
        let z = &layout.zones[j];
        let t = if len2 > 0.0 {
            (((z.x - a[0]) * dx + (z.y - a[1]) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let closest = [a[0] + t * dx, a[1] + t * dy];
        if dist(closest, [z.x, z.y]) < z.r && first.is_none_or(|(ft, _)| t < ft) {
            first = Some((t, j));
        }
    }
    first.map(|(_, j)| j)
}

/// The shortest way from `a` to `b` around the circle `(c, r)`: tangent, arc,
/// tangent, on the shorter side. None when `a` or `b` is inside the circle.
fn around(a: [f64; 2], b: [f64; 2], c: [f64; 2], r: f64) -> Option<[Piece; 3]> {
    let (da, db) = (dist(a, c), dist(b, c));
    if da <= r || db <= r {
        return None;
    }
    let (ta, tb) = (
        (a[1] - c[1]).atan2(a[0] - c[0]),
        (b[1] - c[1]).atan2(b[0] - c[0]),
    );
    let (aa, ab) = ((r / da).acos(), (r / db).acos());
    let point = |th: f64| [c[0] + r * th.cos(), c[1] + r * th.sin()];
    let mut best: Option<(f64, [Piece; 3])> = None;
    for s in [1.0f64, -1.0] {
        // Going around with sign s: leave a's tangent at ta + s·aa, join b's at tb − s·ab.
        let from = ta + s * aa;
        let to = tb - s * ab;
        let mut turn = s * (to - from);
        turn = turn.rem_euclid(TAU);
        if turn > TAU - 1e-9 {
            turn = 0.0;
        }
        let length = (da * da - r * r).sqrt() + (db * db - r * r).sqrt() + r * turn;
        let pieces = [
            Piece::Line(a, point(from)),
            Piece::Arc(c, r, from, s * turn),
            Piece::Line(point(to), b),
        ];
        if best.as_ref().is_none_or(|(l, _)| length < *l) {
            best = Some((length, pieces));
        }
    }
    best.map(|(_, p)| p)
}

/// Whether walking `path` from the start satisfies the task (step 4).
fn check(layout: &Layout, automaton: &Automaton, q0: StateId, path: &[Piece]) -> bool {
    let h = MAX_SPEED / 10.0;
    let mut q = q0;
    let visit = |x: f64, y: f64, q: &mut StateId| -> bool {
        *q = automaton
            .step(*q, label_at(layout, x, y))
            .unwrap_or(Automaton::FALSE);
        *q != Automaton::FALSE
    };
    for piece in path {
        let ok = match *piece {
            Piece::Line(a, b) => {
                let n = (dist(a, b) / h).ceil().max(1.0) as usize;
                (1..=n).all(|k| {
                    let t = k as f64 / n as f64;
                    visit(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), &mut q)
                })
            }
            Piece::Arc(c, r, from, turn) => {
                let n = (r * turn.abs() / h).ceil().max(1.0) as usize;
                (1..=n).all(|k| {
                    let th = from + turn * k as f64 / n as f64;
                    visit(c[0] + r * th.cos(), c[1] + r * th.sin(), &mut q)
                })
            }
            Piece::Entry(p) => visit(p[0], p[1], &mut q),
        };
        if !ok {
            return false;
        }
        if q == Automaton::TRUE {
            return true;
        }
    }
    q == Automaton::TRUE
}
