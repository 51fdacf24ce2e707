//! The adversarial map search: among random maps, keep those on which a myopic
//! solution of the sequence tasks loses the most against the optimal one.
//!
//! The myopic solution of a sequence task `x1 x2 … xn` walks, from the agent's start,
//! by a shortest path to the nearest cell of `x1`, from there to the nearest cell of
//! `x2`, and so on (ties broken by breadth-first order, actions up, right, down,
//! left). The loss of a map is the sum over the ten sequence tasks of the myopic
//! steps minus the optimal steps ([`optimal_steps`]); it is measured in steps, not in
//! discounted reward.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::optimal::optimal_steps;
use crate::env::craft::{Cell, CraftConfig, CraftMap, CraftWorld};
use crate::env::generate::generate;
use crate::ltl::{Alphabet, Automaton, AutomatonError, TaskSet};

/// The paper's ten sequence tasks as letter strings (the order the objects are
/// gathered in), in task order.
pub const SEQUENCES: [&str; 10] = [
    "ab", "ac", "de", "db", "fae", "abdc", "acfb", "acfc", "faeg", "acfbh",
];

/// The breadth-first distances from `from` (a cell index) to every cell;
/// `u32::MAX` where unreachable.
pub fn distances(map: &CraftMap, from: usize) -> Vec<u32> {
    let (w, h) = (map.width(), map.height());
    let mut dist = vec![u32::MAX; w * h];
    if from >= w * h {
        return dist;
    }
    dist[from] = 0;
    let mut queue = VecDeque::from([from]);
    while let Some(i) = queue.pop_front() {
        let (r, c) = (i / w, i % w);
        let neighbours = [
            (r.wrapping_sub(1), c),
            (r, c + 1),
            (r + 1, c),
            (r, c.wrapping_sub(1)),
        ];
        for (nr, nc) in neighbours {
            if map.cell(nr, nc) == Cell::Wall {
                continue;
            }
            let j = nr * w + nc;
            if dist[j] == u32::MAX {
                dist[j] = dist[i] + 1;
                queue.push_back(j);
            }
        }
    }
    dist
}

/// The steps of the myopic solution of the sequence `letters` on `map`; `None` when
/// some letter cannot be reached.
pub fn myopic_steps(map: &CraftMap, letters: &str) -> Option<u32> {
    let w = map.width();
    let (ar, ac) = map.agent();
    let mut at = ar * w + ac;
    let mut total = 0u32;
    for letter in letters.chars() {
        let dist = distances(map, at);
        let (d, cell) = map
            .objects()
            .filter(|o| o.2 == letter)
            .map(|(r, c, _)| (dist[r * w + c], r * w + c))
            .filter(|(d, _)| *d != u32::MAX)
            .min()?;
        total += d;
        at = cell;
    }
    Some(total)
}

/// One candidate map with its score.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// The seed that [`generate`] turns into this map.
    pub seed: u64,
    /// The map.
    pub map: CraftMap,
    /// The sum over the sequence tasks of myopic minus optimal steps.
    pub loss: u64,
    /// The myopic steps per task.
    pub myopic: Vec<Option<u32>>,
    /// The optimal steps per task.
    pub optimal: Vec<Option<u32>>,
}

/// Scores `map` on the sequence tasks (`automaton` built from the built-in
/// `sequence` set with the craft vocabulary). A task that neither solution solves
/// adds nothing; one that only the optimal solves adds 1000.
pub fn score(map: &CraftMap, automaton: &Automaton, seed: u64) -> Candidate {
    // The default config is valid: `new` cannot fail.
    let world = CraftWorld::new(map.clone(), CraftConfig::default()).ok();
    let optimal: Vec<Option<u32>> = automaton
        .tasks()
        .iter()
        .map(|&t| world.as_ref().and_then(|w| optimal_steps(w, automaton, t)))
        .collect();
    let myopic: Vec<Option<u32>> = SEQUENCES.iter().map(|s| myopic_steps(map, s)).collect();
    let loss = myopic
        .iter()
        .zip(&optimal)
        .map(|(m, o)| match (m, o) {
            (Some(m), Some(o)) => u64::from(m.saturating_sub(*o)),
            (None, Some(_)) => 1000,
            _ => 0,
        })
        .sum();
    Candidate {
        seed,
        map: map.clone(),
        loss,
        myopic,
        optimal,
    }
}

/// The automaton of the built-in sequence tasks over the craft vocabulary.
pub fn sequence_automaton() -> Result<Automaton, AutomatonError> {
    let vocab = crate::env::craft::vocab();
    // The built-in set parses with the craft vocabulary.
    let Ok(mut set) = TaskSet::load("sequence", Some(&vocab)) else {
        return Err(AutomatonError::NoTasks);
    };
    let fs = set.formulas();
    Automaton::build(&mut set.store, &set.vocab, &fs, &Alphabet::AllLabels)
}

/// Generates `candidates` maps (their seeds drawn from `seed`), scores each, and
/// returns the `keep` with the largest loss, largest first (ties: earlier first).
/// `progress` is called after each candidate.
pub fn search(
    candidates: usize,
    keep: usize,
    seed: u64,
    mut progress: impl FnMut(),
) -> Result<Vec<Candidate>, AutomatonError> {
    let automaton = sequence_automaton()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut all: Vec<Candidate> = Vec::with_capacity(candidates);
    for _ in 0..candidates {
        let s: u64 = rng.random();
        all.push(score(&generate(s), &automaton, s));
        progress();
    }
    all.sort_by_key(|c| std::cmp::Reverse(c.loss));
    all.truncate(keep);
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn myopic_is_never_better_than_optimal() {
        let a = sequence_automaton().unwrap();
        for i in 0..10 {
            let m = CraftMap::load(&i.to_string()).unwrap();
            let c = score(&m, &a, 0);
            for (my, op) in c.myopic.iter().zip(&c.optimal) {
                assert!(my.unwrap() >= op.unwrap(), "map {i}");
            }
        }
    }

    #[test]
    fn search_keeps_the_worst_maps_first() {
        let mut n = 0;
        let r = search(20, 3, 1, || n += 1).unwrap();
        assert_eq!(n, 20);
        assert_eq!(r.len(), 3);
        assert!(r[0].loss >= r[1].loss && r[1].loss >= r[2].loss);
        assert_eq!(generate(r[0].seed), r[0].map);
    }
}
