//! What the parts of a running worker share: its configuration, the coordinator (through a
//! [`Transport`]), the registration, the give-up clock, the stores (policies, task sets, kept
//! results), the jobs running now and those to abandon, the evaluation threads and the two stop
//! signals.

use std::sync::{Arc, Mutex};

use cursus_common::evaluation_threads::EvaluationThreads;
use rustc_hash::FxHashSet;
use tokio::sync::Notify;
use tokio_util::sync::CancellationToken;

use crate::config::WorkerConfig;
use crate::contact::Contact;
use crate::kept_results::KeptResults;
use crate::recent_policies::RecentPolicies;
use crate::session::Session;
use crate::task_set_store::TaskSetStore;
use crate::transport::Transport;

/// The state of one worker process, shared by its slots and its heartbeat.
pub(crate) struct Shared<T: Transport> {
    pub(crate) config: WorkerConfig,
    pub(crate) coordinator: Arc<T>,
    pub(crate) session: Session<T>,
    pub(crate) contact: Arc<Contact>,
    pub(crate) kept: Mutex<KeptResults>,
    pub(crate) policies: Mutex<RecentPolicies>,
    pub(crate) task_sets: Mutex<TaskSetStore>,
    /// The jobs held now, by id, from taking them to their end (the heartbeat reports them).
    pub(crate) running: Mutex<FxHashSet<String>>,
    /// Running jobs the coordinator said to abandon (past its evaluation deadline): their results
    /// are dropped. `abandon_told` wakes the slots when one is added.
    pub(crate) abandoned: Mutex<FxHashSet<String>>,
    pub(crate) abandon_told: Notify,
    /// The job held ahead of the slots (design.md §10), with the worker id it was assigned
    /// under: the first slot to free runs it. Whoever asks for it holds the lock until the
    /// answer, so a slot that frees meanwhile waits for that answer instead of asking again.
    pub(crate) ahead: Arc<tokio::sync::Mutex<Option<AheadJob>>>,
    /// How many jobs to start without asking for one ahead, and how many after the next refusal:
    /// a refused request costs a round trip, and refusals come in runs (other workers are free,
    /// or the queue is empty), so each refusal doubles the jobs skipped, up to
    /// [`MAX_AHEAD_SKIP`]; a grant asks again at every job.
    pub(crate) ahead_skip: Mutex<(u32, u32)>,
    pub(crate) evaluations: EvaluationThreads,
    /// SIGTERM: stop polling, finish or hand back the running jobs, leave.
    pub(crate) shutdown: CancellationToken,
    /// The run is over, or the worker failed: every slot stops at once.
    pub(crate) finished: CancellationToken,
}

impl<T: Transport> Shared<T> {
    /// Marks the running jobs among `jobs` as abandoned and wakes the slots; returns them (jobs
    /// this worker does not run are ignored).
    pub fn abandon(&self, jobs: &[String]) -> Vec<String> {
        let running = self.running.lock().expect("running lock");
        let mut abandoned = self.abandoned.lock().expect("abandoned lock");
        let told: Vec<String> = jobs
            .iter()
            .filter(|job| running.contains(*job) && abandoned.insert((*job).clone()))
            .cloned()
            .collect();
        drop((running, abandoned));
        if !told.is_empty() {
            self.abandon_told.notify_waiters();
        }
        told
    }

    /// Whether the coordinator said to abandon `job`.
    pub fn is_abandoned(&self, job: &str) -> bool {
        self.abandoned.lock().expect("abandoned lock").contains(job)
    }

    /// Returns once the coordinator says to abandon `job`.
    pub async fn abandon_of(&self, job: &str) {
        loop {
            let told = self.abandon_told.notified();
            tokio::pin!(told);
            told.as_mut().enable();
            if self.is_abandoned(job) {
                return;
            }
            told.await;
        }
    }

    /// Records that this worker holds `job` until the returned guard is dropped.
    pub fn hold(&self, job: &str) -> Held<'_, T> {
        self.running
            .lock()
            .expect("running lock")
            .insert(job.to_string());
        Held {
            shared: self,
            job: job.to_string(),
        }
    }

    /// A worker not yet registered with `coordinator`; the give-up clock starts now.
    pub fn new(coordinator: T, config: WorkerConfig, shutdown: CancellationToken) -> Self {
        let coordinator = Arc::new(coordinator);
        let contact = Arc::new(Contact::new(
            config.coordinator.clone(),
            config.give_up_after,
        ));
        Shared {
            session: Session::new(
                coordinator.clone(),
                contact.clone(),
                config.name.clone(),
                config.slots as u32,
            ),
            contact,
            kept: Mutex::new(KeptResults::new(2 * config.slots)),
            policies: Mutex::new(RecentPolicies::new(config.policy_cache_bytes)),
            task_sets: Mutex::new(TaskSetStore::default()),
            running: Mutex::new(FxHashSet::default()),
            abandoned: Mutex::new(FxHashSet::default()),
            abandon_told: Notify::new(),
            ahead: Arc::new(tokio::sync::Mutex::new(None)),
            ahead_skip: Mutex::new((0, 1)),
            evaluations: EvaluationThreads::new(config.slots, "cursus-worker-evaluation"),
            coordinator,
            config,
            shutdown,
            finished: CancellationToken::new(),
        }
    }
}

/// The most jobs started without asking for one ahead after refusals ([`Shared::ahead_skip`]).
pub(crate) const MAX_AHEAD_SKIP: u32 = 16;

/// A job held ahead of the slots: the worker id it was assigned under, and the assignment.
pub(crate) type AheadJob = (String, cursus_proto::v1::Assignment);

impl<T: Transport> Shared<T> {
    /// Keeps `assignment` (for `worker_id`) as the job held ahead, listed in heartbeats from now
    /// on (so that the coordinator can tell the worker to abandon it).
    pub fn keep_ahead(
        &self,
        slot: &mut Option<AheadJob>,
        worker_id: String,
        assignment: cursus_proto::v1::Assignment,
    ) {
        self.running
            .lock()
            .expect("running lock")
            .insert(assignment.job_id.clone());
        *slot = Some((worker_id, assignment));
    }

    /// Whether to ask for a job ahead now ([`Shared::ahead_skip`]), counting a skipped job.
    pub fn may_ask_ahead(&self) -> bool {
        let mut skip = self.ahead_skip.lock().expect("ahead skip lock");
        if skip.0 == 0 {
            return true;
        }
        skip.0 -= 1;
        false
    }

    /// Records whether a request for a job ahead (on its own, not with a result) was granted.
    pub fn ahead_answered(&self, granted: bool) {
        let mut skip = self.ahead_skip.lock().expect("ahead skip lock");
        *skip = if granted {
            (0, 1)
        } else {
            (skip.1, (skip.1 * 2).min(MAX_AHEAD_SKIP))
        };
    }

    /// Takes the job held ahead out of `slot`: no longer listed in heartbeats until a slot holds
    /// it ([`Shared::hold`]).
    pub fn take_ahead(&self, slot: &mut Option<AheadJob>) -> Option<AheadJob> {
        let taken = slot.take()?;
        self.running
            .lock()
            .expect("running lock")
            .remove(&taken.1.job_id);
        Some(taken)
    }
}

/// A job this worker holds ([`Shared::hold`]): listed in heartbeats until dropped (or until it is
/// abandoned, [`Held::release`]).
pub(crate) struct Held<'a, T: Transport> {
    shared: &'a Shared<T>,
    job: String,
}

impl<T: Transport> Held<'_, T> {
    /// Stops listing the job in heartbeats (the coordinator took it back).
    pub fn release(&self) {
        self.shared
            .running
            .lock()
            .expect("running lock")
            .remove(&self.job);
    }
}

impl<T: Transport> Drop for Held<'_, T> {
    fn drop(&mut self) {
        self.release();
        self.shared
            .abandoned
            .lock()
            .expect("abandoned lock")
            .remove(&self.job);
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use tokio_util::sync::CancellationToken;

    use super::{Shared, MAX_AHEAD_SKIP};
    use crate::test_coordinator::{config, TestCoordinator};

    #[test]
    fn refused_requests_for_a_job_ahead_double_the_jobs_skipped_and_a_grant_resets_them() {
        let config = config(1, Duration::ZERO, Duration::from_secs(1));
        let shared = Shared::new(TestCoordinator::default(), config, CancellationToken::new());
        // How many jobs in a row ask before one does: after refusals 1, 2, 4, …, at most 16.
        let asked_after = |shared: &Shared<TestCoordinator>| {
            let mut skipped = 0;
            while !shared.may_ask_ahead() {
                skipped += 1;
            }
            skipped
        };
        assert_eq!(asked_after(&shared), 0);
        let mut skips = Vec::new();
        for _ in 0..6 {
            shared.ahead_answered(false);
            skips.push(asked_after(&shared));
        }
        assert_eq!(skips, [1, 2, 4, 8, MAX_AHEAD_SKIP, MAX_AHEAD_SKIP]);
        shared.ahead_answered(true);
        assert_eq!(asked_after(&shared), 0);
        shared.ahead_answered(false);
        assert_eq!(asked_after(&shared), 1);
    }
}
