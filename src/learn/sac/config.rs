//! The settings of a SAC bank and their checks.

use serde::{Deserialize, Serialize};

/// Settings of the SAC networks and their training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Widths of the hidden ReLU layers of the actor and of each critic.
    /// [default: `[64, 64]`, the DQN bank's]
    pub hidden: Vec<usize>,
    /// Adam learning rate of the actor, the critics and log α. [default: 1e-3,
    /// measured faster on the zones world than Stable-Baselines3's 3e-4;
    /// docs/continuous.md]
    #[serde(with = "crate::learn::short_f32")]
    pub lr: f32,
    /// Polyak coefficient of the target critics. [default: 0.005]
    #[serde(with = "crate::learn::short_f32")]
    pub tau: f32,
    /// The temperature α at the start. [default: 0.05; Stable-Baselines3's `auto`
    /// starts at 1, but here a reward is 1 at most once an episode, and with
    /// γ = 0.9 an entropy bonus at α = 1 is worth some twenty times it, so the
    /// agent first learns to keep away from the goals that end its bonus]
    #[serde(with = "crate::learn::short_f32")]
    pub init_alpha: f32,
    /// The temperature is tuned to the target entropy `entropy_per_dim · dim(A)`.
    /// [default: −1, the target −dim(A) of Stable-Baselines3 and CleanRL]
    #[serde(with = "crate::learn::short_f32")]
    pub entropy_per_dim: f32,
    /// The actor's log-std is clamped from below here. [default: −20]
    #[serde(with = "crate::learn::short_f32")]
    pub log_std_min: f32,
    /// … and from above here. [default: 2]
    #[serde(with = "crate::learn::short_f32")]
    pub log_std_max: f32,
    /// Replay buffer capacity, transitions. [default: 100 000]
    pub replay: usize,
    /// Minibatch size. [default: 64]
    pub batch: usize,
    /// Environment steps before training starts. [default: 1 000]
    pub learning_starts: u64,
    /// One training step every this many environment steps. [default: 1]
    pub train_every: u64,
    /// Threads of a step (1 or 2; 0 lets a run choose). [default: 0]
    pub threads: usize,
    /// The features are divided by this before they enter a network; 0 means the
    /// environment's own divisor. [default: 0]
    #[serde(with = "crate::learn::short_f32")]
    pub feature_divisor: f32,
    /// Discount γ (a run sets it from `train.gamma`, so it is not written).
    #[serde(skip)]
    pub gamma: f32,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            hidden: vec![64, 64],
            lr: 1e-3,
            tau: 0.005,
            init_alpha: 0.05,
            entropy_per_dim: -1.0,
            log_std_min: -20.0,
            log_std_max: 2.0,
            replay: 100_000,
            batch: 64,
            learning_starts: 1_000,
            train_every: 1,
            threads: 0,
            feature_divisor: 0.0,
            gamma: 0.9,
        }
    }
}

impl SacConfig {
    /// Checks the settings.
    ///
    /// # Errors
    /// A setting out of its range, named.
    pub fn check(&self) -> Result<(), String> {
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(format!(
                "sac.hidden must list at least one positive width (got {:?})",
                self.hidden
            ));
        }
        if self.batch == 0 || self.replay == 0 || self.train_every == 0 {
            return Err("sac: batch, replay and train_every must be positive".into());
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(format!("sac.lr must be positive (got {})", self.lr));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(format!("sac.tau must lie in (0, 1] (got {})", self.tau));
        }
        if !(self.init_alpha > 0.0 && self.init_alpha.is_finite()) {
            return Err(format!(
                "sac.init_alpha must be positive (got {})",
                self.init_alpha
            ));
        }
        if !self.entropy_per_dim.is_finite() {
            return Err(format!(
                "sac.entropy_per_dim must be a finite number (got {})",
                self.entropy_per_dim
            ));
        }
        if self.log_std_min >= self.log_std_max
            || !self.log_std_min.is_finite()
            || !self.log_std_max.is_finite()
        {
            return Err(format!(
                "sac.log_std_min must be below sac.log_std_max (got {} and {})",
                self.log_std_min, self.log_std_max
            ));
        }
        if self.threads > 2 {
            return Err(format!(
                "sac.threads must be 0, 1 or 2 (got {})",
                self.threads
            ));
        }
        if self.feature_divisor.is_nan() || self.feature_divisor < 0.0 {
            return Err(format!(
                "sac.feature_divisor must be 0 (automatic) or positive (got {})",
                self.feature_divisor
            ));
        }
        Ok(())
    }
}
