//! The failure rules of [`ClusterState`] (design.md §6.1): a refused result, a failed
//! evaluation, a lost or dropped worker and an overdue attempt; which of them count as failed
//! attempts, and the third that ends the run.

use tokio::time::Instant;

use super::*;

impl ClusterState {
    /// Refuses `worker`'s invalid result for `job_id`: if the worker holds the job it is requeued
    /// at the front (for another worker first), and the worker earns a strike; at
    /// [`MAX_INVALID_RESULTS`] it is dropped and its other jobs are requeued. Call it only for a
    /// job the worker holds or held ([`ClusterState::holding`]).
    pub fn refuse(&mut self, worker: &str, job_id: &str) -> Refused {
        let mut requeued = None;
        if let Some(job) = self.jobs.get_mut(job_id) {
            if !job.refused.iter().any(|refused| refused == worker) {
                job.refused.push(worker.to_string());
            }
            let held = self.workers.get_mut(worker).and_then(|entry| {
                if entry.ahead.as_deref() == Some(job_id) {
                    entry.ahead = None;
                }
                entry.running.take(job_id)
            });
            if let Some(held) = held {
                requeued = self.requeue(FxHashSet::from_iter([held])).pop();
            }
        }
        let Some(entry) = self.workers.get_mut(worker) else {
            return Refused {
                requeued,
                strikes: 0,
                dropped: None,
            };
        };
        entry.invalid_results += 1;
        let strikes = entry.invalid_results;
        let dropped = (strikes >= MAX_INVALID_RESULTS).then(|| {
            let (requeued, failed) = self.drop_worker(worker, AttemptFailure::WorkerDropped);
            requeued.into_iter().chain(failed).collect()
        });
        Refused {
            requeued,
            strikes,
            dropped,
        }
    }

    /// Records that `worker`'s attempt at `job_id` failed with `message` (call it only for a job
    /// the worker holds or held, [`ClusterState::holding`]). `None` if the job is not pending
    /// (done already); else what the failure did ([`Attempted`]): a former holder's report is
    /// not counted while another attempt runs.
    pub fn fail(&mut self, worker: &str, job_id: &str, message: &str) -> Option<Attempted> {
        let job = self.jobs.get(job_id)?;
        let holds = job
            .assigned
            .as_ref()
            .is_some_and(|(holder, _)| holder == worker);
        if !holds {
            // Taken from it (its attempt was counted then, as timed out or lost) or handed back
            // by it: queued again or running elsewhere, so this is not another attempt.
            let label = job.spec.label.clone();
            return Some(Attempted::Superseded { label });
        }
        let name = self.worker_name(worker).unwrap_or(worker).to_string();
        let cause = AttemptFailure::Failed(message.to_string());
        Some(self.attempt_failed(job_id, worker, name, cause))
    }

    /// Counts a failed attempt at `job_id` by `worker` (named `name`), whose hold on the job
    /// ends: the job is queued again at the front, or, at the last attempt, ended with a
    /// [`NodeFailure`]. The job must be pending.
    pub(super) fn attempt_failed(
        &mut self,
        job_id: &str,
        worker: &str,
        name: String,
        cause: AttemptFailure,
    ) -> Attempted {
        if let Some(entry) = self.workers.get_mut(worker) {
            entry.running.remove(job_id);
            if entry.ahead.as_deref() == Some(job_id) {
                entry.ahead = None;
            }
        }
        let job = self.jobs.get_mut(job_id).expect("a pending job");
        job.failures.push((
            worker.to_string(),
            FailedAttempt {
                worker: name,
                cause,
            },
        ));
        let attempts = job.failures.len();
        let label = job.spec.label.clone();
        self.failed_attempts += 1;
        if attempts < MAX_FAILED_ATTEMPTS {
            self.requeue(FxHashSet::from_iter([job_id.to_string()]));
            return Attempted::Retried { label, attempts };
        }
        let attempts = job
            .failures
            .iter()
            .map(|(_, attempt)| attempt.clone())
            .collect();
        let failure = NodeFailure {
            node: label.clone(),
            attempts,
        };
        self.end_job(job_id, Err(EvaluatorError::Attempts(failure)));
        Attempted::Final { label }
    }

    /// Declares workers silent for the timeout dead and requeues their jobs.
    pub fn expire(&mut self, now: Instant) -> Vec<LostWorker> {
        let timeout = self.timeout;
        let dead: Vec<WorkerId> = self
            .workers
            .iter()
            .filter(|(_, entry)| now.saturating_duration_since(entry.last_seen) > timeout)
            .map(|(id, _)| id.clone())
            .collect();
        let mut lost = Vec::with_capacity(dead.len());
        for id in dead {
            let name = self.workers[&id].name.clone();
            let (requeued, failed) = self.drop_worker(&id, AttemptFailure::WorkerLost);
            lost.push(LostWorker {
                id,
                name,
                requeued,
                failed,
            });
        }
        lost
    }

    /// Removes `worker` (lost or dropped, not leaving): each job it held counts a failed attempt
    /// with `cause`. Returns the labels of the jobs queued again and of those that ended, each in
    /// submission order.
    pub(super) fn drop_worker(
        &mut self,
        worker: &str,
        cause: AttemptFailure,
    ) -> (Vec<String>, Vec<String>) {
        let Some(entry) = self.workers.get(worker) else {
            return (Vec::new(), Vec::new());
        };
        let name = entry.name.clone();
        let ahead = entry.ahead.clone();
        let mut held: Vec<JobId> = entry
            .running
            .iter()
            .filter(|id| self.jobs.contains_key(*id))
            .cloned()
            .collect();
        // The latest submitted first: each retried job goes to the front, so the earliest ends
        // up first again.
        held.sort_by_key(|id| std::cmp::Reverse(self.jobs[id].number));
        let (mut requeued, mut failed) = (Vec::new(), Vec::new());
        for id in held {
            if ahead.as_ref() == Some(&id) {
                // Held ahead, never started: queued again, not an attempt (design.md §10).
                if let Some(entry) = self.workers.get_mut(worker) {
                    entry.running.remove(&id);
                }
                requeued.extend(self.requeue(FxHashSet::from_iter([id])));
                continue;
            }
            match self.attempt_failed(&id, worker, name.clone(), cause.clone()) {
                Attempted::Retried { label, .. } | Attempted::NotStarted { label } => {
                    requeued.push(label)
                }
                Attempted::Final { label } | Attempted::Superseded { label } => failed.push(label),
            }
        }
        self.workers.remove(worker);
        self.workers_lost += 1;
        requeued.reverse();
        failed.reverse();
        (requeued, failed)
    }

    /// Takes every job whose current attempt has run past the evaluation deadline from its
    /// holder: the holder is told to abandon it (its next heartbeat replies), and the attempt
    /// counts as failed. In submission order.
    pub fn overdue(&mut self, now: Instant) -> Vec<Overdue> {
        let deadline = self.evaluation_timeout;
        let mut late: Vec<(u64, JobId, WorkerId)> = self
            .jobs
            .iter()
            .filter_map(|(id, job)| {
                let (holder, since) = job.assigned.as_ref()?;
                (now.saturating_duration_since(*since) > deadline)
                    .then(|| (job.number, id.clone(), holder.clone()))
            })
            .collect();
        // The latest first, as in `drop_worker`, so that requeued jobs keep submission order.
        late.sort_by_key(|(number, _, _)| std::cmp::Reverse(*number));
        let mut overdue = Vec::with_capacity(late.len());
        for (_, job, holder) in late {
            let (name, ahead) = match self.workers.get_mut(&holder) {
                Some(entry) => {
                    entry.abandon.insert(job.clone(), false);
                    (entry.name.clone(), entry.ahead.as_ref() == Some(&job))
                }
                None => (holder.clone(), false),
            };
            if ahead {
                // Held ahead past the deadline, never started: taken back uncounted (§10).
                if let Some(entry) = self.workers.get_mut(&holder) {
                    entry.running.remove(&job);
                }
                let label = self.requeue(FxHashSet::from_iter([job.clone()])).pop();
                overdue.push(Overdue {
                    job,
                    worker: name,
                    attempted: Attempted::NotStarted {
                        label: label.unwrap_or_default(),
                    },
                });
                continue;
            }
            let attempted = self.attempt_failed(
                &job,
                &holder,
                name.clone(),
                AttemptFailure::TimedOut(deadline),
            );
            overdue.push(Overdue {
                job,
                worker: name,
                attempted,
            });
        }
        overdue.reverse();
        overdue
    }
}
