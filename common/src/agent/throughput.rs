//! Learner throughput on a trivially cheap environment (ignored tests; run in release):
//! `cargo test --release -p cursus-common throughput -- --ignored --nocapture`.
//!
//! The corridor's step costs a few nanoseconds, so the figures are the learners' own cost per
//! step, to set against the bench targets (≥ 3.5 M SARSA(λ) steps/s on Block Dude and ≥ 10 M
//! Q-learning steps/s on KeyCorridor per core, environment included).

use super::test_environments::{CodedCorridor, Corridor};
use super::{QLearning, QLearningConfig, QTable, SarsaLambda, SarsaLambdaConfig, TileWeights};
use crate::rng::Rng;
use std::time::Instant;

/// Nanoseconds this thread has spent on a CPU (Linux `schedstat`), if available: on a shared
/// machine it is a fairer clock than wall time.
fn thread_cpu_nanoseconds() -> Option<u64> {
    let schedstat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    schedstat.split_whitespace().next()?.parse().ok()
}

/// Runs `episodes` learning episodes through `run` (each returns its step count) and returns
/// nanoseconds per step on the CPU (wall time where that clock is unavailable) and the steps.
fn nanoseconds_per_step(episodes: u64, mut run: impl FnMut(u64) -> u64) -> (f64, u64) {
    let cpu_start = thread_cpu_nanoseconds();
    let wall_start = Instant::now();
    let steps: u64 = (0..episodes).map(&mut run).sum();
    let wall = wall_start.elapsed().as_nanos() as f64;
    let elapsed = match (cpu_start, thread_cpu_nanoseconds()) {
        (Some(start), Some(end)) => (end - start) as f64,
        _ => wall,
    };
    (elapsed / steps as f64, steps)
}

#[test]
#[ignore = "throughput measurement; run in release with --ignored --nocapture"]
fn sarsa_lambda_nanoseconds_per_step() {
    let mut env = Corridor::new(30, 100);
    let mut weights = TileWeights::new();
    let mut learner = SarsaLambda::new(SarsaLambdaConfig::default());
    let mut rng = Rng::new(1);
    let (per_step, steps) = nanoseconds_per_step(100_000, |episode| {
        learner
            .run_episode(&mut env, episode, &mut weights, &mut rng, None)
            .steps
    });
    println!(
        "SARSA(λ): {per_step:.1} ns/step ({:.2} M steps/s) over {steps} steps, {} tiles",
        1e3 / per_step,
        weights.tile_count()
    );
    assert!(steps > 1_000_000);
}

#[test]
#[ignore = "throughput measurement; run in release with --ignored --nocapture"]
fn q_learning_nanoseconds_per_step() {
    let mut env = CodedCorridor(Corridor::new(30, 100));
    let mut table = QTable::new();
    let mut learner = QLearning::new(QLearningConfig::default());
    let mut rng = Rng::new(1);
    let (per_step, steps) = nanoseconds_per_step(300_000, |episode| {
        learner
            .run_episode(&mut env, episode, &mut table, &mut rng, None)
            .steps
    });
    println!(
        "Q-learning: {per_step:.1} ns/step ({:.2} M steps/s) over {steps} steps, {} states",
        1e3 / per_step,
        table.state_count()
    );
    assert!(steps > 1_000_000);
}
