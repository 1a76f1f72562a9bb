//! The projected CPU-seconds of the 50-seed chapter-6 study (issue 25, item 2): the learning
//! steps the study takes, known from its recorded trees, times the CPU nanoseconds per learning
//! step that section 1 measures for each domain's learner.
//!
//! The steps are those `cursus experiment` prints on its `learning steps over the whole tree`
//! line (every node's evaluation, source and target, and its test phase, summed over the seeds).
//! They are a pure function of the seeds and settings (design.md §3.5), so the numbers below hold
//! for every machine and worker count; recorded on 2026-12-24 with
//! `cursus experiment --seeds 1-50` and `cursus experiment --domain keycorridor --seeds 1-50`
//! (the defaults otherwise). `cursus experiment` also prints the CPU-seconds it used, which is
//! what the projection predicts for a run from an empty cache.

use serde::Serialize;

use super::learning::LearningReport;

/// The recorded learning steps of one domain's 50-seed study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StudySteps {
    /// The domain.
    pub domain: &'static str,
    /// Learning steps of every node's evaluation over the 50 trees.
    pub tree: u64,
    /// Learning steps of every node's test phase over the 50 trees.
    pub test: u64,
}

/// Block Dude's study (586 nodes per seed, 50 seeds).
pub const BLOCK_DUDE_STUDY: StudySteps = StudySteps {
    domain: "blockdude",
    tree: 344_919_408,
    test: 726_726_733,
};

/// KeyCorridor's study (86 nodes per seed, 50 seeds).
pub const KEY_CORRIDOR_STUDY: StudySteps = StudySteps {
    domain: "keycorridor",
    tree: 8_083_068_481,
    test: 45_016_479_685,
};

/// The goal for both studies together, CPU-seconds (issue 25; ≈ 3 030 when it was set).
pub const STUDY_GOAL_CPU_SECONDS: f64 = 1_500.0;

/// One domain's projection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DomainProjection {
    /// The recorded steps.
    pub steps: StudySteps,
    /// The measured CPU nanoseconds per learning step of the domain's learner.
    pub nanoseconds_per_step: f64,
    /// (tree + test) × ns per step, in seconds.
    pub cpu_seconds: f64,
}

/// Both domains' projections.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StudyProjection {
    /// KeyCorridor.
    pub key_corridor: DomainProjection,
    /// Block Dude.
    pub block_dude: DomainProjection,
}

impl StudyProjection {
    /// Both studies together, CPU-seconds.
    pub fn total_cpu_seconds(&self) -> f64 {
        self.key_corridor.cpu_seconds + self.block_dude.cpu_seconds
    }

    /// True within [`STUDY_GOAL_CPU_SECONDS`].
    pub fn meets_goal(&self) -> bool {
        self.total_cpu_seconds() <= STUDY_GOAL_CPU_SECONDS
    }
}

fn project(steps: StudySteps, nanoseconds_per_step: f64) -> DomainProjection {
    DomainProjection {
        steps,
        nanoseconds_per_step,
        cpu_seconds: (steps.tree + steps.test) as f64 * nanoseconds_per_step * 1e-9,
    }
}

/// The projection from section 1's measured learners.
pub fn project_study(learning: &LearningReport) -> StudyProjection {
    StudyProjection {
        key_corridor: project(
            KEY_CORRIDOR_STUDY,
            learning.key_corridor.learning_nanoseconds_per_step(),
        ),
        block_dude: project(
            BLOCK_DUDE_STUDY,
            learning.block_dude.learning_nanoseconds_per_step(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_projection_is_steps_times_nanoseconds() {
        let steps = StudySteps {
            domain: "x",
            tree: 1_000_000_000,
            test: 3_000_000_000,
        };
        // 4 G steps at 20 ns = 80 s.
        let projection = project(steps, 20.0);
        assert!((projection.cpu_seconds - 80.0).abs() < 1e-9);
        let both = StudyProjection {
            key_corridor: project(steps, 20.0),
            block_dude: project(steps, 5.0),
        };
        assert!((both.total_cpu_seconds() - 100.0).abs() < 1e-9);
        assert!(both.meets_goal());
        let slow = StudyProjection {
            key_corridor: project(steps, 400.0),
            ..both
        };
        assert!(!slow.meets_goal(), "1 620 s is over the goal");
    }
}
