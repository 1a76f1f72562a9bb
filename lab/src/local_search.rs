//! Searches on this machine's threads: a task set, its settings and a [`LocalEvaluator`] of both,
//! and the [`SearchContext`] of each search run with them against a policy cache (any
//! [`PolicyStore`]). The experiment, the benchmarks and the tests that replay a search all set up
//! their local searches this way.

use std::sync::Arc;

use cursus_cache::PolicyStore;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_coordinator::driver::SearchContext;
use cursus_coordinator::local_evaluator::LocalEvaluator;

/// A task set and its settings, evaluated on local threads.
pub struct LocalSearch<'a> {
    task_set: &'a TaskSet,
    settings: &'a EvaluationSettings,
    evaluator: LocalEvaluator,
}

impl<'a> LocalSearch<'a> {
    /// Evaluations of `task_set` under `settings`, at most `workers` (≥ 1) at once.
    pub fn new(task_set: &'a TaskSet, settings: &'a EvaluationSettings, workers: usize) -> Self {
        LocalSearch {
            task_set,
            settings,
            evaluator: LocalEvaluator::new(Arc::new(task_set.clone()), settings.clone(), workers),
        }
    }

    /// The context of a search against `cache`, its log lines tagged `run_id`.
    pub fn context<'b>(
        &'b self,
        cache: &'b dyn PolicyStore,
        run_id: &'b str,
    ) -> SearchContext<'b, LocalEvaluator> {
        SearchContext {
            task_set: self.task_set,
            settings: self.settings,
            cache,
            evaluator: &self.evaluator,
            run_id,
        }
    }
}
