//! Section 1: learning throughput on one thread ("per core"), learning included (agent updates
//! and environment), over a fixed wall time per measurement.
//!
//! - KeyCorridor: tabular Q-learning (`KeyCorridorLearner::episode`, no visited set) on the
//!   shipped S4R3 target training layouts, KeyCorridorConfig { room_size 4, num_rows 3, max_steps 400 };
//!   one environment per layout and one Q-table shared by all, episodes cycling over the layouts
//!   (as the Python peer does).
//! - Block Dude: SARSA(λ) (`BlockDudeLearner::episode`) on the shipped target `pit`, 100-step
//!   cap, one set of tile weights learning throughout.
//!
//! Both use the domains' default settings, through the learners that evaluations run: their
//! episodes are the machine code compiled in cursus-common, not copies instantiated here (the
//! learners are generic, and a crate that names a generic function with its types compiles a copy
//! of its own, with its own profile settings). Rates are given per wall second and per second
//! of the thread's CPU time.
//!
//! Beside each learner, its environment alone: the same environments stepped with uniformly random
//! actions and no learner, for 2/5 of the measurement time, so that a learning step's cost splits
//! into the environment's share and the learner's; their ratio (CPU ns per learning step ÷ CPU ns
//! per environment step) beside its goal (issue 25: KeyCorridor ≤ 1.4×, Block Dude ≤ 4×). The two
//! take turns, [`TURNS`] slices each, so that both see the same machine: on a shared host whose
//! speed changes within seconds, a learner timed first and its environment timed after gave
//! ratios from 2.8× to 5.8× for one binary. Below
//! both, the floor ([`super::floor_learner`]): a dense-array Q-learner on a grid of KeyCorridor's
//! size, for 2/5 of the measurement time.

use std::time::Duration;

use cursus_common::domain::blockdude::env::BlockDude;
use cursus_common::domain::blockdude::learner::BlockDudeLearner;
use cursus_common::domain::blockdude::BlockDudeTasks;
use cursus_common::domain::blockdude::TileWeights;
use cursus_common::domain::keycorridor::env::{KeyCorridor, KeyCorridorConfig};
use cursus_common::domain::keycorridor::learner::KeyCorridorLearner;
use cursus_common::domain::keycorridor::task_file::KeyCorridorTaskSet;
use cursus_common::domain::keycorridor::QTable;
use cursus_common::env::Environment;
use cursus_common::evaluation::Learner;
use cursus_common::registry::DomainKind;
use cursus_common::rng::Rng;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use super::clock::Stopwatch;
use super::floor_learner::FloorLearner;

/// KeyCorridor target: Q-learning steps per second per core.
pub const KEY_CORRIDOR_TARGET_STEPS_PER_SECOND: f64 = 10e6;
/// Block Dude target: SARSA(λ) steps per second per core.
pub const BLOCK_DUDE_TARGET_STEPS_PER_SECOND: f64 = 3.5e6;
/// KeyCorridor goal: a learning step costs at most this many environment steps.
pub const KEY_CORRIDOR_TARGET_RATIO: f64 = 1.4;
/// Block Dude goal: a learning step costs at most this many environment steps.
pub const BLOCK_DUDE_TARGET_RATIO: f64 = 4.0;

/// One fixed-duration throughput measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Throughput {
    /// Learning steps taken.
    pub steps: u64,
    /// Episodes run.
    pub episodes: u64,
    /// Wall seconds.
    pub wall_seconds: f64,
    /// CPU seconds of the measuring thread (equal to `wall_seconds` if that clock is unavailable).
    pub cpu_seconds: f64,
    /// Steps per wall second.
    pub steps_per_wall_second: f64,
    /// Steps per CPU second.
    pub steps_per_cpu_second: f64,
}

impl Throughput {
    /// Runs `episode` (given the episode number, it returns the episode's step count) until
    /// `duration` of wall time has passed (at least one episode).
    pub fn measure(duration: Duration, mut episode: impl FnMut(u64) -> u64) -> Self {
        let stopwatch = Stopwatch::start();
        let (mut steps, mut episodes) = (0u64, 0u64);
        loop {
            steps += episode(episodes);
            episodes += 1;
            if stopwatch.wall() >= duration {
                break;
            }
        }
        let wall_seconds = stopwatch.wall().as_secs_f64();
        let cpu_seconds = stopwatch
            .cpu()
            .map_or(wall_seconds, |cpu| cpu.as_secs_f64());
        Self::of(steps, episodes, wall_seconds, cpu_seconds)
    }

    /// The measurement of these counts and times.
    fn of(steps: u64, episodes: u64, wall_seconds: f64, cpu_seconds: f64) -> Self {
        Self {
            steps,
            episodes,
            wall_seconds,
            cpu_seconds,
            steps_per_wall_second: steps as f64 / wall_seconds,
            steps_per_cpu_second: steps as f64 / cpu_seconds.max(1e-9),
        }
    }

    /// This measurement and `more` as one: counts and times summed.
    fn and(self, more: Self) -> Self {
        Self::of(
            self.steps + more.steps,
            self.episodes + more.episodes,
            self.wall_seconds + more.wall_seconds,
            self.cpu_seconds + more.cpu_seconds,
        )
    }
}

/// What an episode of [`measure_in_turns`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Turn {
    /// A learning episode.
    Learning,
    /// An episode of the environment alone, random actions and no learner.
    EnvironmentAlone,
}

/// Slices of each kind in a paired measurement.
pub const TURNS: u32 = 10;

/// The learner for `duration` and its environment alone for 2/5 of it, in [`TURNS`] turns each,
/// the learner first: `episode(turn, n)` runs episode `n` of that kind (numbered on across the
/// turns) and returns its steps. Returns the learning and the environment-alone measurements.
fn measure_in_turns(
    duration: Duration,
    mut episode: impl FnMut(Turn, u64) -> u64,
) -> (Throughput, Throughput) {
    let learning_slice = duration / TURNS;
    let alone_slice = duration.mul_f64(ENVIRONMENT_ALONE_SHARE) / TURNS;
    let mut learning = Throughput::of(0, 0, 0.0, 0.0);
    let mut alone = Throughput::of(0, 0, 0.0, 0.0);
    for _ in 0..TURNS {
        let done = learning.episodes;
        learning = learning.and(Throughput::measure(learning_slice, |n| {
            episode(Turn::Learning, done + n)
        }));
        let done = alone.episodes;
        alone = alone.and(Throughput::measure(alone_slice, |n| {
            episode(Turn::EnvironmentAlone, done + n)
        }));
    }
    (learning, alone)
}

/// One learner on one domain, beside its target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearningFigure {
    /// What was measured.
    pub name: String,
    /// The measurement.
    pub throughput: Throughput,
    /// The target, steps per second per core.
    pub target_steps_per_second: f64,
    /// Table size at the end (Q-table states or stored tiles): shows learning happened.
    pub table_entries: usize,
    /// The same environments stepped with random actions and no learner.
    pub environment_alone: Throughput,
    /// The goal for [`LearningFigure::ratio`]: at most this many environment steps per learning step.
    pub target_ratio: f64,
}

impl LearningFigure {
    /// True if the CPU-time rate reaches the target.
    pub fn meets_target(&self) -> bool {
        self.throughput.steps_per_cpu_second >= self.target_steps_per_second
    }

    /// CPU nanoseconds per learning step, environment included.
    pub fn learning_nanoseconds_per_step(&self) -> f64 {
        1e9 / self.throughput.steps_per_cpu_second.max(1e-9)
    }

    /// CPU nanoseconds per step of the environment alone.
    pub fn environment_nanoseconds_per_step(&self) -> f64 {
        1e9 / self.environment_alone.steps_per_cpu_second.max(1e-9)
    }

    /// CPU nanoseconds per learning step ÷ CPU nanoseconds per environment step.
    pub fn ratio(&self) -> f64 {
        self.learning_nanoseconds_per_step() / self.environment_nanoseconds_per_step()
    }

    /// True if [`LearningFigure::ratio`] is within its goal.
    pub fn meets_target_ratio(&self) -> bool {
        self.ratio() <= self.target_ratio
    }
}

/// Share of the measurement time given to each environment alone.
const ENVIRONMENT_ALONE_SHARE: f64 = 0.4;

/// One episode of uniformly random actions from `reset(seed)` until it terminates or is truncated;
/// returns its step count.
fn random_episode<E: Environment>(env: &mut E, seed: u64, rng: &mut Rng) -> u64 {
    std::hint::black_box(env.reset(seed));
    let mut steps = 0;
    loop {
        let step = env.step(rng.below(env.action_count()));
        steps += 1;
        let ended = step.terminated || step.truncated;
        std::hint::black_box(step);
        if ended {
            return steps;
        }
    }
}

/// Section 1's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearningReport {
    /// KeyCorridor S4R3 Q-learning.
    pub key_corridor: LearningFigure,
    /// Block Dude `pit` SARSA(λ).
    pub block_dude: LearningFigure,
    /// The dense-array floor learner ([`super::floor_learner`]).
    pub floor: Throughput,
}

impl LearningReport {
    /// CPU nanoseconds per step of the floor learner.
    pub fn floor_nanoseconds_per_step(&self) -> f64 {
        1e9 / self.floor.steps_per_cpu_second.max(1e-9)
    }
}

/// Measures both learners for `duration` each, and the floor for 2/5 of it.
pub fn measure_learning(duration: Duration) -> LearningReport {
    LearningReport {
        key_corridor: measure_key_corridor(duration),
        block_dude: measure_block_dude(duration),
        floor: measure_floor(duration.mul_f64(ENVIRONMENT_ALONE_SHARE)),
    }
}

/// The floor learner's ([`FloorLearner`]) throughput over `duration`.
pub fn measure_floor(duration: Duration) -> Throughput {
    let mut learner = FloorLearner::default();
    let mut rng = Rng::new(1);
    Throughput::measure(duration, |_| learner.run_episode(&mut rng).0)
}

/// Q-learning on the shipped KeyCorridor S4R3 target training layouts.
pub fn measure_key_corridor(duration: Duration) -> LearningFigure {
    let task_set = TaskSet::shipped(DomainKind::KeyCorridor);
    let set: &KeyCorridorTaskSet = task_set
        .tasks_as()
        .expect("the shipped KeyCorridor set is a KeyCorridor set");
    let config = KeyCorridorConfig {
        room_size: 4,
        num_rows: 3,
        max_steps: 400,
    };
    let mut layouts: Vec<(KeyCorridor, u64)> = set
        .target_training_seeds
        .iter()
        .map(|&seed| (KeyCorridor::new(config), seed))
        .collect();
    let mut learner =
        KeyCorridorLearner::new(&EvaluationSettings::default_for(DomainKind::KeyCorridor));
    let mut table = QTable::new();
    let mut rng = Rng::new(1);
    let layout_count = layouts.len() as u64;
    let (throughput, environment_alone) = measure_in_turns(duration, |turn, episode| {
        let (env, seed) = &mut layouts[(episode % layout_count) as usize];
        match turn {
            Turn::Learning => {
                learner
                    .episode(env, *seed, &mut table, &mut rng, None)
                    .steps
            }
            Turn::EnvironmentAlone => random_episode(env, *seed, &mut rng),
        }
    });
    LearningFigure {
        name: format!(
            "KeyCorridor S4R3 Q-learning ({} layouts)",
            set.target_training_seeds.len()
        ),
        throughput,
        target_steps_per_second: KEY_CORRIDOR_TARGET_STEPS_PER_SECOND,
        table_entries: table.state_count(),
        environment_alone,
        target_ratio: KEY_CORRIDOR_TARGET_RATIO,
    }
}

/// SARSA(λ) on the shipped Block Dude target `pit`.
pub fn measure_block_dude(duration: Duration) -> LearningFigure {
    let task_set = TaskSet::shipped(DomainKind::BlockDude);
    let BlockDudeTasks { target, .. } = task_set
        .tasks_as()
        .expect("the shipped Block Dude set is a Block Dude set");
    let settings = EvaluationSettings::default_for(DomainKind::BlockDude);
    let mut env = BlockDude::new(target.clone(), settings.episode_step_cap);
    let mut learner = BlockDudeLearner::new(&settings);
    let mut weights = TileWeights::new();
    let mut rng = Rng::new(1);
    let (throughput, environment_alone) = measure_in_turns(duration, |turn, _| match turn {
        Turn::Learning => {
            learner
                .episode(&mut env, 0, &mut weights, &mut rng, None)
                .steps
        }
        Turn::EnvironmentAlone => random_episode(&mut env, 0, &mut rng),
    });
    LearningFigure {
        name: format!("Block Dude {} SARSA(λ)", target.name()),
        throughput,
        target_steps_per_second: BLOCK_DUDE_TARGET_STEPS_PER_SECOND,
        table_entries: weights.tile_count(),
        environment_alone,
        target_ratio: BLOCK_DUDE_TARGET_RATIO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_learner_and_its_environment_take_turns_and_number_their_episodes_on() {
        let mut seen: Vec<(Turn, u64)> = Vec::new();
        let (learning, alone) = measure_in_turns(Duration::from_millis(20), |turn, n| {
            seen.push((turn, n));
            std::thread::sleep(Duration::from_micros(200));
            3
        });
        // Each kind's episodes are numbered 0, 1, 2, … across its turns, and count 3 steps each.
        for (turn, figure) in [(Turn::Learning, learning), (Turn::EnvironmentAlone, alone)] {
            let numbers: Vec<u64> = seen
                .iter()
                .filter(|(t, _)| *t == turn)
                .map(|&(_, n)| n)
                .collect();
            assert_eq!(
                numbers,
                (0..figure.episodes).collect::<Vec<_>>(),
                "{turn:?}"
            );
            assert_eq!(figure.steps, 3 * figure.episodes);
        }
        // The kinds alternate in TURNS runs each, the learner first.
        let mut runs = seen.clone();
        runs.dedup_by_key(|(turn, _)| *turn);
        let kinds: Vec<Turn> = runs.iter().map(|&(turn, _)| turn).collect();
        let expected: Vec<Turn> = (0..TURNS)
            .flat_map(|_| [Turn::Learning, Turn::EnvironmentAlone])
            .collect();
        assert_eq!(kinds, expected);
        // 2 ms learning slices and 0.8 ms environment slices, ten of each.
        assert!(learning.wall_seconds >= 0.02 && alone.wall_seconds >= 0.008);
    }

    #[test]
    fn short_measurements_learn_and_count_steps() {
        let report = measure_learning(Duration::from_millis(50));
        for figure in [&report.key_corridor, &report.block_dude] {
            let throughput = figure.throughput;
            assert!(throughput.episodes >= 1, "{figure:?}");
            assert!(throughput.steps >= throughput.episodes, "{figure:?}");
            assert!(throughput.wall_seconds >= 0.05, "{figure:?}");
            assert!(throughput.cpu_seconds > 0.0, "{figure:?}");
            assert!(throughput.steps_per_wall_second > 0.0, "{figure:?}");
            assert!(figure.table_entries > 0, "{figure:?}");
        }
        assert_eq!(report.block_dude.name, "Block Dude pit SARSA(λ)");
        // Random actions rarely reach an exit, so the episodes end mostly by their caps (400 steps
        // on KeyCorridor S4R3, the Block Dude protocol's 100): never more steps than that.
        let block_dude_cap =
            EvaluationSettings::default_for(DomainKind::BlockDude).episode_step_cap;
        for (figure, cap) in [
            (&report.key_corridor, 400),
            (&report.block_dude, block_dude_cap as u64),
        ] {
            let alone = figure.environment_alone;
            assert!(alone.episodes >= 1, "{figure:?}");
            assert!(alone.steps >= alone.episodes, "{figure:?}");
            assert!(alone.steps <= alone.episodes * cap, "{figure:?}");
            let share = Duration::from_millis(50).mul_f64(ENVIRONMENT_ALONE_SHARE);
            assert!(alone.wall_seconds >= share.as_secs_f64(), "{figure:?}");
            assert!(alone.cpu_seconds > 0.0, "{figure:?}");
            assert!(figure.ratio() > 0.0, "{figure:?}");
        }
        assert!(report.floor.steps >= report.floor.episodes, "{report:?}");
        assert!(report.floor_nanoseconds_per_step() > 0.0, "{report:?}");
    }

    #[test]
    fn a_measurement_runs_for_its_duration() {
        let throughput = Throughput::measure(Duration::from_millis(20), |_| 3);
        assert!(throughput.wall_seconds >= 0.02);
        assert_eq!(throughput.steps, 3 * throughput.episodes);
    }
}
