//! The in-process evaluator: a fixed pool of `workers` threads, each taking the next job from one
//! shared queue (so long and short evaluations balance themselves), replying through a oneshot.
//!
//! Dedicated threads rather than tokio's blocking pool: the pool hands jobs to whichever of its
//! (changing) threads is idle, and on two cores that measured 1.4× for 2 workers against 1,
//! where fixed threads reach 1.9× (`cursus bench`, section 4).

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use cursus_common::evaluation::evaluate_encoded;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use tokio::sync::oneshot;

use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError};
use crate::node_record::{NodeRecord, NodeResult};

/// One queued job and where its result goes.
struct Work {
    job: EvaluationJob,
    reply: oneshot::Sender<Result<NodeRecord, EvaluatorError>>,
}

/// Evaluates nodes on `workers` dedicated threads.
pub struct LocalEvaluator {
    queue: Option<mpsc::Sender<Work>>,
    threads: Vec<JoinHandle<()>>,
}

impl LocalEvaluator {
    /// An evaluator running at most `workers` evaluations at once (`workers` ≥ 1).
    pub fn new(task_set: Arc<TaskSet>, settings: EvaluationSettings, workers: usize) -> Self {
        let (sender, receiver) = mpsc::channel::<Work>();
        let receiver = Arc::new(Mutex::new(receiver));
        let threads = (0..workers.max(1))
            .map(|index| {
                let receiver = Arc::clone(&receiver);
                let task_set = Arc::clone(&task_set);
                std::thread::Builder::new()
                    .name(format!("cursus-evaluator-{index}"))
                    .spawn(move || serve(&receiver, &task_set, &settings))
                    .expect("the OS starts a thread")
            })
            .collect();
        Self {
            queue: Some(sender),
            threads,
        }
    }
}

/// A pool thread: takes jobs until the queue closes.
fn serve(
    receiver: &Mutex<mpsc::Receiver<Work>>,
    task_set: &TaskSet,
    settings: &EvaluationSettings,
) {
    while let Some(Work { job, reply }) = next_work(receiver) {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run_job(task_set, settings, &job)
        }))
        .unwrap_or_else(|panic| Err(EvaluatorError::Panicked(panic_message(&panic))));
        let _ = reply.send(result);
    }
}

/// How long an idle pool thread polls the queue before it sleeps.
const SPIN: std::time::Duration = std::time::Duration::from_micros(50);

/// The next job, `None` once the queue is closed. Polls for [`SPIN`] first: waking a sleeping
/// thread costs tens of microseconds here, more than an instant evaluation.
fn next_work(receiver: &Mutex<mpsc::Receiver<Work>>) -> Option<Work> {
    let queue = || receiver.lock().expect("no thread panics holding the queue");
    let spin_until = std::time::Instant::now() + SPIN;
    loop {
        let polled = queue().try_recv();
        match polled {
            Ok(work) => return Some(work),
            Err(mpsc::TryRecvError::Disconnected) => return None,
            Err(mpsc::TryRecvError::Empty) if std::time::Instant::now() < spin_until => {
                std::hint::spin_loop();
            }
            Err(mpsc::TryRecvError::Empty) => return queue().recv().ok(),
        }
    }
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

/// Runs one job synchronously (decode parent, evaluate, encode child).
pub fn run_job(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    job: &EvaluationJob,
) -> Result<NodeRecord, EvaluatorError> {
    let (evaluation, child) =
        evaluate_encoded(task_set, settings, &job.node, &job.parent_policy, job.seed).map_err(
            |source| EvaluatorError::Evaluation {
                node: job.node.clone(),
                source,
            },
        )?;
    Ok(NodeRecord {
        result: NodeResult::of(&evaluation),
        policy: Arc::new(child),
    })
}

impl Evaluator for LocalEvaluator {
    async fn evaluate(&self, jobs: Vec<EvaluationJob>) -> Result<Vec<NodeRecord>, EvaluatorError> {
        let queue = self.queue.as_ref().ok_or(EvaluatorError::Shutdown)?;
        let mut replies = Vec::with_capacity(jobs.len());
        for job in jobs {
            let (reply, result) = oneshot::channel();
            queue
                .send(Work { job, reply })
                .map_err(|_| EvaluatorError::Shutdown)?;
            replies.push(result);
        }
        let mut records = Vec::with_capacity(replies.len());
        for result in replies {
            records.push(result.await.map_err(|_| EvaluatorError::Shutdown)??);
        }
        Ok(records)
    }

    fn parallelism(&self) -> usize {
        self.threads.len()
    }
}

impl Drop for LocalEvaluator {
    /// Closes the queue and waits for the threads (each finishes its current job).
    fn drop(&mut self) {
        self.queue.take();
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::agent::codec::encode_policy;
    use cursus_common::curriculum::Curriculum;
    use cursus_common::evaluation::fresh_policy;
    use cursus_common::settings::DomainKind;

    #[tokio::test]
    async fn results_come_back_in_job_order_for_any_worker_count() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::Synthetic));
        let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
        let root = Arc::new(encode_policy(&fresh_policy(&task_set)));
        let jobs: Vec<EvaluationJob> = (0..5)
            .map(|task| EvaluationJob {
                node: Curriculum::from_tasks(vec![task]).unwrap(),
                seed: u64::from(task),
                parent_policy: Arc::clone(&root),
            })
            .collect();
        let one = LocalEvaluator::new(Arc::clone(&task_set), settings, 1)
            .evaluate(jobs.clone())
            .await
            .unwrap();
        let three = LocalEvaluator::new(Arc::clone(&task_set), settings, 3);
        assert_eq!(three.parallelism(), 3);
        assert_eq!(three.evaluate(jobs).await.unwrap(), one);
        assert_eq!(one.len(), 5);
    }

    #[tokio::test]
    async fn a_failed_evaluation_is_an_error_naming_the_node() {
        let task_set = Arc::new(TaskSet::shipped(DomainKind::Synthetic));
        let settings = EvaluationSettings::default_for(DomainKind::Synthetic);
        let job = EvaluationJob {
            node: Curriculum::root(),
            seed: 1,
            parent_policy: Arc::new(b"not a policy".to_vec()),
        };
        let error = LocalEvaluator::new(task_set, settings, 2)
            .evaluate(vec![job])
            .await
            .unwrap_err();
        assert!(
            error
                .to_string()
                .starts_with("node []: the parent policy does not decode"),
            "{error}"
        );
    }
}
