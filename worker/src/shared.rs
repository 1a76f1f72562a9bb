//! What the parts of a running worker share: its configuration, the coordinator (through a
//! [`Transport`]), the registration, the give-up clock, the stores (policies, task sets, kept
//! results), the jobs running now, the evaluation threads and the two stop signals.

use std::sync::{Arc, Mutex};

use cursus_common::evaluation_threads::EvaluationThreads;
use rustc_hash::FxHashSet;
use tokio_util::sync::CancellationToken;

use crate::config::WorkerConfig;
use crate::contact::Contact;
use crate::kept_results::KeptResults;
use crate::policy_store::PolicyStore;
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
    pub(crate) policies: Mutex<PolicyStore>,
    pub(crate) task_sets: Mutex<TaskSetStore>,
    /// The jobs being evaluated now, by id (the heartbeat reports them).
    pub(crate) running: Mutex<FxHashSet<String>>,
    pub(crate) evaluations: EvaluationThreads,
    /// SIGTERM: stop polling, finish or hand back the running jobs, leave.
    pub(crate) shutdown: CancellationToken,
    /// The run is over, or the worker failed: every slot stops at once.
    pub(crate) finished: CancellationToken,
}

impl<T: Transport> Shared<T> {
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
            policies: Mutex::new(PolicyStore::new(config.policy_cache_bytes)),
            task_sets: Mutex::new(TaskSetStore::default()),
            running: Mutex::new(FxHashSet::default()),
            evaluations: EvaluationThreads::new(config.slots, "cursus-worker-evaluation"),
            coordinator,
            config,
            shutdown,
            finished: CancellationToken::new(),
        }
    }
}
