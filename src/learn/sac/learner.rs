//! A SAC learner: a [`SacBank`], the replay buffer its members learn from and the
//! schedule of its training steps.

use std::io::{self, Read, Write};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{fill_normal, SacBank, SacBatch, SacConfig};
use crate::checkpoint::{self as ck, invalid};
use crate::learn::Successors;

/// A ring buffer of transitions (x, a, x′, class) with actions in [−1, 1]^d.
#[derive(Clone, Debug, PartialEq)]
struct Ring {
    n: usize,
    d: usize,
    capacity: usize,
    head: usize,
    len: usize,
    s: Vec<f32>,
    a: Vec<f32>,
    s2: Vec<f32>,
    class: Vec<u32>,
}

impl Ring {
    fn new(capacity: usize, n: usize, d: usize) -> Ring {
        Ring {
            n,
            d,
            capacity,
            head: 0,
            len: 0,
            s: Vec::new(),
            a: Vec::new(),
            s2: Vec::new(),
            class: Vec::new(),
        }
    }

    fn push(&mut self, s: &[f32], a: &[f32], s2: &[f32], class: u32) {
        let (n, d, i) = (self.n, self.d, self.head);
        if self.class.len() < self.capacity {
            self.s.extend_from_slice(s);
            self.a.extend_from_slice(a);
            self.s2.extend_from_slice(s2);
            self.class.push(class);
        } else {
            self.s[i * n..(i + 1) * n].copy_from_slice(s);
            self.a[i * d..(i + 1) * d].copy_from_slice(a);
            self.s2[i * n..(i + 1) * n].copy_from_slice(s2);
            self.class[i] = class;
        }
        self.head = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    fn sample(&self, rng: &mut ChaCha8Rng, out: &mut SacBatch, b: usize) {
        let (n, d) = (self.n, self.d);
        out.s.resize(b * n, 0.0);
        out.a.resize(b * d, 0.0);
        out.s2.resize(b * n, 0.0);
        out.class.resize(b, 0);
        for j in 0..b {
            let i = rng.random_range(0..self.len);
            out.s[j * n..(j + 1) * n].copy_from_slice(&self.s[i * n..(i + 1) * n]);
            out.a[j * d..(j + 1) * d].copy_from_slice(&self.a[i * d..(i + 1) * d]);
            out.s2[j * n..(j + 1) * n].copy_from_slice(&self.s2[i * n..(i + 1) * n]);
            out.class[j] = self.class[i];
        }
    }

    fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        for v in [self.head, self.len] {
            ck::put_u64(w, v as u64)?;
        }
        ck::put_f32s(w, &self.s)?;
        ck::put_f32s(w, &self.a)?;
        ck::put_f32s(w, &self.s2)?;
        let class: Vec<u8> = self.class.iter().flat_map(|c| c.to_le_bytes()).collect();
        ck::put_bytes(w, &class)
    }

    fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let (head, len) = (ck::get_u64(r)? as usize, ck::get_u64(r)? as usize);
        let (s, a, s2) = (ck::get_f32s(r)?, ck::get_f32s(r)?, ck::get_f32s(r)?);
        let class: Vec<u32> = ck::get_bytes(r, 1 << 36)?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        let stored = class.len();
        if len > self.capacity
            || stored > self.capacity
            || len > stored
            || head >= self.capacity
            || s.len() != stored * self.n
            || s2.len() != stored * self.n
            || a.len() != stored * self.d
        {
            return Err(invalid("a SAC replay buffer of another shape"));
        }
        (self.head, self.len, self.s, self.a, self.s2, self.class) = (head, len, s, a, s2, class);
        Ok(())
    }
}

/// A SAC bank learning from one replay buffer on its schedule: a training step
/// every `train_every` recorded transitions once `learning_starts` are in.
#[derive(Clone, Debug)]
pub struct SacLearner {
    bank: SacBank,
    successors: Successors,
    replay: Ring,
    mb: SacBatch,
    rng: ChaCha8Rng,
    recorded: u64,
    noise: Vec<f32>,
}

impl SacLearner {
    /// A learner of `successors.members()` members over inputs of `n` values and
    /// `d` action dimensions, seeded by `seed` (its bank, its sampling and its
    /// noise each a stream of their own).
    ///
    /// # Errors
    /// Settings the bank refuses.
    pub fn new(
        cfg: &SacConfig,
        successors: Successors,
        n: usize,
        d: usize,
        seed: u64,
    ) -> Result<SacLearner, String> {
        let mut root = ChaCha8Rng::seed_from_u64(seed ^ 0x5ac5_ac5a_c5ac_5ac5);
        let bank = SacBank::new(cfg, successors.members(), n, d, root.random())?;
        Ok(SacLearner {
            bank,
            successors,
            replay: Ring::new(cfg.replay, n, d),
            mb: SacBatch::default(),
            rng: ChaCha8Rng::seed_from_u64(root.random()),
            recorded: 0,
            noise: vec![0.0; d],
        })
    }

    /// The bank.
    pub fn bank(&self) -> &SacBank {
        &self.bank
    }

    /// The bank, to read weights into ([`SacBank::import_weights`]).
    pub fn bank_mut(&mut self) -> &mut SacBank {
        &mut self.bank
    }

    /// The successor table.
    pub fn successors(&self) -> &Successors {
        &self.successors
    }

    /// Member m's action at `x` into `out` (in [−1, 1]^d): a sample with noise
    /// from `rng`, or with `None` the mean's tanh.
    pub fn act(&mut self, m: usize, x: &[f32], rng: Option<&mut ChaCha8Rng>, out: &mut [f32]) {
        match rng {
            Some(rng) => {
                fill_normal(rng, &mut self.noise);
                let noise = std::mem::take(&mut self.noise);
                self.bank.act(m, x, Some(&noise), out);
                self.noise = noise;
            }
            None => self.bank.act(m, x, None, out),
        }
    }

    /// Records a transition and trains if one is due.
    pub fn record(&mut self, x: &[f32], a: &[f32], x2: &[f32], class: u32) {
        self.replay.push(x, a, x2, class);
        self.recorded += 1;
        let cfg = self.bank.config();
        if self.recorded > cfg.learning_starts && self.recorded.is_multiple_of(cfg.train_every) {
            let b = cfg.batch;
            self.replay.sample(&mut self.rng, &mut self.mb, b);
            let gamma = cfg.gamma;
            self.bank.train_step(&self.mb, &self.successors, gamma);
        }
    }

    /// Writes the learner for a checkpoint.
    pub fn save(&self, w: &mut dyn Write) -> io::Result<()> {
        self.bank.save(w)?;
        self.replay.save(w)?;
        ck::put_json(w, &self.rng)?;
        ck::put_u64(w, self.recorded)
    }

    /// Restores a learner written by [`SacLearner::save`] into one built alike.
    pub fn load(&mut self, r: &mut dyn Read) -> io::Result<()> {
        self.bank.load(r)?;
        self.replay.load(r)?;
        self.rng = ck::get_json(r)?;
        self.recorded = ck::get_u64(r)?;
        Ok(())
    }
}
