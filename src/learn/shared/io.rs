//! The learner's checkpoint (both networks, Adam's moments, the replay buffer,
//! the random stream and the counters) and its weights in safetensors format,
//! written and read back.

use std::collections::HashMap;
use std::io::{self, Read, Write};
use std::ops::Range;
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};

use super::{SharedDqnQ, Torso};
use crate::checkpoint::{self as ck, invalid};
use crate::learn::replay::Replay;

const FORMAT: &str = "lpopl-shared-dqn-v1";

impl Torso {
    /// Every float block: the input layer's parameters and moments, then the
    /// upper layers' (the moments are empty for a target copy).
    fn blocks(&self) -> [&Vec<f32>; 6] {
        let (i, u) = (&self.input, &self.upper);
        [
            &i.params, &i.adam_m, &i.adam_v, &u.params, &u.adam_m, &u.adam_v,
        ]
    }

    fn blocks_mut(&mut self) -> [&mut Vec<f32>; 6] {
        let (i, u) = (&mut self.input, &mut self.upper);
        [
            &mut i.params,
            &mut i.adam_m,
            &mut i.adam_v,
            &mut u.params,
            &mut u.adam_m,
            &mut u.adam_v,
        ]
    }
}

impl SharedDqnQ {
    /// Writes the learned state for a checkpoint.
    pub(super) fn write_state(&self, w: &mut dyn Write) -> io::Result<()> {
        for net in [&self.online, &self.target] {
            for block in net.blocks() {
                ck::put_f32s(w, block)?;
            }
        }
        self.replay.write_to(&mut *w).map_err(io::Error::other)?;
        let counters = (self.steps, self.adam_steps, self.last_loss.to_bits());
        ck::put_json(w, &(&self.rng, counters))
    }

    /// Restores a state written by [`SharedDqnQ::write_state`] into a learner of
    /// the same shape; on an error the learner is left as it was.
    pub(super) fn read_state(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let (mut online, mut target) = (self.online.clone(), self.target.clone());
        for net in [&mut online, &mut target] {
            for block in net.blocks_mut() {
                ck::get_f32s_into(r, block)?;
            }
        }
        let replay = Replay::read_from(&mut *r).map_err(|e| invalid(e.to_string()))?;
        if replay.capacity() != self.replay.capacity()
            || replay.n_features() != self.replay.n_features()
        {
            return Err(invalid("replay buffer of another shape"));
        }
        let (rng, (steps, adam_steps, loss)): (_, (u64, u64, u32)) = ck::get_json(r)?;
        (self.online, self.target, self.replay, self.rng) = (online, target, replay, rng);
        (self.steps, self.adam_steps) = (steps, adam_steps);
        self.last_loss = f32::from_bits(loss);
        self.q_valid = false;
        Ok(())
    }

    /// Where the online network's weights lie, as named tensors: `layer{l}.weight`
    /// `[in, out]` and `layer{l}.bias` `[out]` for the torso's layers, and for
    /// the heads `layer{L}.weight` `[torso_last, K, A]` and `layer{L}.bias`
    /// `[K, A]` (member k's values are `x · weight[:, k, :] + bias[k]`); each
    /// with the block that holds it (`true`: the input layer's parameters, else
    /// the upper layers') and its range there.
    fn weight_layout(&self) -> Vec<(String, Vec<usize>, bool, Range<usize>)> {
        let net = &self.online;
        let (n, h) = (net.input.n_in, net.input.width);
        let mut named = vec![
            ("layer0.weight".to_string(), vec![n, h], true, 0..n * h),
            ("layer0.bias".to_string(), vec![h], true, n * h..n * h + h),
        ];
        let widths = &net.upper.widths;
        let (mut at, last) = (0, widths.len() - 2);
        for l in 0..widths.len() - 1 {
            let (i, o) = (widths[l], widths[l + 1]);
            let (ws, bs) = if l == last {
                (
                    vec![i, self.k, self.n_actions],
                    vec![self.k, self.n_actions],
                )
            } else {
                (vec![i, o], vec![o])
            };
            named.push((format!("layer{}.weight", l + 1), ws, false, at..at + i * o));
            named.push((
                format!("layer{}.bias", l + 1),
                bs,
                false,
                at + i * o..at + i * o + o,
            ));
            at += i * o + o;
        }
        named
    }

    /// The online network's weights, as named tensors ([`SharedDqnQ::weight_layout`]).
    fn named_weights(&self) -> Vec<(String, Vec<usize>, &[f32])> {
        let net = &self.online;
        self.weight_layout()
            .into_iter()
            .map(|(name, shape, input, r)| {
                let block = if input {
                    &net.input.params
                } else {
                    &net.upper.params
                };
                (name, shape, &block[r])
            })
            .collect()
    }

    /// The metadata of the weights file: `format`, `k`, `n_in`, `n_out` (actions)
    /// and `torso` (comma-separated widths).
    fn metadata(&self) -> HashMap<String, String> {
        let torso: Vec<String> = self.cfg.torso.iter().map(|w| w.to_string()).collect();
        [
            ("format", FORMAT.to_string()),
            ("k", self.k.to_string()),
            ("n_in", self.online.input.n_in.to_string()),
            ("n_out", self.n_actions.to_string()),
            ("torso", torso.join(",")),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Reads weights written by [`SharedDqnQ::export`] into the online and target
    /// networks of a learner of the same shape (its Adam moments, replay buffer
    /// and counters stay as they are: a learner read this way acts greedily as
    /// the saved one did, but does not resume its training). On an error the
    /// learner is left as it was.
    pub(super) fn import(&mut self, path: &Path) -> io::Result<()> {
        let bytes = std::fs::read(path)?;
        let tensors = ck::read_weights(&bytes, &self.metadata(), "network")?;
        let mut online = self.online.clone();
        for (name, shape, input, r) in self.weight_layout() {
            let t = tensors
                .tensor(&name)
                .map_err(|_| invalid(format!("no tensor `{name}`")))?;
            if t.dtype() != Dtype::F32 || t.shape() != shape.as_slice() {
                return Err(invalid(format!(
                    "tensor `{name}` is {:?} {:?}, not F32 {shape:?}",
                    t.dtype(),
                    t.shape()
                )));
            }
            let block = if input {
                &mut online.input.params
            } else {
                &mut online.upper.params
            };
            for (x, b) in block[r].iter_mut().zip(t.data().chunks_exact(4)) {
                *x = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
        self.target.copy_params(&online);
        self.online = online;
        self.q_valid = false;
        Ok(())
    }

    /// Writes the online network's weights to `path` in safetensors format
    /// ([`SharedDqnQ::named_weights`]), with metadata `format`, `k`, `n_in`,
    /// `n_out` (actions) and `torso` (comma-separated widths).
    pub(super) fn export(&self, path: &Path) -> io::Result<()> {
        let named = self.named_weights();
        let bytes: Vec<Vec<u8>> = named
            .iter()
            .map(|(_, _, v)| v.iter().flat_map(|f| f.to_le_bytes()).collect())
            .collect();
        let mut views = Vec::with_capacity(named.len());
        for ((name, shape, _), b) in named.iter().zip(&bytes) {
            let view = TensorView::new(Dtype::F32, shape.clone(), b).map_err(io::Error::other)?;
            views.push((name.clone(), view));
        }
        safetensors::serialize_to_file(views, &Some(self.metadata()), path)
            .map_err(io::Error::other)
    }
}
