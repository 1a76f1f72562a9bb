//! A fixed pool of dedicated threads for node evaluations, shared by the coordinator's local
//! evaluator and the worker: each thread takes the next job from one shared queue (so long and
//! short evaluations balance themselves) and replies through a oneshot the async caller awaits.
//!
//! Why not tokio's blocking pool: it hands each job to whichever of its (changing) threads is
//! idle, and waking a sleeping thread costs tens of microseconds on a virtual machine. Two
//! measured effects (`cursus bench`): a full Block Dude tree on 2 local workers reached only 1.4×
//! the 1-worker speed with it (1.9× with fixed threads), and an instant synthetic evaluation over
//! gRPC took ~110 µs longer. An idle thread here also polls the queue for [`SPIN`] before it
//! sleeps, so a job that follows the last one closely finds the thread awake.

use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

/// How long an idle thread polls the queue before it sleeps.
pub const SPIN: Duration = Duration::from_micros(200);

/// The most threads a local run accepts (`cursus run --workers`): far more than any machine's
/// cores, and few enough to start anywhere (each thread reserves its stack, 2 MiB by default).
pub const MAX_THREADS: usize = 256;

/// A job: runs on a pool thread.
type Job = Box<dyn FnOnce() + Send>;

/// Why a job gave no result.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum JobError {
    /// The job panicked; the message is the panic's.
    #[error("the evaluation panicked: {0}")]
    Panicked(String),
    /// The pool was shut down before the job ran.
    #[error("the evaluation threads were shut down")]
    Shutdown,
}

/// `threads` dedicated threads on one queue.
pub struct EvaluationThreads {
    queue: Mutex<Option<mpsc::Sender<Job>>>,
    threads: usize,
}

impl EvaluationThreads {
    /// Starts `threads` (at least 1) threads named `{name}-{index}`.
    pub fn new(threads: usize, name: &str) -> Self {
        let (sender, receiver) = mpsc::channel::<Job>();
        let receiver = Arc::new(Mutex::new(receiver));
        let threads = threads.max(1);
        for index in 0..threads {
            let receiver = Arc::clone(&receiver);
            std::thread::Builder::new()
                .name(format!("{name}-{index}"))
                .spawn(move || {
                    while let Some(job) = next_job(&receiver) {
                        job();
                    }
                })
                .expect("the OS starts a thread");
        }
        Self {
            queue: Mutex::new(Some(sender)),
            threads,
        }
    }

    /// How many jobs run at once.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Queues `job` now; the returned future gives its result once a thread has run it (queue
    /// several, then await them, to run them in parallel). A panic in `job` is caught and
    /// returned as [`JobError::Panicked`].
    pub fn submit<R: Send + 'static>(
        &self,
        job: impl FnOnce() -> R + Send + 'static,
    ) -> impl std::future::Future<Output = Result<R, JobError>> + Send + 'static {
        let (reply, result) = oneshot::channel();
        let wrapped: Job = Box::new(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job))
                .map_err(|panic| JobError::Panicked(panic_message(panic.as_ref())));
            let _ = reply.send(outcome);
        });
        let sent = match self.queue.lock().expect("queue lock").as_ref() {
            Some(queue) => queue.send(wrapped).is_ok(),
            None => false,
        };
        async move {
            if !sent {
                return Err(JobError::Shutdown);
            }
            result.await.map_err(|_| JobError::Shutdown)?
        }
    }

    /// Closes the queue: queued jobs still run, new ones fail with [`JobError::Shutdown`]; each
    /// thread exits after the queue is empty. Does not wait (a running evaluation may take long,
    /// and a worker handing its jobs back must not wait for them).
    pub fn shutdown(&self) {
        self.queue.lock().expect("queue lock").take();
    }
}

impl Drop for EvaluationThreads {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The next job, `None` once the queue is closed and empty. Polls for [`SPIN`] before sleeping.
fn next_job(receiver: &Mutex<mpsc::Receiver<Job>>) -> Option<Job> {
    let queue = || receiver.lock().expect("no job runs holding the queue");
    let spin_until = Instant::now() + SPIN;
    loop {
        let polled = queue().try_recv();
        match polled {
            Ok(job) => return Some(job),
            Err(mpsc::TryRecvError::Disconnected) => return None,
            Err(mpsc::TryRecvError::Empty) if Instant::now() < spin_until => {
                std::thread::yield_now();
            }
            Err(mpsc::TryRecvError::Empty) => return queue().recv().ok(),
        }
    }
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block_on<F: std::future::Future>(future: F) -> F::Output {
        tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap()
            .block_on(future)
    }

    #[test]
    fn jobs_run_on_the_named_threads_and_return_their_results() {
        let pool = EvaluationThreads::new(2, "test-eval");
        assert_eq!(pool.threads(), 2);
        let name = block_on(pool.submit(|| std::thread::current().name().unwrap().to_string()));
        assert!(name.unwrap().starts_with("test-eval-"));
        let sum = block_on(pool.submit(|| (1..=10).sum::<u32>()));
        assert_eq!(sum, Ok(55));
    }

    #[test]
    fn two_threads_run_two_jobs_at_once() {
        let pool = Arc::new(EvaluationThreads::new(2, "test-eval"));
        let barrier = Arc::new(std::sync::Barrier::new(2));
        let results = block_on(async {
            let first = {
                let barrier = barrier.clone();
                pool.submit(move || barrier.wait().is_leader())
            };
            let second = {
                let barrier = barrier.clone();
                pool.submit(move || barrier.wait().is_leader())
            };
            tokio::join!(first, second)
        });
        // Both met at the barrier (one thread alone would wait forever): exactly one leads.
        let leaders = [results.0.unwrap(), results.1.unwrap()];
        assert_eq!(leaders.iter().filter(|&&leader| leader).count(), 1);
    }

    #[test]
    fn a_panic_is_an_error_with_its_message_and_the_thread_lives_on() {
        let pool = EvaluationThreads::new(1, "test-eval");
        let panicked = block_on(pool.submit(|| -> u8 { panic!("boom {}", 7) }));
        assert_eq!(panicked, Err(JobError::Panicked("boom 7".into())));
        assert_eq!(block_on(pool.submit(|| 3)), Ok(3));
    }

    #[test]
    fn the_largest_accepted_pool_starts_and_runs_a_job_on_every_thread() {
        let pool = Arc::new(EvaluationThreads::new(MAX_THREADS, "test-eval"));
        let barrier = Arc::new(std::sync::Barrier::new(MAX_THREADS));
        let jobs: Vec<_> = (0..MAX_THREADS)
            .map(|_| {
                let barrier = barrier.clone();
                pool.submit(move || barrier.wait().is_leader())
            })
            .collect();
        // All MAX_THREADS jobs meet at the barrier, so each ran on its own thread at once.
        let leaders = block_on(async {
            let mut leaders = 0;
            for job in jobs {
                leaders += usize::from(job.await.unwrap());
            }
            leaders
        });
        assert_eq!(leaders, 1);
    }

    #[test]
    fn after_shutdown_new_jobs_fail() {
        let pool = EvaluationThreads::new(1, "test-eval");
        pool.shutdown();
        assert_eq!(block_on(pool.submit(|| 1)), Err(JobError::Shutdown));
    }
}
