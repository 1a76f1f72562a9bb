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
            evaluations: EvaluationThreads::new(config.slots, "cursus-worker-evaluation"),
            coordinator,
            config,
            shutdown,
            finished: CancellationToken::new(),
        }
    }
}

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
