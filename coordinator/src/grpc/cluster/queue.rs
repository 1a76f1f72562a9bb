//! The job queue of [`ClusterState`]: submitting a job, a worker's poll (which job it may take),
//! and putting jobs back — handed back, left by a leaving worker, or requeued after a failure —
//! at the front, in submission order.

use rustc_hash::FxHashSet;
use tokio::sync::oneshot;
use tokio::time::Instant;

use super::*;

impl ClusterState {
    /// Queues a job; the receiver gets its outcome.
    pub fn submit(&mut self, spec: JobSpec) -> (JobId, oneshot::Receiver<JobOutcome>) {
        self.next_job += 1;
        let id = self.ids.next(b'j');
        let (reply, receiver) = oneshot::channel();
        self.policies
            .entry(spec.parent_digest.clone())
            .or_insert_with(|| (spec.parent_policy.clone(), 0))
            .1 += 1;
        self.jobs.insert(
            id.clone(),
            JobEntry {
                spec: Arc::new(spec),
                number: self.next_job,
                assigned: None,
                holders: Vec::new(),
                refused: Vec::new(),
                failures: Vec::new(),
                reply,
            },
        );
        self.queue.push_back(id.clone());
        (id, receiver)
    }

    /// The next job for `worker`, if any: among the queued jobs it may take (not one it failed
    /// while another serving worker has not), the first whose result from this worker was not
    /// refused before, else the first.
    pub fn poll(&mut self, worker: &str, now: Instant) -> Poll {
        self.poll_for(worker, now, false)
    }

    /// [`ClusterState::poll`], or with `ahead` a request for a job to hold ahead of the worker's
    /// slots (design.md §10): while its slots are all busy, it gets one only if it holds none
    /// ahead yet and the jobs it may take outnumber the slots of the other serving workers, busy
    /// or free (so that no other slot, free now or freeing first, could have started it sooner);
    /// the job is then held ahead, not running. With a slot free, an `ahead` request is an
    /// ordinary poll.
    pub fn poll_for(&mut self, worker: &str, now: Instant, ahead: bool) -> Poll {
        if self.finished {
            return Poll::Finished;
        }
        if !self.touch(worker, now) {
            return Poll::UnknownWorker;
        }
        if !self.workers[worker].serves_run {
            return Poll::Empty;
        }
        let jobs = &self.jobs;
        self.queue.retain(|id| jobs.contains_key(id));
        let held_ahead = ahead && {
            let entry = &self.workers[worker];
            entry.running.len() >= entry.slots
        };
        if held_ahead && !self.may_hold_ahead(worker) {
            return Poll::Empty;
        }
        let mut first_takeable = None;
        let mut position = None;
        for (index, id) in self.queue.iter().enumerate() {
            let job = &self.jobs[id];
            if !self.may_take(worker, job) {
                continue;
            }
            first_takeable.get_or_insert(index);
            if !job.refused.iter().any(|refused| refused == worker) {
                position = Some(index);
                break;
            }
        }
        let Some(position) = position.or(first_takeable) else {
            return Poll::Empty;
        };
        let Some(job_id) = self.queue.remove(position) else {
            return Poll::Empty;
        };
        let job = self.jobs.get_mut(&job_id).expect("kept above");
        job.assigned = Some((worker.to_string(), now));
        if !job.holders.iter().any(|holder| holder == worker) {
            job.holders.push(worker.to_string());
        }
        let spec = job.spec.clone();
        let entry = self.workers.get_mut(worker).expect("touched above");
        entry.running.insert(job_id.clone());
        if held_ahead {
            entry.ahead = Some(job_id.clone());
        }
        Poll::Job(job_id, spec)
    }

    /// Whether `worker`, whose slots are all busy, may take a job ahead of them now: it holds
    /// none ahead, and the queued jobs it may take outnumber the slots of the other serving workers
    /// (busy or free: a busy one may free before this worker's).
    fn may_hold_ahead(&self, worker: &str) -> bool {
        if self.workers[worker].ahead.is_some() {
            return false;
        }
        let slots_elsewhere: usize = self
            .workers
            .iter()
            .filter(|(id, entry)| entry.serves_run && *id != worker)
            .map(|(_, entry)| entry.slots)
            .sum();
        let takeable = self
            .queue
            .iter()
            .filter(|id| self.may_take(worker, &self.jobs[*id]))
            .take(slots_elsewhere + 1)
            .count();
        takeable > slots_elsewhere
    }

    /// Whether `worker` may take `job`: yes, unless it failed the job before and another serving
    /// worker is registered that has not.
    pub(super) fn may_take(&self, worker: &str, job: &JobEntry) -> bool {
        let failed = |id: &str| job.failures.iter().any(|(failed, _)| failed == id);
        !failed(worker)
            || !self
                .workers
                .iter()
                .any(|(id, entry)| entry.serves_run && id != worker && !failed(id))
    }

    /// A worker hands back one job it cannot run: requeued at the front, for any worker. Returns
    /// the job's label, or `None` if the job is not (or no longer) assigned to that worker.
    pub fn hand_back(&mut self, worker: &str, job: &str) -> Option<String> {
        let entry = self.workers.get_mut(worker)?;
        let job = entry.running.take(job)?;
        if entry.ahead.as_ref() == Some(&job) {
            entry.ahead = None;
        }
        self.requeue(FxHashSet::from_iter([job])).pop()
    }

    /// A worker hands back jobs and leaves: every job it still holds is requeued at once.
    pub fn leave(&mut self, worker: &str) -> Vec<String> {
        match self.workers.remove(worker) {
            Some(entry) => self.requeue(entry.running),
            None => Vec::new(),
        }
    }

    /// Puts the `running` jobs that are still open back at the front of the queue, the earliest
    /// submitted first; their labels in that order.
    pub(super) fn requeue(&mut self, running: FxHashSet<JobId>) -> Vec<String> {
        let mut ids: Vec<JobId> = running
            .into_iter()
            .filter(|id| self.jobs.contains_key(id))
            .collect();
        // The earliest submitted job goes first again.
        ids.sort_by_key(|id| self.jobs[id].number);
        let mut labels = Vec::with_capacity(ids.len());
        for id in ids.into_iter().rev() {
            let job = self.jobs.get_mut(&id).expect("filtered above");
            if let Some((holder, _)) = job.assigned.take() {
                if let Some(entry) = self.workers.get_mut(&holder) {
                    if entry.ahead.as_ref() == Some(&id) {
                        entry.ahead = None;
                    }
                }
            }
            labels.push(job.spec.label.clone());
            self.queue.push_front(id);
        }
        labels.reverse();
        labels
    }
}
