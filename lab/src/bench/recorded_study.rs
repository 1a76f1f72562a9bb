//! A recorded chapter-6 study, replayed on the simulated cluster ([`super::simulated_cluster`]):
//! the `nodes.csv` of a `cursus experiment` (every node of every seed: its train score, steps and
//! episodes, its test score and test-phase steps), answering each evaluation job and test job of
//! a rerun of that experiment with the recorded numbers after `steps ÷ rate` virtual seconds.
//!
//! A job is found by its seed, which names its run seed and node (design.md §3.5: the node seed
//! `node_seed(run seed)` of an evaluation, the test seed of a test phase); the job's node must be
//! the recorded one. The recording keeps no policies and no per-episode returns: each answer's
//! child policy is the task set's fresh one, its source costs are counted as target costs, and
//! its test curve repeats the test score. The jobs an experiment runs, and how long each takes,
//! do not depend on those numbers (every node is evaluated and tested), so the virtual times are
//! the recorded experiment's; its figures are not.

use std::path::Path;

use cursus_common::curriculum::Curriculum;
use cursus_common::evaluation::TestOutcome;
use cursus_common::node_result::NodeResult;
use cursus_common::task_set::TaskSet;
use cursus_coordinator::evaluator::{EvaluationJob, TestJob};
use rustc_hash::FxHashMap;

use super::simulated_cluster::{RecordedNode, Recording};
use crate::experiment::test_phase::test_seed;

/// The columns the recording needs, as `cursus experiment` writes them.
const COLUMNS: [&str; 6] = [
    "seed",
    "curriculum",
    "train_score",
    "test_score",
    "steps",
    "test_steps",
];

/// A recorded `nodes.csv` that cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum RecordedStudyError {
    /// The file cannot be read.
    #[error("cannot read the recorded study {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A line is not what `cursus experiment` writes.
    #[error("{path} line {line}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// One recorded node of one seed.
#[derive(Debug, Clone, PartialEq)]
struct StudyNode {
    node: Curriculum,
    result: NodeResult,
    test_score: f64,
    test_steps: u64,
}

/// A recorded study: every node of every seed, found by job seed.
#[derive(Debug, Clone)]
pub struct RecordedStudy {
    /// The run seeds, in file order.
    pub seeds: Vec<u64>,
    /// The learner's rate the durations assume, steps per second.
    pub steps_per_second: f64,
    /// Evaluation jobs by node seed.
    evaluations: FxHashMap<u64, usize>,
    /// Test jobs by test seed.
    tests: FxHashMap<u64, usize>,
    nodes: Vec<StudyNode>,
    /// Episodes of a test curve (E_test).
    test_episodes: usize,
}

impl RecordedStudy {
    /// Reads `path`, a `nodes.csv` of `cursus experiment` on `task_set` (its curricula are named
    /// by source), with durations at `steps_per_second` and test curves of `test_episodes`.
    pub fn read(
        path: &Path,
        task_set: &TaskSet,
        steps_per_second: f64,
        test_episodes: usize,
    ) -> Result<Self, RecordedStudyError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| RecordedStudyError::Read {
            path: shown.clone(),
            source,
        })?;
        let invalid = |line: usize, reason: String| RecordedStudyError::Invalid {
            path: shown.clone(),
            line,
            reason,
        };
        let mut lines = text.lines().enumerate();
        let header: Vec<&str> = lines
            .next()
            .map(|(_, header)| header.split(',').collect())
            .unwrap_or_default();
        let mut column = [0; COLUMNS.len()];
        for (slot, name) in column.iter_mut().zip(COLUMNS) {
            *slot = header.iter().position(|&given| given == name).ok_or_else(|| {
                invalid(
                    1,
                    format!("no column `{name}` (a nodes.csv of cursus experiment has seed, curriculum, …, test_steps)"),
                )
            })?;
        }
        let mut study = RecordedStudy {
            seeds: Vec::new(),
            steps_per_second: steps_per_second.max(1.0),
            evaluations: FxHashMap::default(),
            tests: FxHashMap::default(),
            nodes: Vec::new(),
            test_episodes: test_episodes.max(1),
        };
        for (index, line) in lines {
            let number = index + 1;
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != header.len() {
                return Err(invalid(
                    number,
                    format!("{} fields, the header has {}", fields.len(), header.len()),
                ));
            }
            let field = |i: usize| fields[column[i]];
            let parse_u64 = |i: usize| {
                field(i).parse::<u64>().map_err(|_| {
                    invalid(
                        number,
                        format!("{} `{}` is not a whole number", COLUMNS[i], field(i)),
                    )
                })
            };
            let parse_f64 = |text: &str, name: &str| {
                text.parse::<f64>()
                    .ok()
                    .filter(|value| value.is_finite())
                    .ok_or_else(|| {
                        invalid(number, format!("{name} `{text}` is not a finite number"))
                    })
            };
            let seed = parse_u64(0)?;
            let node = curriculum(field(1), task_set).map_err(|reason| invalid(number, reason))?;
            let train_score = parse_f64(field(2), "train_score")?;
            let test_score = parse_f64(field(3), "test_score")?;
            let steps = parse_u64(4)?;
            let test_steps = parse_u64(5)?;
            if !study.seeds.contains(&seed) {
                study.seeds.push(seed);
            }
            let position = study.nodes.len();
            for (map, key, kind) in [
                (&mut study.evaluations, node.node_seed(seed), "node seed"),
                (&mut study.tests, test_seed(&node, seed), "test seed"),
            ] {
                if map.insert(key, position).is_some() {
                    return Err(invalid(
                        number,
                        format!("seed {seed}, node {node}: its {kind} is recorded twice"),
                    ));
                }
            }
            study.nodes.push(StudyNode {
                node,
                result: NodeResult {
                    score: train_score,
                    score_stderr: None,
                    policy_change: 0.0,
                    source_steps: 0,
                    source_episodes: 0,
                    target_steps: steps,
                    target_episodes: 1,
                    capped_configurations: 0,
                },
                test_score,
                test_steps,
            });
        }
        if study.nodes.is_empty() {
            return Err(invalid(1, "no node is recorded".to_string()));
        }
        Ok(study)
    }

    /// Nodes over all seeds.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Steps of every evaluation and of every test phase, summed over the seeds.
    pub fn steps(&self) -> (u64, u64) {
        self.nodes.iter().fold((0, 0), |(tree, test), node| {
            (tree + node.result.target_steps, test + node.test_steps)
        })
    }

    /// Virtual seconds of `steps`.
    fn seconds(&self, steps: u64) -> f64 {
        steps as f64 / self.steps_per_second
    }

    fn find(
        &self,
        jobs: &FxHashMap<u64, usize>,
        seed: u64,
        node: &Curriculum,
    ) -> Result<&StudyNode, String> {
        let recorded = jobs
            .get(&seed)
            .map(|&index| &self.nodes[index])
            .ok_or_else(|| format!("no node of the recorded study has the job's seed {seed}"))?;
        if &recorded.node != node {
            return Err(format!(
                "the job's seed {seed} is recorded for node {}",
                recorded.node
            ));
        }
        Ok(recorded)
    }
}

impl Recording for RecordedStudy {
    fn evaluation(&self, job: &EvaluationJob) -> Result<RecordedNode, String> {
        let recorded = self.find(&self.evaluations, job.seed, &job.node)?;
        Ok(RecordedNode {
            result: recorded.result,
            seconds: self.seconds(recorded.result.target_steps),
        })
    }

    fn test(&self, job: &TestJob) -> Result<(TestOutcome, f64), String> {
        let recorded = self.find(&self.tests, job.seed, &job.node)?;
        let outcome = TestOutcome {
            score: recorded.test_score,
            curve: vec![recorded.test_score; self.test_episodes],
            steps: recorded.test_steps,
            episodes: self.test_episodes as u64,
        };
        Ok((outcome, self.seconds(recorded.test_steps)))
    }
}

/// The curriculum of a `nodes.csv` cell: source names joined by `>`, empty for the root.
fn curriculum(cell: &str, task_set: &TaskSet) -> Result<Curriculum, String> {
    if cell.is_empty() {
        return Ok(Curriculum::root());
    }
    let tasks = cell
        .split('>')
        .map(|name| {
            task_set
                .source_names
                .iter()
                .position(|source| source == name)
                .map(|index| index as u16)
                .ok_or_else(|| {
                    format!(
                        "`{name}` is not a source of the {} task set",
                        task_set.kind.name()
                    )
                })
        })
        .collect::<Result<Vec<u16>, String>>()?;
    Curriculum::from_tasks(tasks).ok_or_else(|| format!("`{cell}` repeats a source"))
}
