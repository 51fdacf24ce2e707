//! Tabular Q-functions: a table of values per member, state and action.

/// The Q-values of several members (sub-tasks, options, or task × automaton state)
/// over a discrete state space, laid out `[member][state][action]` so that the
/// values of one state are contiguous. The state space may grow
/// ([`QTable::ensure`]), for environments whose states are discovered as they come.
#[derive(Clone, Debug, PartialEq)]
pub struct QTable {
    n_members: usize,
    n_states: usize,
    n_actions: usize,
    init: f32,
    q: Vec<f32>,
}

impl QTable {
    /// A table of `members × states × actions` values, all `init`.
    pub fn new(members: usize, states: usize, actions: usize, init: f32) -> QTable {
        QTable {
            n_members: members,
            n_states: states,
            n_actions: actions,
            init,
            q: vec![init; members * states * actions],
        }
    }

    /// The number of states the table holds.
    pub fn num_states(&self) -> usize {
        self.n_states
    }

    /// Makes room for `state` (new states hold the initial value), doubling the
    /// table so that growth costs amortised constant time per state.
    #[inline]
    pub fn ensure(&mut self, state: usize) {
        if state >= self.n_states {
            self.grow((state + 1).max(2 * self.n_states));
        }
    }

    #[cold]
    fn grow(&mut self, states: usize) {
        let (old, row) = (self.n_states * self.n_actions, states * self.n_actions);
        let mut q = vec![self.init; self.n_members * row];
        for m in 0..self.n_members {
            q[m * row..m * row + old].copy_from_slice(&self.q[m * old..(m + 1) * old]);
        }
        (self.q, self.n_states) = (q, states);
    }

    /// Replaces all values by `values` (a checkpoint's), which hold this table's
    /// members and actions over at least as many states.
    pub fn set_values(&mut self, values: Vec<f32>) -> Result<(), String> {
        let per_state = self.n_members * self.n_actions;
        if values.len() < self.q.len() || !values.len().is_multiple_of(per_state.max(1)) {
            return Err(format!(
                "{} values where at least {} (a multiple of {per_state}) expected",
                values.len(),
                self.q.len()
            ));
        }
        self.n_states = values.len() / per_state.max(1);
        self.q = values;
        Ok(())
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.n_actions
    }

    #[inline]
    fn at(&self, member: usize, state: usize) -> usize {
        (member * self.n_states + state) * self.n_actions
    }

    /// The values of `member` in `state`, one per action.
    #[inline]
    pub fn values(&self, member: usize, state: usize) -> &[f32] {
        let i = self.at(member, state);
        &self.q[i..i + self.n_actions]
    }

    /// The largest value of `member` in `state`.
    #[inline]
    pub fn max(&self, member: usize, state: usize) -> f32 {
        self.values(member, state)
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, f32::max)
    }

    /// The first action of largest value.
    #[inline]
    pub fn argmax(&self, member: usize, state: usize) -> usize {
        argmax(self.values(member, state))
    }

    /// Moves `Q(member, state, action)` towards `target` by `alpha`.
    #[inline]
    pub fn update(&mut self, member: usize, state: usize, action: usize, target: f32, alpha: f32) {
        let i = self.at(member, state) + action;
        let q = &mut self.q[i];
        *q += alpha * (target - *q);
    }

    /// All values, flat.
    pub fn as_slice(&self) -> &[f32] {
        &self.q
    }

    /// All values, flat and mutable (for restoring a checkpoint).
    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.q
    }
}

/// The first index of the largest value.
#[inline]
pub fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate().skip(1) {
        if v > values[best] {
            best = i;
        }
    }
    best
}

/// A uniformly random index among the largest values (`rand01` in [0, 1)), so that
/// an untrained agent does not always pick the first action.
#[inline]
pub fn argmax_random_tie(values: &[f32], rand01: f32) -> usize {
    let best = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let ties = values.iter().filter(|&&v| v == best).count();
    let pick = ((rand01 * ties as f32) as usize).min(ties - 1);
    values
        .iter()
        .enumerate()
        .filter(|(_, &v)| v == best)
        .nth(pick)
        .map_or(0, |(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn update_with_alpha_one_sets_the_target() {
        let mut t = QTable::new(2, 3, 4, 0.0);
        t.update(1, 2, 3, 0.5, 1.0);
        assert_eq!(t.values(1, 2), &[0.0, 0.0, 0.0, 0.5]);
        assert_eq!(t.max(1, 2), 0.5);
        assert_eq!(t.argmax(1, 2), 3);
        assert_eq!(t.values(0, 2), &[0.0; 4]);
        t.update(1, 2, 3, 1.0, 0.5);
        assert_eq!(t.values(1, 2)[3], 0.75);
    }

    #[test]
    fn ties_are_broken_uniformly() {
        let v = [1.0, 0.0, 1.0, 1.0];
        assert_eq!(argmax(&v), 0);
        assert_eq!(argmax_random_tie(&v, 0.0), 0);
        assert_eq!(argmax_random_tie(&v, 0.5), 2);
        assert_eq!(argmax_random_tie(&v, 0.99), 3);
    }
}
