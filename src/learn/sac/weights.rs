//! A SAC bank's networks alone, in safetensors format: what acting needs (every
//! member's actor, its two critics and its temperature), without the Adam
//! moments, the target critics or the learner's replay buffer, so that a trained
//! bank ships in a few megabytes.
//!
//! The file holds four tensors, one row per member: `actor` `[K, P_actor]`,
//! `critic0` and `critic1` `[K, P_critic]` (each network's parameters flat, in
//! the order the bank keeps them: for each layer its weight `[in, out]`, then its
//! bias), and `log_alpha` `[K]`; its metadata names the format, `k`, `n_in`
//! (features), `d` (action dimensions) and `hidden` (comma-separated widths). A
//! bank read back this way acts as the saved one did (the actor's mean, and the
//! same noise stream from the same seed); its target critics are its critics,
//! and its Adam moments are those it was built with, so it does not resume the
//! saved one's training.

use std::collections::HashMap;
use std::io;
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};

use super::SacBank;
use crate::checkpoint::{invalid, read_weights};

const FORMAT: &str = "lpopl-sac-v1";

/// The tensors of the file, with each one's index among
/// [`SacBank::arrays`]: the actor's, the two critics' and log α.
const TENSORS: [(&str, usize); 4] = [
    ("actor", 0),
    ("critic0", 3),
    ("critic1", 6),
    ("log_alpha", 11),
];

/// Where a critic's target copy lies among [`SacBank::arrays`], for each
/// critic's index there.
const TARGET_OF: [(usize, usize); 2] = [(3, 9), (6, 10)];

impl SacBank {
    /// The metadata the file carries, and that a bank reading it must match.
    fn weight_metadata(&self) -> HashMap<String, String> {
        let hidden: Vec<String> = self.cfg.hidden.iter().map(|w| w.to_string()).collect();
        [
            ("format", FORMAT.to_string()),
            ("k", self.k.to_string()),
            ("n_in", self.n.to_string()),
            ("d", self.d.to_string()),
            ("hidden", hidden.join(",")),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Writes every member's networks and temperature to `path` (the module doc
    /// says what the file holds).
    pub fn export_weights(&self, path: &Path) -> io::Result<()> {
        let mut bytes = Vec::with_capacity(TENSORS.len());
        for (_, i) in TENSORS {
            let row: Vec<u8> = self
                .members
                .iter()
                .flat_map(|p| Self::arrays(p)[i].iter().flat_map(|f| f.to_le_bytes()))
                .collect();
            bytes.push(row);
        }
        let mut views = Vec::with_capacity(TENSORS.len());
        for ((name, i), b) in TENSORS.iter().zip(&bytes) {
            let width = Self::arrays(&self.members[0])[*i].len();
            let shape = if *name == "log_alpha" {
                vec![self.k]
            } else {
                vec![self.k, width]
            };
            let view = TensorView::new(Dtype::F32, shape, b).map_err(io::Error::other)?;
            views.push((name.to_string(), view));
        }
        safetensors::serialize_to_file(views, &Some(self.weight_metadata()), path)
            .map_err(io::Error::other)
    }

    /// Reads weights written by [`SacBank::export_weights`] into a bank of the
    /// same shape: the actors, the critics (and their target copies) and the
    /// temperatures. On an error the bank is left as it was.
    pub fn import_weights(&mut self, path: &Path) -> io::Result<()> {
        let bytes = std::fs::read(path)?;
        let tensors = read_weights(&bytes, &self.weight_metadata(), "SAC bank")?;
        let mut members = self.members.clone();
        for (name, i) in TENSORS {
            let t = tensors
                .tensor(name)
                .map_err(|_| invalid(format!("no tensor `{name}`")))?;
            let width = Self::arrays(&members[0])[i].len();
            if t.dtype() != Dtype::F32 || t.data().len() != 4 * self.k * width {
                return Err(invalid(format!(
                    "tensor `{name}` is {:?} {:?}, not F32 of {} × {width}",
                    t.dtype(),
                    t.shape(),
                    self.k
                )));
            }
            let floats = t.data().chunks_exact(4);
            let values = floats.map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]));
            let mut values = values.collect::<Vec<f32>>().into_iter();
            for p in &mut members {
                for x in Self::arrays_mut(p)[i].iter_mut() {
                    *x = values.next().expect("sized above");
                }
            }
        }
        for p in &mut members {
            for (critic, target) in TARGET_OF {
                let q = Self::arrays(p)[critic].to_vec();
                Self::arrays_mut(p)[target].copy_from_slice(&q);
            }
        }
        self.members = members;
        Ok(())
    }
}
