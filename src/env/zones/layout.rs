//! Layouts of the zones world: the built-in ones, random ones by seed (two
//! generators: [`Layout::random`] and the field's, [`Layout::field`]), and the
//! layout file format.
//!
//! A layout file holds one item a line; `#` starts a comment, blank lines are
//! skipped:
//!
//! ```text
//! start X Y              # the robot's start (exactly one)
//! zone COLOUR X Y R      # a circular zone: colour, centre, radius (one or more)
//! ```
//!
//! Coordinates are in the plane's units: the plane is the square
//! `[-1, 1] × [-1, 1]` (`x` to the right, `y` up); a zone's centre must lie in it
//! and its radius in `(0, 1]`. Zones may overlap in a file (the robot then stands in
//! several at once); the built-in and the random layouts never overlap.

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use super::{Colour, COLOURS, HALF};

/// The built-in layouts, numbered from 0, in the file format.
pub const BUILTIN: [&str; 4] = [
    include_str!("../../../layouts/0.zones"),
    include_str!("../../../layouts/1.zones"),
    include_str!("../../../layouts/2.zones"),
    include_str!("../../../layouts/3.zones"),
];

/// The most zones a layout may hold.
pub const MAX_ZONES: usize = 64;

/// The field's zone world in this plane's units: its walls, at `±3.3`, are the
/// plane's edges at `±1`, so a length of the field's is this many plane units.
pub const FIELD_SCALE: f64 = 1.0 / 3.3;
/// The radius of a zone of [`Layout::field`]: the field's 0.4, scaled.
pub const FIELD_RADIUS: f64 = 0.4 * FIELD_SCALE;
/// Half the side of the square the zones' centres and the start of
/// [`Layout::field`] are drawn in: the field's 2.5, scaled.
pub const FIELD_EXTENT: f64 = 2.5 * FIELD_SCALE;

/// One circular zone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Zone {
    /// Its colour.
    pub colour: Colour,
    /// The centre's `x`.
    pub x: f64,
    /// The centre's `y`.
    pub y: f64,
    /// The radius.
    pub r: f64,
}

impl Zone {
    /// Whether the point `(x, y)` is inside (strictly: the boundary is outside).
    #[inline]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.x, y - self.y);
        dx * dx + dy * dy < self.r * self.r
    }
}

/// A layout: the robot's start and the zones, in file order (the order of the
/// zone features).
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// The robot's start `(x, y)`.
    pub start: (f64, f64),
    /// The zones.
    pub zones: Vec<Zone>,
}

/// An error in reading a layout.
#[derive(Debug, Error)]
pub enum LayoutError {
    /// Neither a built-in layout, `random:SEED`, `field:SEED`, nor a readable file.
    #[error("cannot read layout file {path} (a layout is 0-{last}, random:SEED, field:SEED or a file)", last = BUILTIN.len() - 1)]
    Io {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A malformed line.
    #[error("{origin}:{line}: {why}")]
    Line {
        /// The file (or built-in layout).
        origin: String,
        /// The 1-based line.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// Something wrong with the layout as a whole.
    #[error("{origin}: {why}")]
    Whole {
        /// The file (or built-in layout).
        origin: String,
        /// What is wrong.
        why: String,
    },
    /// `random:` followed by something that is not a seed.
    #[error("layout `{0}`: after `random:` comes a seed, a non-negative integer")]
    Seed(String),
    /// `random`, which is a new layout every episode, where one layout is read.
    #[error(
        "layout `random` is a new layout every episode (`--layout random` in a run, \
         `ZonesEnv(layout=\"random\")`), not one layout: `field:SEED` is the layout it \
         draws for the seed SEED"
    )]
    PerEpisode,
    /// `field:` followed by something that is not a seed.
    #[error("layout `{0}`: after `field:` comes a seed, a non-negative integer")]
    FieldSeed(String),
}

impl Layout {
    /// Reads a layout: `0`..`3` (built in), `random:SEED` (a random layout, see
    /// [`Layout::random`]), `field:SEED` (a layout of the field's kind, see
    /// [`Layout::field`]), or a file in the format of the module's doc.
    pub fn load(spec: &str) -> Result<Layout, LayoutError> {
        if let Ok(i) = spec.parse::<usize>() {
            if let Some(text) = BUILTIN.get(i) {
                return Layout::parse(&format!("layout {i}"), text);
            }
        }
        if spec == "random" {
            return Err(LayoutError::PerEpisode);
        }
        if let Some(seed) = spec.strip_prefix("random:") {
            let seed: u64 = seed
                .parse()
                .map_err(|_| LayoutError::Seed(spec.to_string()))?;
            return Ok(Layout::random(seed));
        }
        if let Some(seed) = spec.strip_prefix("field:") {
            let seed: u64 = seed
                .parse()
                .map_err(|_| LayoutError::FieldSeed(spec.to_string()))?;
            return Ok(Layout::field(seed));
        }
        let text = std::fs::read_to_string(spec).map_err(|source| LayoutError::Io {
            path: spec.to_string(),
            source,
        })?;
        Layout::parse(spec, &text)
    }

    /// Parses the text of a layout file; `origin` names it in errors.
    pub fn parse(origin: &str, text: &str) -> Result<Layout, LayoutError> {
        let mut start = None;
        let mut zones = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let bad = |why: String| LayoutError::Line {
                origin: origin.to_string(),
                line: i + 1,
                why,
            };
            let words: Vec<&str> = line.split_whitespace().collect();
            let num = |w: &str, what: &str| -> Result<f64, LayoutError> {
                match w.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(bad(format!("{what} `{w}` is not a finite number"))),
                }
            };
            let in_plane = |v: f64, what: &str| -> Result<f64, LayoutError> {
                if (-HALF..=HALF).contains(&v) {
                    Ok(v)
                } else {
                    Err(bad(format!("{what} {v} is outside the plane [-1, 1]")))
                }
            };
            match words[0] {
                "start" => {
                    if words.len() != 3 {
                        return Err(bad("expected `start X Y`".into()));
                    }
                    if start.is_some() {
                        return Err(bad("a second `start` (a layout has one)".into()));
                    }
                    let x = in_plane(num(words[1], "x")?, "x")?;
                    let y = in_plane(num(words[2], "y")?, "y")?;
                    start = Some((x, y));
                }
                "zone" => {
                    if words.len() != 5 {
                        return Err(bad("expected `zone COLOUR X Y R`".into()));
                    }
                    let colour = Colour::from_name(words[1]).ok_or_else(|| {
                        bad(format!(
                            "unknown colour `{}` (the colours are {})",
                            words[1],
                            COLOURS.join(", ")
                        ))
                    })?;
                    let x = in_plane(num(words[2], "x")?, "x")?;
                    let y = in_plane(num(words[3], "y")?, "y")?;
                    let r = num(words[4], "radius")?;
                    if !(r > 0.0 && r <= 1.0) {
                        return Err(bad(format!("radius {r} is not in (0, 1]")));
                    }
                    if zones.len() == MAX_ZONES {
                        return Err(bad(format!("more than {MAX_ZONES} zones")));
                    }
                    zones.push(Zone { colour, x, y, r });
                }
                w => {
                    return Err(bad(format!(
                        "unknown item `{w}` (a line is `start X Y` or `zone COLOUR X Y R`)"
                    )))
                }
            }
        }
        let whole = |why: &str| LayoutError::Whole {
            origin: origin.to_string(),
            why: why.to_string(),
        };
        let start = start.ok_or_else(|| whole("no `start X Y` line"))?;
        if zones.is_empty() {
            return Err(whole("no zones (add `zone COLOUR X Y R` lines)"));
        }
        Ok(Layout { start, zones })
    }

    /// A random layout: two zones of each colour (red, green, blue, yellow, in
    /// that order), radii uniform in [0.15, 0.25], centres uniform where the zone
    /// lies inside the plane, at least 0.1 between any two zones' edges, and the
    /// start uniform in `[-0.9, 0.9]²` at least 0.1 outside every zone. The same
    /// seed gives the same layout (ChaCha8 seeded with it; positions are redrawn
    /// until they fit).
    pub fn random(seed: u64) -> Layout {
        const GAP: f64 = 0.1;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        'attempt: loop {
            let mut zones: Vec<Zone> = Vec::with_capacity(8);
            for c in 0..COLOURS.len() {
                for _ in 0..2 {
                    let r = rng.random_range(0.15..=0.25);
                    let mut tries = 0;
                    let zone = loop {
                        tries += 1;
                        if tries > 1000 {
                            continue 'attempt;
                        }
                        let x = rng.random_range(-HALF + r..=HALF - r);
                        let y = rng.random_range(-HALF + r..=HALF - r);
                        let clear = zones
                            .iter()
                            .all(|z| (z.x - x).hypot(z.y - y) >= z.r + r + GAP);
                        if clear {
                            break Zone {
                                colour: Colour(c as u8),
                                x,
                                y,
                                r,
                            };
                        }
                    };
                    zones.push(zone);
                }
            }
            for _ in 0..1000 {
                let x = rng.random_range(-0.9..=0.9);
                let y = rng.random_range(-0.9..=0.9);
                if zones.iter().all(|z| (z.x - x).hypot(z.y - y) >= z.r + GAP) {
                    return Layout {
                        start: (x, y),
                        zones,
                    };
                }
            }
        }
    }

    /// A layout of the field's zone world, scaled to this plane
    /// ([`FIELD_SCALE`]): two zones of each colour (red, green, blue, yellow, in
    /// that order), every radius [`FIELD_RADIUS`], the centres uniform in
    /// `[-FIELD_EXTENT, FIELD_EXTENT]²` (the field's `[-2.5, 2.5]²`) and no two
    /// zones overlapping, then the start uniform in the same square, at least a
    /// radius outside every zone. Each zone is redrawn until it fits (the whole
    /// layout after 1000 failed draws of one). The same seed gives the same layout
    /// (ChaCha8 seeded with it); every zone lies inside the walls, at least
    /// `1 − FIELD_EXTENT − FIELD_RADIUS` (0.12) from them.
    pub fn field(seed: u64) -> Layout {
        const TRIES: usize = 1000;
        let (r, e) = (FIELD_RADIUS, FIELD_EXTENT);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        'attempt: loop {
            let mut zones: Vec<Zone> = Vec::with_capacity(2 * COLOURS.len());
            for c in 0..COLOURS.len() {
                for _ in 0..2 {
                    let drawn = (0..TRIES).find_map(|_| {
                        let x = rng.random_range(-e..=e);
                        let y = rng.random_range(-e..=e);
                        let clear = zones.iter().all(|z| (z.x - x).hypot(z.y - y) >= z.r + r);
                        clear.then_some(Zone {
                            colour: Colour(c as u8),
                            x,
                            y,
                            r,
                        })
                    });
                    match drawn {
                        Some(z) => zones.push(z),
                        None => continue 'attempt,
                    }
                }
            }
            for _ in 0..TRIES {
                let x = rng.random_range(-e..=e);
                let y = rng.random_range(-e..=e);
                if zones.iter().all(|z| (z.x - x).hypot(z.y - y) >= 2.0 * z.r) {
                    return Layout {
                        start: (x, y),
                        zones,
                    };
                }
            }
        }
    }

    /// Whether any two zones overlap.
    pub fn overlaps(&self) -> bool {
        self.zones.iter().enumerate().any(|(i, a)| {
            self.zones[i + 1..]
                .iter()
                .any(|b| (a.x - b.x).hypot(a.y - b.y) < a.r + b.r)
        })
    }
}

/// The layout in the file format (numbers printed so that they read back equal).
impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "start {:?} {:?}", self.start.0, self.start.1)?;
        for z in &self.zones {
            writeln!(f, "zone {} {:?} {:?} {:?}", z.colour.name(), z.x, z.y, z.r)?;
        }
        Ok(())
    }
}
