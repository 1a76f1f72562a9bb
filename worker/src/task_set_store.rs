//! Task sets the worker has fetched, by content digest and source selection.

use std::sync::Arc;

use cursus_common::task_set::TaskSet;
use rustc_hash::FxHashMap;

/// The key of a task set on the wire: its content digest and the selected sources, if any.
pub type TaskSetKey = (String, Option<Vec<String>>);

/// Fetched task sets (a handful at most: one per run the worker served).
#[derive(Debug, Default)]
pub struct TaskSetStore {
    sets: FxHashMap<TaskSetKey, Arc<TaskSet>>,
}

impl TaskSetStore {
    /// The task set for `key`, if fetched before.
    pub fn get(&self, key: &TaskSetKey) -> Option<Arc<TaskSet>> {
        self.sets.get(key).cloned()
    }

    /// Keeps a fetched task set.
    pub fn insert(&mut self, key: TaskSetKey, task_set: Arc<TaskSet>) {
        self.sets.insert(key, task_set);
    }
}
