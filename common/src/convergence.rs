//! "Trained to convergence" (design.md §9.4): when training on one task configuration stops.
//!
//! The rule: episodes are grouped into consecutive, non-overlapping windows of `window` episodes.
//! When a window completes, its mean return is compared with the previous window's; the window is
//! **stable** if the means differ by less than `tolerance`, an **absolute** amount in return units.
//! Training has converged after `patience` stable windows in a row (a change resets the count), and
//! stops anyway at `max_episodes` (reported as [`ConvergenceStatus::CapReached`]).
//!
//! Why absolute: in both domains a return is a goal reward minus one per step, so a tolerance of
//! 2.0 reads "the mean episode length changed by less than 2 steps" on every task, large or small,
//! and it stays meaningful when the mean return crosses 0 (a converged agent on a 50-step task
//! earns about 0), where a relative tolerance would demand ever smaller changes.
//!
//! The timeout plateau: an untrained agent that never reaches the goal earns exactly the cap's
//! return every episode, which looks perfectly stable. [`ConvergenceTracker::record_outcome`]
//! therefore counts a window as stable only if at least one of its episodes terminated (reached
//! the goal); [`ConvergenceTracker::record`], which sees returns only, cannot make that check.
//!
//! Defaults ([`ConvergenceRule::block_dude`], also [`Default`]): window 10, tolerance 2.0, patience 3,
//! cap 1000 — at least 40 episodes, in line with the dissertation's ≈ 116 source episodes per Block
//! Dude evaluation (design.md §1). KeyCorridor ([`ConvergenceRule::key_corridor`]): window 50,
//! tolerance 2.0, patience 3, cap 5000 — its episodes are longer and noisier (returns −400..+50).

/// The convergence rule (see the module header); every field is configurable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceRule {
    /// Episodes per window. Default 10 (Block Dude), 50 (KeyCorridor).
    pub window: usize,
    /// Largest change of the window mean return still counted as stable (exclusive), in return
    /// units. Default 2.0.
    pub tolerance: f64,
    /// Stable windows in a row needed to converge. Default 3.
    pub patience: usize,
    /// Episode cap per task configuration. Default 1000 (Block Dude), 5000 (KeyCorridor).
    pub max_episodes: usize,
}

impl ConvergenceRule {
    /// The Block Dude rule: window 10, tolerance 2.0, patience 3, cap 1000.
    pub const fn block_dude() -> Self {
        Self {
            window: 10,
            tolerance: 2.0,
            patience: 3,
            max_episodes: 1000,
        }
    }

    /// The KeyCorridor rule: window 50, tolerance 2.0, patience 3, cap 5000.
    pub const fn key_corridor() -> Self {
        Self {
            window: 50,
            tolerance: 2.0,
            patience: 3,
            max_episodes: 5000,
        }
    }

    /// Checks that the rule can be applied (positive sizes, a finite non-negative tolerance).
    pub fn validate(&self) -> Result<(), ConvergenceRuleError> {
        if self.window == 0 {
            return Err(ConvergenceRuleError::ZeroWindow);
        }
        if self.patience == 0 {
            return Err(ConvergenceRuleError::ZeroPatience);
        }
        if self.max_episodes == 0 {
            return Err(ConvergenceRuleError::ZeroEpisodeCap);
        }
        if !self.tolerance.is_finite() || self.tolerance < 0.0 {
            return Err(ConvergenceRuleError::InvalidTolerance {
                tolerance: self.tolerance,
            });
        }
        Ok(())
    }
}

impl Default for ConvergenceRule {
    /// [`ConvergenceRule::block_dude`].
    fn default() -> Self {
        Self::block_dude()
    }
}

/// Why a [`ConvergenceRule`] cannot be applied.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum ConvergenceRuleError {
    #[error("convergence window must be at least 1 episode")]
    ZeroWindow,
    #[error("convergence patience must be at least 1 window")]
    ZeroPatience,
    #[error("convergence episode cap must be at least 1")]
    ZeroEpisodeCap,
    #[error("convergence tolerance must be finite and non-negative, got {tolerance}")]
    InvalidTolerance { tolerance: f64 },
}

/// What to do after an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvergenceStatus {
    /// Keep training.
    Continue,
    /// The rule is met; stop.
    Converged,
    /// The episode cap was reached first; stop (count it: design.md §9.4 reports these).
    CapReached,
}

/// Applies a [`ConvergenceRule`] to the returns of one task configuration's episodes.
#[derive(Debug, Clone)]
pub struct ConvergenceTracker {
    rule: ConvergenceRule,
    episodes: usize,
    window_sum: f64,
    window_episodes: usize,
    window_reached_goal: bool,
    previous_window_mean: Option<f64>,
    stable_windows: usize,
    status: ConvergenceStatus,
}

impl ConvergenceTracker {
    /// A tracker with no episodes. A window, patience or cap of 0 is treated as 1 (see
    /// [`ConvergenceRule::validate`] to reject such rules up front).
    pub fn new(rule: ConvergenceRule) -> Self {
        let rule = ConvergenceRule {
            window: rule.window.max(1),
            patience: rule.patience.max(1),
            max_episodes: rule.max_episodes.max(1),
            ..rule
        };
        Self {
            rule,
            episodes: 0,
            window_sum: 0.0,
            window_episodes: 0,
            window_reached_goal: false,
            previous_window_mean: None,
            stable_windows: 0,
            status: ConvergenceStatus::Continue,
        }
    }

    /// Records one episode's return (no timeout-plateau check; see the module header).
    pub fn record(&mut self, episode_return: f64) -> ConvergenceStatus {
        self.record_episode(episode_return, true)
    }

    /// Records one episode; a window in which no episode terminated never counts as stable.
    pub fn record_outcome(&mut self, outcome: &crate::agent::EpisodeOutcome) -> ConvergenceStatus {
        self.record_episode(outcome.total_return, outcome.terminated)
    }

    /// Episodes recorded so far.
    pub fn episodes(&self) -> usize {
        self.episodes
    }

    /// The current status (stays `Converged` or `CapReached` once reached).
    pub fn status(&self) -> ConvergenceStatus {
        self.status
    }

    /// Stable windows in a row so far.
    pub fn stable_windows(&self) -> usize {
        self.stable_windows
    }

    /// The mean return of the last completed window, if any.
    pub fn last_window_mean(&self) -> Option<f64> {
        self.previous_window_mean
    }

    fn record_episode(&mut self, episode_return: f64, reached_goal: bool) -> ConvergenceStatus {
        self.episodes += 1;
        if self.status != ConvergenceStatus::Continue {
            return self.status;
        }
        self.window_sum += episode_return;
        self.window_episodes += 1;
        self.window_reached_goal |= reached_goal;
        if self.window_episodes == self.rule.window {
            self.close_window();
        }
        if self.status == ConvergenceStatus::Continue && self.episodes >= self.rule.max_episodes {
            self.status = ConvergenceStatus::CapReached;
        }
        self.status
    }

    fn close_window(&mut self) {
        let mean = self.window_sum / self.rule.window as f64;
        if let Some(previous) = self.previous_window_mean {
            let stable = (mean - previous).abs() < self.rule.tolerance && self.window_reached_goal;
            self.stable_windows = if stable { self.stable_windows + 1 } else { 0 };
        }
        self.previous_window_mean = Some(mean);
        self.window_sum = 0.0;
        self.window_episodes = 0;
        self.window_reached_goal = false;
        if self.stable_windows >= self.rule.patience {
            self.status = ConvergenceStatus::Converged;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::EpisodeOutcome;

    fn rule(
        window: usize,
        tolerance: f64,
        patience: usize,
        max_episodes: usize,
    ) -> ConvergenceRule {
        ConvergenceRule {
            window,
            tolerance,
            patience,
            max_episodes,
        }
    }

    /// Feeds returns until the tracker stops; the episode count and status at the stop.
    fn run(
        tracker: &mut ConvergenceTracker,
        returns: impl IntoIterator<Item = f64>,
    ) -> (usize, ConvergenceStatus) {
        for episode_return in returns {
            let status = tracker.record(episode_return);
            if status != ConvergenceStatus::Continue {
                return (tracker.episodes(), status);
            }
        }
        (tracker.episodes(), ConvergenceStatus::Continue)
    }

    #[test]
    fn constant_returns_converge_after_patience_plus_one_windows() {
        let mut tracker = ConvergenceTracker::new(rule(10, 2.0, 3, 1000));
        let (episodes, status) = run(&mut tracker, std::iter::repeat(40.0));
        assert_eq!((episodes, status), (40, ConvergenceStatus::Converged));
        assert_eq!(tracker.last_window_mean(), Some(40.0));
    }

    #[test]
    fn a_learning_curve_converges_once_it_flattens() {
        // Returns rise by 1 per episode (window means differ by 10) for 100 episodes, then stay
        // at 40 ± 1. Window 11 (mean 40) still differs from window 10 (mean 34.5); windows 12, 13
        // and 14 are stable, so training converges at the end of window 14 (episode 140).
        let curve = (0..).map(|episode: i32| {
            if episode < 100 {
                f64::from(episode) - 60.0
            } else {
                40.0 + if episode % 2 == 0 { 1.0 } else { -1.0 }
            }
        });
        let mut tracker = ConvergenceTracker::new(rule(10, 2.0, 3, 1000));
        assert_eq!(
            run(&mut tracker, curve),
            (140, ConvergenceStatus::Converged)
        );
    }

    #[test]
    fn a_change_resets_the_patience() {
        // Window means 0, 0, 0, 5, 5, 5, 5: stable, stable, change, stable, stable, stable.
        let means = [0.0, 0.0, 0.0, 5.0, 5.0, 5.0, 5.0];
        let returns = means.iter().flat_map(|&mean| std::iter::repeat_n(mean, 4));
        let mut tracker = ConvergenceTracker::new(rule(4, 1.0, 3, 1000));
        assert_eq!(
            run(&mut tracker, returns),
            (28, ConvergenceStatus::Converged)
        );
    }

    #[test]
    fn changes_at_the_tolerance_are_not_stable() {
        // Means alternate by exactly the tolerance: never "less than", so the cap is reached.
        let returns = (0..).map(|episode| if (episode / 5) % 2 == 0 { 0.0 } else { 2.0 });
        let mut tracker = ConvergenceTracker::new(rule(5, 2.0, 2, 300));
        assert_eq!(
            run(&mut tracker, returns),
            (300, ConvergenceStatus::CapReached)
        );
        assert_eq!(tracker.stable_windows(), 0);
    }

    #[test]
    fn the_status_sticks_once_training_should_stop() {
        let mut tracker = ConvergenceTracker::new(rule(1, 1.0, 1, 100));
        assert_eq!(tracker.record(3.0), ConvergenceStatus::Continue);
        assert_eq!(tracker.record(3.5), ConvergenceStatus::Converged);
        assert_eq!(tracker.record(-90.0), ConvergenceStatus::Converged);
        assert_eq!(tracker.episodes(), 3);

        let mut capped = ConvergenceTracker::new(rule(10, 1.0, 1, 3));
        assert_eq!(
            run(&mut capped, std::iter::repeat(1.0)),
            (3, ConvergenceStatus::CapReached)
        );
        assert_eq!(capped.record(1.0), ConvergenceStatus::CapReached);
    }

    #[test]
    fn converging_on_the_last_allowed_episode_counts_as_converged() {
        let mut tracker = ConvergenceTracker::new(rule(2, 1.0, 1, 4));
        assert_eq!(
            run(&mut tracker, std::iter::repeat(7.0)),
            (4, ConvergenceStatus::Converged)
        );
    }

    #[test]
    fn a_plateau_of_timeouts_is_not_convergence() {
        let timeout = EpisodeOutcome {
            total_return: -100.0,
            steps: 100,
            terminated: false,
        };
        let success = EpisodeOutcome {
            total_return: 40.0,
            steps: 11,
            terminated: true,
        };
        let mut tracker = ConvergenceTracker::new(rule(10, 2.0, 3, 1000));
        for _ in 0..200 {
            assert_eq!(
                tracker.record_outcome(&timeout),
                ConvergenceStatus::Continue
            );
        }
        let mut status = ConvergenceStatus::Continue;
        while status == ConvergenceStatus::Continue {
            status = tracker.record_outcome(&success);
        }
        // Window 21 (the first successes) changes the mean; 22, 23, 24 are stable.
        assert_eq!(
            (tracker.episodes(), status),
            (240, ConvergenceStatus::Converged)
        );

        // Returns alone cannot tell the plateau apart.
        let mut returns_only = ConvergenceTracker::new(rule(10, 2.0, 3, 1000));
        assert_eq!(
            run(&mut returns_only, std::iter::repeat(-100.0)),
            (40, ConvergenceStatus::Converged)
        );
    }

    #[test]
    fn invalid_rules_are_reported_and_defaults_are_valid() {
        assert_eq!(
            rule(0, 1.0, 1, 1).validate(),
            Err(ConvergenceRuleError::ZeroWindow)
        );
        assert_eq!(
            rule(1, 1.0, 0, 1).validate(),
            Err(ConvergenceRuleError::ZeroPatience)
        );
        assert_eq!(
            rule(1, 1.0, 1, 0).validate(),
            Err(ConvergenceRuleError::ZeroEpisodeCap)
        );
        assert!(matches!(
            rule(1, f64::NAN, 1, 1).validate(),
            Err(ConvergenceRuleError::InvalidTolerance { .. })
        ));
        assert_eq!(
            rule(1, -1.0, 1, 1).validate(),
            Err(ConvergenceRuleError::InvalidTolerance { tolerance: -1.0 })
        );
        for preset in [
            ConvergenceRule::default(),
            ConvergenceRule::block_dude(),
            ConvergenceRule::key_corridor(),
        ] {
            assert_eq!(preset.validate(), Ok(()));
            assert!(preset.max_episodes >= (preset.patience + 1) * preset.window);
        }
        // A zero window is applied as 1 rather than dividing by zero.
        let mut tracker = ConvergenceTracker::new(rule(0, 1.0, 1, 10));
        assert_eq!(
            run(&mut tracker, std::iter::repeat(1.0)),
            (2, ConvergenceStatus::Converged)
        );
    }
}
