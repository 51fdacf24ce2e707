//! The field's protocol as the letter and zones evaluations share it: the
//! evaluation's layout seeds, a task before its first episode, the steps of each
//! satisfied episode against its layout's optimum, and the totals.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{report, ComposeReport, EvalOptions, Protocol, TaskOutcome, TaskProtocol, Work};
use crate::compose::Outcome;

/// The layout seeds of `episodes` evaluation episodes of a run of seed `seed`:
/// stream 1 of the ChaCha8 generator keyed by `seed` (training draws from
/// stream 0).
pub(super) fn eval_seeds(seed: u64, episodes: u32) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(1);
    (0..episodes).map(|_| rng.random()).collect()
}

/// A task of an evaluation before its first episode (of the protocol's, which
/// counts its episodes in `protocol`).
pub(super) fn blank(source: &str) -> TaskOutcome {
    TaskOutcome {
        formula: source.to_string(),
        plan: "none",
        outcome: Outcome::NoPlan,
        steps: None,
        score: 0.0,
        missing: Vec::new(),
        satisfied: 0,
        falsified: 0,
        timeout: 0,
        optimal_steps: None,
        planned_score: None,
        protocol: Some(TaskProtocol::default()),
    }
}

/// Adds an episode of `t` that ended as `outcome` after `steps` steps, on a
/// layout whose optimum takes `optimal` steps, to the task's step sums (a
/// satisfied episode only); returns the task's protocol.
pub(super) fn count_steps(
    t: &mut TaskOutcome,
    outcome: Outcome,
    steps: u32,
    optimal: Option<u32>,
) -> &mut TaskProtocol {
    let p = t.protocol.get_or_insert_with(TaskProtocol::default);
    if outcome == Outcome::Satisfied {
        p.steps_sum += u64::from(steps);
        p.optimal_sum += u64::from(optimal.unwrap_or(steps));
    }
    p
}

/// The report of a protocol evaluation's tasks `out`, with the protocol's totals.
pub(super) fn finish(
    opts: EvalOptions,
    mut out: Vec<TaskOutcome>,
    work: Work,
    fixed: bool,
    start: Instant,
) -> ComposeReport {
    let episodes = f64::from(opts.episodes);
    let (mut steps, mut optimal, mut satisfied) = (0u64, 0u64, 0u64);
    let mut choices = [0u32; 4];
    for t in &mut out {
        if t.plan != "none" {
            // The edges missing on some layout: the task was planned for on others.
            t.missing.clear();
        }
        let sat = t.satisfied;
        let score = t.score;
        let falsified = t.falsified;
        let p = t.protocol.get_or_insert_with(TaskProtocol::default);
        p.success = f64::from(sat) / episodes;
        p.violation = f64::from(falsified) / episodes;
        p.mean_score = score;
        p.mean_steps = (sat > 0).then(|| p.steps_sum as f64 / f64::from(sat));
        p.optimal_mean_steps = (sat > 0).then(|| p.optimal_sum as f64 / f64::from(sat));
        steps += p.steps_sum;
        optimal += p.optimal_sum;
        satisfied += u64::from(sat);
        let these = [
            p.first_choices,
            p.optimal_first_choices,
            p.traps,
            p.optimal_trap_choices,
        ];
        for (sum, x) in choices.iter_mut().zip(these) {
            *sum += x;
        }
    }
    let mut r = report(opts, 0.0, out, work, start);
    r.protocol = Some(Protocol {
        mean_steps: (satisfied > 0).then(|| steps as f64 / satisfied as f64),
        optimal_mean_steps: (satisfied > 0).then(|| optimal as f64 / satisfied as f64),
        first_choices: choices[0],
        optimal_first_choices: choices[1],
        traps: choices[2],
        optimal_trap_choices: choices[3],
        layouts: if fixed { "fixed" } else { "random" },
    });
    r
}
