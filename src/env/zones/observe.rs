//! The zones world's features: the robot's position and velocity, then the zones
//! seen one of three ways ([`Observation`]).

use serde::{Deserialize, Serialize};

use super::{Layout, COLOURS, FIELD_EXTENT, HALF, MAX_SPEED, MAX_ZONES};

/// The bins of the lidar of each colour ([`Observation::Lidar`]).
pub const LIDAR_BINS: usize = 16;
/// The distance at which the lidar sees nothing: the plane's diagonal, so that
/// every zone on the plane registers.
pub const LIDAR_RANGE: f64 = 2.0 * std::f64::consts::SQRT_2 * HALF;

/// How the features after the robot's own four show the zones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Observation {
    /// For each zone in the layout's order, the offset of its centre from the
    /// robot (`2 · zones` features): exact, and meaningful only while the layout
    /// stays (the pair of features of a zone is known by its index).
    Layout,
    /// For each colour in proposition order, that colour's zones by distance
    /// from the robot, nearest first (ties by the offset, then the radius), each
    /// the offset of its centre (`2 · zones` features). The same for any order
    /// the layout lists its zones in.
    Sorted,
    /// For each colour in proposition order, [`LIDAR_BINS`] bins of direction
    /// (bin `k` covers the angles `[k, k + 1) · 2π / 16` from the `x` axis, in
    /// the plane's frame: the robot has no heading), each the largest
    /// `1 − d / LIDAR_RANGE` over the colour's zones whose centre lies in that
    /// direction at distance `d`, 0 where none does (`64` features).
    Lidar,
}

impl Observation {
    /// The name in settings and in Python: `layout`, `sorted` or `lidar`.
    pub fn name(self) -> &'static str {
        match self {
            Observation::Layout => "layout",
            Observation::Sorted => "sorted",
            Observation::Lidar => "lidar",
        }
    }

    /// The observation of a name ([`Observation::name`]).
    pub fn from_name(s: &str) -> Option<Observation> {
        [Observation::Layout, Observation::Sorted, Observation::Lidar]
            .into_iter()
            .find(|o| o.name() == s)
    }

    /// The observation a world takes where none is named: the layout's order on
    /// a fixed layout (the zones world's features as they always were), the
    /// lidar with a new layout every episode (in a first trial it carried over to
    /// new layouts better than the sorted offsets; see `docs/zones.md`).
    pub fn default_for(fixed_layout: bool) -> Observation {
        if fixed_layout {
            Observation::Layout
        } else {
            Observation::Lidar
        }
    }

    /// The number of features on `layout`.
    pub fn num_features(self, layout: &Layout) -> usize {
        match self {
            Observation::Layout | Observation::Sorted => 4 + 2 * layout.zones.len(),
            Observation::Lidar => 4 + LIDAR_BINS * COLOURS.len(),
        }
    }
}

/// The zones world's settings (`[zones]` in `config.toml`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZonesConfig {
    /// How the features show the zones: `layout`, `sorted` or `lidar`
    /// ([`Observation`]). [default: [`Observation::default_for`] the run's
    /// layout: `layout` on a fixed layout, `lidar` with `map = "random"`]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observation: Option<Observation>,
}

/// The robot's four features: the position, the velocity over the top speed.
fn head(pos: [f64; 2], vel: [f64; 2]) -> [f32; 4] {
    [
        pos[0] as f32,
        pos[1] as f32,
        (vel[0] / MAX_SPEED).clamp(-1.0, 1.0) as f32,
        (vel[1] / MAX_SPEED).clamp(-1.0, 1.0) as f32,
    ]
}

/// Writes the features of the robot at `pos` with velocity `vel` on `layout`
/// into `out`, as many as it holds room for.
#[inline]
pub(super) fn write(
    obs: Observation,
    layout: &Layout,
    pos: [f64; 2],
    vel: [f64; 2],
    out: &mut [f32],
) {
    for (o, v) in out.iter_mut().zip(head(pos, vel)) {
        *o = v;
    }
    let rest = out.get_mut(4..).unwrap_or(&mut []);
    match obs {
        Observation::Layout => by_layout(layout, pos, rest),
        Observation::Sorted => sorted(layout, pos, rest),
        Observation::Lidar => lidar(layout, pos, rest),
    }
}

/// Writes `pairs` into `out` two numbers a pair, as many as it holds room for.
fn put_pairs(out: &mut [f32], pairs: impl Iterator<Item = (f64, f64)>) {
    for (pair, (dx, dy)) in out.chunks_mut(2).zip(pairs) {
        pair[0] = dx as f32;
        if let Some(o) = pair.get_mut(1) {
            *o = dy as f32;
        }
    }
}

fn by_layout(layout: &Layout, pos: [f64; 2], out: &mut [f32]) {
    let (x, y) = (pos[0], pos[1]);
    put_pairs(out, layout.zones.iter().map(|z| (z.x - x, z.y - y)));
}

fn sorted(layout: &Layout, pos: [f64; 2], out: &mut [f32]) {
    let (x, y) = (pos[0], pos[1]);
    // (distance², dx, dy, r) of each zone, grouped by colour, each group sorted.
    let mut keys = [[0.0f64; 4]; MAX_ZONES];
    let mut n = 0;
    for c in 0..COLOURS.len() {
        let first = n;
        for z in layout.zones.iter().filter(|z| z.colour.0 as usize == c) {
            let (dx, dy) = (z.x - x, z.y - y);
            keys[n] = [dx * dx + dy * dy, dx, dy, z.r];
            n += 1;
        }
        keys[first..n].sort_unstable_by(|a, b| {
            a.iter()
                .zip(b)
                .map(|(p, q)| p.total_cmp(q))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
    }
    put_pairs(out, keys[..n].iter().map(|k| (k[1], k[2])));
}

fn lidar(layout: &Layout, pos: [f64; 2], out: &mut [f32]) {
    let (x, y) = (pos[0], pos[1]);
    let n = out.len().min(LIDAR_BINS * COLOURS.len());
    out[..n].fill(0.0);
    let width = std::f64::consts::TAU / LIDAR_BINS as f64;
    for z in &layout.zones {
        let (dx, dy) = (z.x - x, z.y - y);
        let angle = dy.atan2(dx).rem_euclid(std::f64::consts::TAU);
        let bin = ((angle / width) as usize).min(LIDAR_BINS - 1);
        let seen = (1.0 - dx.hypot(dy) / LIDAR_RANGE).max(0.0) as f32;
        if let Some(o) = out.get_mut(z.colour.0 as usize * LIDAR_BINS + bin) {
            *o = o.max(seen);
        }
    }
}

/// The exact range of each feature on `layout` (`fixed`: the layout stays; else
/// any layout of [`Layout::field`] may come): `(low, high)`.
pub(super) fn bounds(obs: Observation, layout: &Layout, fixed: bool) -> (Vec<f32>, Vec<f32>) {
    let mut low = vec![-1.0f32; 4];
    let mut high = vec![1.0f32; 4];
    match obs {
        Observation::Layout => {
            for z in &layout.zones {
                for c in [z.x, z.y] {
                    low.push((c - HALF) as f32);
                    high.push((c + HALF) as f32);
                }
            }
        }
        Observation::Sorted => {
            for c in 0..COLOURS.len() {
                let group: Vec<_> = layout
                    .zones
                    .iter()
                    .filter(|z| z.colour.0 as usize == c)
                    .collect();
                let span = |f: fn(&super::Zone) -> f64| {
                    if fixed {
                        let lo = group.iter().map(|z| f(z)).fold(f64::INFINITY, f64::min);
                        let hi = group.iter().map(|z| f(z)).fold(f64::NEG_INFINITY, f64::max);
                        (lo, hi)
                    } else {
                        (-FIELD_EXTENT, FIELD_EXTENT)
                    }
                };
                let (sx, sy) = (span(|z| z.x), span(|z| z.y));
                for _ in &group {
                    for (lo, hi) in [sx, sy] {
                        low.push((lo - HALF) as f32);
                        high.push((hi + HALF) as f32);
                    }
                }
            }
        }
        Observation::Lidar => {
            low.resize(4 + LIDAR_BINS * COLOURS.len(), 0.0);
            high.resize(4 + LIDAR_BINS * COLOURS.len(), 1.0);
        }
    }
    (low, high)
}
