//! A ring replay buffer of transitions (s, a, s′, class of s′).
//!
//! Each transition stores the features of s and s′, the action and one `u32`
//! *class*: the caller's code for the label of s′, from which it derives every
//! member's next sub-task and reward. There is no `done` flag: whether a sub-task
//! ended follows from the class. Sampling is uniform with replacement (as in the
//! OpenAI baselines buffer the public LPOPL code uses), writes into preallocated
//! [`Minibatch`] buffers and is deterministic given the random generator.

use std::io::{Read, Write};

use rand::Rng;

use crate::learn::pages::Floats;
use thiserror::Error;

const MAGIC: &[u8; 8] = b"LPOPLRB1";

/// What went wrong reading or writing a replay buffer.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// Reading or writing failed.
    #[error("replay buffer i/o: {0}")]
    Io(std::io::Error),
    /// The data is not a replay buffer written by [`Replay::write_to`].
    #[error("not a replay buffer: {0}")]
    Format(String),
}

// Not `#[from]`, which would make the cause the error's `source` as well as part of
// its message, and a chain printed with `{:#}` would say it twice.
impl From<std::io::Error> for ReplayError {
    fn from(e: std::io::Error) -> ReplayError {
        ReplayError::Io(e)
    }
}

/// Fixed-capacity ring of transitions; the oldest is overwritten when full.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    n_features: usize,
    capacity: usize,
    /// Next slot to write.
    head: usize,
    len: usize,
    s: Floats,
    s2: Floats,
    action: Vec<u32>,
    class: Vec<u32>,
}

/// Buffers one minibatch is sampled into: `s`, `s2` are `[batch][n_features]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Minibatch {
    /// Features of s.
    pub s: Vec<f32>,
    /// Actions taken.
    pub action: Vec<u32>,
    /// Features of s′.
    pub s2: Vec<f32>,
    /// Label classes of s′.
    pub class: Vec<u32>,
}

impl Minibatch {
    /// Buffers for `batch` transitions of `n_features` features.
    pub fn new(batch: usize, n_features: usize) -> Minibatch {
        Minibatch {
            s: vec![0.0; batch * n_features],
            action: vec![0; batch],
            s2: vec![0.0; batch * n_features],
            class: vec![0; batch],
        }
    }

    /// Number of transitions the buffers hold.
    pub fn len(&self) -> usize {
        self.action.len()
    }

    /// Whether the minibatch is empty.
    pub fn is_empty(&self) -> bool {
        self.action.is_empty()
    }
}

impl Replay {
    /// An empty buffer for `capacity` transitions of `n_features` features (storage
    /// is allocated now).
    ///
    /// # Panics
    /// If `capacity` is zero.
    pub fn new(capacity: usize, n_features: usize) -> Replay {
        assert!(capacity > 0, "replay capacity must be positive");
        Replay {
            n_features,
            capacity,
            head: 0,
            len: 0,
            s: Floats::zeros(capacity * n_features),
            s2: Floats::zeros(capacity * n_features),
            action: vec![0; capacity],
            class: vec![0; capacity],
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Features per state.
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// Stores a transition, overwriting the oldest when full.
    ///
    /// # Panics
    /// If `s` or `s2` does not have `n_features` entries.
    pub fn push(&mut self, s: &[f32], action: u32, s2: &[f32], class: u32) {
        let f = self.n_features;
        assert_eq!(s.len(), f, "replay push: s width");
        assert_eq!(s2.len(), f, "replay push: s2 width");
        let i = self.head;
        self.s[i * f..(i + 1) * f].copy_from_slice(s);
        self.s2[i * f..(i + 1) * f].copy_from_slice(s2);
        self.action[i] = action;
        self.class[i] = class;
        self.head = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Rewrites the class of every stored transition through `f` (for an agent
    /// whose automaton changed: the same labels, numbered anew).
    pub fn map_classes(&mut self, f: impl Fn(u32) -> u32) {
        for c in &mut self.class[..self.len] {
            *c = f(*c);
        }
    }

    /// Transition `i` in insertion order among those stored (0 = oldest):
    /// `(s, action, s2, class)`.
    pub fn get(&self, i: usize) -> Option<(&[f32], u32, &[f32], u32)> {
        if i >= self.len {
            return None;
        }
        let start = if self.len < self.capacity {
            0
        } else {
            self.head
        };
        let j = (start + i) % self.capacity;
        let f = self.n_features;
        Some((
            &self.s[j * f..(j + 1) * f],
            self.action[j],
            &self.s2[j * f..(j + 1) * f],
            self.class[j],
        ))
    }

    /// Fills `out` with `out.len()` transitions drawn uniformly with replacement.
    ///
    /// # Panics
    /// If the buffer is empty or `out`'s feature buffers do not match its length.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut Minibatch) {
        assert!(self.len > 0, "replay sample: buffer is empty");
        let f = self.n_features;
        let b = out.action.len();
        assert!(
            out.s.len() == b * f && out.s2.len() == b * f && out.class.len() == b,
            "replay sample: minibatch buffers do not match"
        );
        for r in 0..b {
            let j = rng.random_range(0..self.len);
            out.s[r * f..(r + 1) * f].copy_from_slice(&self.s[j * f..(j + 1) * f]);
            out.s2[r * f..(r + 1) * f].copy_from_slice(&self.s2[j * f..(j + 1) * f]);
            out.action[r] = self.action[j];
            out.class[r] = self.class[j];
        }
    }

    /// Writes the buffer in a little-endian binary format (for checkpoints).
    pub fn write_to<W: Write>(&self, mut w: W) -> Result<(), ReplayError> {
        w.write_all(MAGIC)?;
        for n in [self.n_features, self.capacity, self.head, self.len] {
            w.write_all(&(n as u64).to_le_bytes())?;
        }
        let mut buf = Vec::with_capacity(4 * self.s.len());
        for v in [&self.s, &self.s2] {
            buf.clear();
            buf.extend(v.iter().flat_map(|x| x.to_le_bytes()));
            w.write_all(&buf)?;
        }
        for v in [&self.action, &self.class] {
            buf.clear();
            buf.extend(v.iter().flat_map(|x| x.to_le_bytes()));
            w.write_all(&buf)?;
        }
        Ok(())
    }

    /// Reads a buffer written by [`Replay::write_to`].
    pub fn read_from<R: Read>(mut r: R) -> Result<Replay, ReplayError> {
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)?;
        if &magic != MAGIC {
            return Err(ReplayError::Format("bad magic bytes".into()));
        }
        let mut header = [0usize; 4];
        for h in &mut header {
            let mut b = [0u8; 8];
            r.read_exact(&mut b)?;
            *h = usize::try_from(u64::from_le_bytes(b))
                .map_err(|_| ReplayError::Format("header value too large".into()))?;
        }
        let [n_features, capacity, head, len] = header;
        let cells = capacity
            .checked_mul(n_features)
            .filter(|&c| c <= (1 << 34))
            .ok_or_else(|| ReplayError::Format("implausible size".into()))?;
        if capacity == 0 || head >= capacity || len > capacity {
            return Err(ReplayError::Format("inconsistent header".into()));
        }
        let mut read_words = |n: usize| -> Result<Vec<[u8; 4]>, ReplayError> {
            let mut bytes = vec![0u8; 4 * n];
            r.read_exact(&mut bytes)?;
            Ok(bytes
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect())
        };
        let s = read_words(cells)?
            .into_iter()
            .map(f32::from_le_bytes)
            .collect();
        let s2 = read_words(cells)?
            .into_iter()
            .map(f32::from_le_bytes)
            .collect();
        let action = read_words(capacity)?
            .into_iter()
            .map(u32::from_le_bytes)
            .collect();
        let class = read_words(capacity)?
            .into_iter()
            .map(u32::from_le_bytes)
            .collect();
        Ok(Replay {
            n_features,
            capacity,
            head,
            len,
            s,
            s2,
            action,
            class,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn filled(n: usize) -> Replay {
        let mut r = Replay::new(5, 2);
        for i in 0..n {
            let v = i as f32;
            r.push(&[v, v + 0.5], i as u32 % 4, &[-v, -v - 0.5], i as u32);
        }
        r
    }

    #[test]
    fn ring_overwrites_oldest() {
        let r = filled(7);
        assert_eq!(r.len(), 5);
        let classes: Vec<u32> = (0..5).map(|i| r.get(i).unwrap().3).collect();
        assert_eq!(classes, vec![2, 3, 4, 5, 6]);
        assert!(r.get(5).is_none());
        let (s, a, s2, c) = r.get(0).unwrap();
        assert_eq!((s, a, s2, c), (&[2.0, 2.5][..], 2, &[-2.0, -2.5][..], 2));
    }

    #[test]
    fn sample_is_deterministic_and_consistent() {
        let r = filled(4);
        let mut a = Minibatch::new(16, 2);
        let mut b = Minibatch::new(16, 2);
        r.sample(&mut ChaCha8Rng::seed_from_u64(3), &mut a);
        r.sample(&mut ChaCha8Rng::seed_from_u64(3), &mut b);
        assert_eq!(a, b);
        for j in 0..16 {
            let c = a.class[j];
            assert!(c < 4);
            assert_eq!(a.s[2 * j], c as f32);
            assert_eq!(a.s2[2 * j + 1], -(c as f32) - 0.5);
            assert_eq!(a.action[j], c % 4);
        }
    }

    #[test]
    fn write_read_round_trip() {
        let r = filled(7);
        let mut bytes = Vec::new();
        r.write_to(&mut bytes).unwrap();
        assert_eq!(Replay::read_from(&bytes[..]).unwrap(), r);
        assert!(Replay::read_from(&bytes[..bytes.len() - 3]).is_err());
        assert!(Replay::read_from(&b"garbage!garbage!"[..]).is_err());
    }
}
