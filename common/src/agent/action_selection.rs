//! Choosing an action from a row of `A` action values (`A` is the domain's action count, 1 to
//! 32): greedy (deterministic) and ε-greedy (seeded).
//!
//! ε-greedy draws from the [`Rng`] in a fixed order, which is part of the reproducibility contract:
//! 1. one `next_f64()`; if it is below ε the action is `below(A)` (uniform over all actions,
//!    the greedy ones included, as BURLAP's `EpsilonGreedy`);
//! 2. otherwise the greedy actions are the indices whose value equals the maximum; if there are
//!    several, one more draw `below(count)` picks among them in index order.

use crate::rng::Rng;

/// The ε-greedy action: uniform with probability `epsilon`, else greedy with ties broken uniformly at random.
///
/// The greedy part works on a bit mask of the actions whose value equals the greedy one (bit `a`
/// for action `a`), so it has no data-dependent branch but "is there a tie": the count of ties is
/// the mask's population count, and the `k`-th tie in index order is its `k`-th set bit.
///
/// Always inlined: it runs at every learning step, on a row the learner has just read, and was
/// left as a call (`#[inline]` is only a hint) in the bench's instance of the KeyCorridor learner.
#[inline(always)]
pub fn epsilon_greedy<const A: usize>(values: &[f32; A], epsilon: f64, rng: &mut Rng) -> usize {
    const { assert!(A >= 1 && A <= 32, "an action mask holds 1 to 32 actions") };
    if rng.next_f64() < epsilon {
        return rng.below(A);
    }
    Greedy::of(values).choose(rng)
}

/// [`epsilon_greedy`] on a row whose [`Greedy`] summary is known already: the same choice from
/// the same draws, without reading the row. Q-learning keeps each row's summary in its table
/// (`QTable::greedy`).
#[inline(always)]
pub fn epsilon_greedy_given<const A: usize>(greedy: Greedy, epsilon: f64, rng: &mut Rng) -> usize {
    const { assert!(A >= 1 && A <= 32, "an action mask holds 1 to 32 actions") };
    if rng.next_f64() < epsilon {
        return rng.below(A);
    }
    greedy.choose(rng)
}

/// What choosing from a row of action values needs of it: its maximum and the mask of the actions
/// whose value equals it (bit `a` for action `a`; never empty).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Greedy {
    /// The row's maximum.
    pub value: f32,
    /// Bit `a` set for every action `a` whose value equals the maximum.
    pub ties: u32,
}

impl Greedy {
    /// The summary of `values`. The maximum is carried along rather than read back at the index
    /// found so far, so the comparisons do not wait on a load each.
    #[inline]
    pub fn of<const A: usize>(values: &[f32; A]) -> Self {
        const { assert!(A >= 1 && A <= 32, "an action mask holds 1 to 32 actions") };
        let mut value = values[0];
        for &candidate in &values[1..] {
            if candidate > value {
                value = candidate;
            }
        }
        // A NaN first value stays the maximum (nothing compares above it) and equals nothing,
        // not even itself: the greedy action is then 0, with no tie.
        let ties = match tie_mask(values, value) {
            0 => 1,
            mask => mask,
        };
        Greedy { value, ties }
    }

    /// The greedy action, deterministically: the lowest index among the maximal values.
    #[inline]
    pub fn action(self) -> usize {
        self.ties.trailing_zeros() as usize
    }

    /// The summary of a row after its action `action` was set to `value`, from the summary
    /// before (`self`), in the row as it is now: the ties of [`Greedy::of`] of it and a maximum
    /// equal to its maximum (`==`: of 0.0 and −0.0 it may keep the other), recomputed only when
    /// the last of the maximal actions fell below the maximum.
    #[inline]
    pub fn after_set<const A: usize>(self, values: &[f32; A], action: usize, value: f32) -> Self {
        let bit = 1u32 << action;
        if value > self.value {
            Greedy { value, ties: bit }
        } else if value == self.value {
            Greedy {
                ties: self.ties | bit,
                ..self
            }
        } else if self.ties & !bit != 0 {
            Greedy {
                ties: self.ties & !bit,
                ..self
            }
        } else {
            Greedy::of(values)
        }
    }

    /// The greedy part of [`epsilon_greedy`]: the greedy action if no other action ties with it,
    /// else one draw among the ties.
    #[inline(always)]
    fn choose(self, rng: &mut Rng) -> usize {
        let tie_count = self.ties.count_ones() as usize;
        if tie_count <= 1 {
            return self.action();
        }
        nth_set_bit(self.ties, rng.below(tie_count))
    }
}

/// Bit `a` set for every action `a` whose value equals `best`.
#[inline]
fn tie_mask<const A: usize>(values: &[f32; A], best: f32) -> u32 {
    let mut mask = 0u32;
    for (action, &value) in values.iter().enumerate() {
        mask |= u32::from(value == best) << action;
    }
    mask
}

/// The position of the `n`-th (from 0) set bit of `mask`, which has more than `n` set bits.
#[inline]
fn nth_set_bit(mut mask: u32, n: usize) -> usize {
    for _ in 0..n {
        mask &= mask - 1;
    }
    mask.trailing_zeros() as usize
}

/// The greedy action, deterministically: the lowest index among the maximal values.
#[inline]
pub fn greedy<const A: usize>(values: &[f32; A]) -> usize {
    Greedy::of(values).action()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop_assert, prop_assert_eq, proptest};

    proptest! {
        /// A summary kept up to date set by set is the summary of the row: the same ties, an
        /// equal maximum, so the same choices from the same draws.
        #[test]
        fn a_summary_kept_by_after_set_is_the_rows_summary(
            sets in proptest::collection::vec((0usize..5, -3i8..=3), 1..60),
            seed in 0u64..1000,
        ) {
            let mut row = [0.0f32; 5];
            let mut kept = Greedy::of(&row);
            for (action, value) in sets {
                // Few distinct values, so that ties and a falling maximum are common.
                let value = f32::from(value) * 0.5;
                row[action] = value;
                kept = kept.after_set(&row, action, value);
                let fresh = Greedy::of(&row);
                prop_assert_eq!(kept.ties, fresh.ties);
                prop_assert!(kept.value == fresh.value);
                let (mut first, mut second) = (Rng::new(seed), Rng::new(seed));
                prop_assert_eq!(
                    epsilon_greedy_given::<5>(kept, 0.3, &mut first),
                    epsilon_greedy(&row, 0.3, &mut second)
                );
                prop_assert_eq!(first.next_u64(), second.next_u64());
            }
        }
    }

    /// The tests' action count (KeyCorridor's and Block Dude's).
    const ACTION_COUNT: usize = 5;

    #[test]
    fn greedy_takes_the_lowest_index_among_ties() {
        assert_eq!(greedy(&[0.0, 2.0, 1.0, 2.0, -1.0]), 1);
        assert_eq!(greedy(&[0.0; 5]), 0);
        assert_eq!(greedy(&[-3.0, -2.0, -5.0, -1.5, -1.5]), 3);
    }

    #[test]
    fn ties_among_greedy_actions_are_broken_uniformly() {
        let values = [1.0, 3.0, 3.0, 0.0, 3.0];
        let mut rng = Rng::new(11);
        let mut counts = [0usize; ACTION_COUNT];
        let draws = 90_000;
        for _ in 0..draws {
            counts[epsilon_greedy(&values, 0.0, &mut rng)] += 1;
        }
        assert_eq!(counts[0], 0, "{counts:?}");
        assert_eq!(counts[3], 0, "{counts:?}");
        for tied in [1, 2, 4] {
            assert!((29_000..31_000).contains(&counts[tied]), "{counts:?}");
        }
    }

    #[test]
    fn exploration_is_uniform_over_all_actions() {
        // P(non-greedy a) = ε/5; P(greedy a) = ε/5 + (1 − ε)/ties.
        let values = [1.0, 3.0, 3.0, 0.0, 3.0];
        let epsilon = 0.3;
        let mut rng = Rng::new(5);
        let mut counts = [0usize; ACTION_COUNT];
        let draws = 200_000;
        for _ in 0..draws {
            counts[epsilon_greedy(&values, epsilon, &mut rng)] += 1;
        }
        let expected_non_greedy = epsilon / 5.0;
        let expected_greedy = epsilon / 5.0 + (1.0 - epsilon) / 3.0;
        for (action, &count) in counts.iter().enumerate() {
            let expected = if [1, 2, 4].contains(&action) {
                expected_greedy
            } else {
                expected_non_greedy
            };
            let frequency = count as f64 / draws as f64;
            assert!(
                (frequency - expected).abs() < 0.005,
                "action {action}: {frequency} vs {expected}"
            );
        }
    }

    #[test]
    fn a_unique_maximum_is_taken_without_exploration() {
        let mut rng = Rng::new(3);
        for _ in 0..1000 {
            assert_eq!(epsilon_greedy(&[0.0, 0.0, 0.0, 0.5, 0.0], 0.0, &mut rng), 3);
        }
    }

    #[test]
    fn other_action_counts_choose_among_their_own_actions() {
        // Three actions, all equal: exploration (ε = 1) and tie-breaking (ε = 0) are each uniform
        // over the three, never beyond them.
        for epsilon in [0.0, 1.0] {
            let mut rng = Rng::new(8);
            let mut counts = [0usize; 3];
            for _ in 0..30_000 {
                counts[epsilon_greedy(&[0.0f32; 3], epsilon, &mut rng)] += 1;
            }
            assert!(
                counts.iter().all(|&count| (9_500..10_500).contains(&count)),
                "ε = {epsilon}: {counts:?}"
            );
        }
        assert_eq!(greedy(&[1.0, 2.0]), 1);
        assert_eq!(greedy(&[2.0, 2.0]), 0);
        assert_eq!(greedy(&[-1.0]), 0);
        assert_eq!(epsilon_greedy(&[-1.0], 1.0, &mut Rng::new(2)), 0);
    }

    /// The ε-greedy choice as it was first written (filter, count, nth), draw for draw.
    fn epsilon_greedy_by_filtering(
        values: &[f32; ACTION_COUNT],
        epsilon: f64,
        rng: &mut Rng,
    ) -> usize {
        if rng.next_f64() < epsilon {
            return rng.below(ACTION_COUNT);
        }
        let best_action = greedy(values);
        let best = values[best_action];
        let tie_count = values.iter().filter(|&&value| value == best).count();
        if tie_count <= 1 {
            return best_action;
        }
        let chosen_tie = rng.below(tie_count);
        values
            .iter()
            .enumerate()
            .filter(|&(_, &value)| value == best)
            .nth(chosen_tie)
            .map_or(best_action, |(action, _)| action)
    }

    #[test]
    fn the_tie_mask_chooses_as_filtering_does_and_draws_the_same() {
        // Values from a few levels (many ties), signed zeros and a NaN: every choice and the
        // generator's state after it agree with the filtering version.
        let levels = [0.0f32, -0.0, 1.5, -2.0, f32::NAN];
        let mut pick = Rng::new(21);
        let (mut mask_rng, mut filter_rng) = (Rng::new(4), Rng::new(4));
        for _ in 0..20_000 {
            let values: [f32; ACTION_COUNT] =
                std::array::from_fn(|_| levels[pick.below(levels.len())]);
            for epsilon in [0.0, 0.1, 1.0] {
                assert_eq!(
                    epsilon_greedy(&values, epsilon, &mut mask_rng),
                    epsilon_greedy_by_filtering(&values, epsilon, &mut filter_rng),
                    "{values:?}, ε = {epsilon}"
                );
                assert_eq!(mask_rng, filter_rng, "{values:?}, ε = {epsilon}");
            }
        }
    }

    #[test]
    fn same_seed_same_choices() {
        let values = [0.0; ACTION_COUNT];
        let mut first = Rng::new(9);
        let mut second = Rng::new(9);
        for _ in 0..1000 {
            assert_eq!(
                epsilon_greedy(&values, 0.1, &mut first),
                epsilon_greedy(&values, 0.1, &mut second)
            );
        }
    }
}
