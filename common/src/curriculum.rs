//! Curricula (the nodes of the search tree) and the per-node seed derivation of design.md §3.5.

use std::fmt;

use crate::rng::mix_seed;

/// Index of a source task in its task set (0-based, in file order).
pub type TaskIndex = u16;

/// A curriculum: a sequence of distinct source tasks, by index. The empty curriculum is the
/// root of the search tree; a child appends one task not already in it.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Curriculum {
    tasks: Vec<TaskIndex>,
}

impl Curriculum {
    /// The empty curriculum (the tree's root: "train on the target directly").
    pub fn root() -> Self {
        Self::default()
    }

    /// A curriculum from task indices. Returns `None` if a task repeats.
    pub fn from_tasks(tasks: Vec<TaskIndex>) -> Option<Self> {
        let mut sorted = tasks.clone();
        sorted.sort_unstable();
        sorted.dedup();
        (sorted.len() == tasks.len()).then_some(Self { tasks })
    }

    /// The tasks, in training order.
    pub fn tasks(&self) -> &[TaskIndex] {
        &self.tasks
    }

    /// Number of tasks (the node's depth in the tree).
    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    /// True for the root.
    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }

    /// True if `task` is already in the curriculum.
    pub fn contains(&self, task: TaskIndex) -> bool {
        self.tasks.contains(&task)
    }

    /// The last task, `None` for the root.
    pub fn last(&self) -> Option<TaskIndex> {
        self.tasks.last().copied()
    }

    /// The parent (this curriculum without its last task); `None` for the root.
    pub fn parent(&self) -> Option<Self> {
        let (_, init) = self.tasks.split_last()?;
        Some(Self {
            tasks: init.to_vec(),
        })
    }

    /// The child that appends `task`; `None` if `task` is already in the curriculum.
    pub fn child(&self, task: TaskIndex) -> Option<Self> {
        if self.contains(task) {
            return None;
        }
        let mut tasks = self.tasks.clone();
        tasks.push(task);
        Some(Self { tasks })
    }

    /// Every child over `source_count` sources, in task-index order.
    pub fn children(&self, source_count: usize) -> impl Iterator<Item = Curriculum> + '_ {
        (0..source_count as TaskIndex).filter_map(move |task| self.child(task))
    }

    /// Compact key bytes (two little-endian bytes per task) for caches and wire messages.
    pub fn key_bytes(&self) -> Vec<u8> {
        self.tasks.iter().flat_map(|t| t.to_le_bytes()).collect()
    }

    /// The seed of this node's evaluation: a pure function of the run seed and the prefix,
    /// so a node's result does not depend on which worker runs it, or when.
    pub fn node_seed(&self, run_seed: u64) -> u64 {
        // The length goes in first so that prefixes of different lengths never collide trivially.
        let mut seed = mix_seed(run_seed, 0x6375_7273_7573 ^ self.tasks.len() as u64);
        for &task in &self.tasks {
            seed = mix_seed(seed, task as u64 + 1);
        }
        seed
    }
}

impl fmt::Display for Curriculum {
    /// `[]`, `[3]`, `[3,0,8]`: task indices in training order.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[")?;
        for (i, task) in self.tasks.iter().enumerate() {
            if i > 0 {
                write!(f, ",")?;
            }
            write!(f, "{task}")?;
        }
        write!(f, "]")
    }
}

/// How logs name a curriculum, on the coordinator and the workers alike: its task names as a JSON
/// list, `["4","pit_min"]` (the root is `[]`). The JSON log format writes it as a list.
pub fn label<S: AsRef<str>>(task_names: &[S]) -> String {
    let names: Vec<&str> = task_names.iter().map(AsRef::as_ref).collect();
    serde_json::to_string(&names).expect("a list of strings")
}

/// Number of nodes of the tree over `source_count` sources with curricula up to `max_length`:
/// Σ_{k=0..L} n!/(n−k)!.
pub fn tree_size(source_count: usize, max_length: usize) -> usize {
    let mut total = 0;
    let mut permutations = 1;
    for k in 0..=max_length.min(source_count) {
        if k > 0 {
            permutations *= source_count - (k - 1);
        }
        total += permutations;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_is_the_json_list_of_the_names() {
        assert_eq!(label::<&str>(&[]), "[]");
        assert_eq!(label(&["4", "pit_min"]), r#"["4","pit_min"]"#);
        assert_eq!(label(&[String::from("a\"b")]), r#"["a\"b"]"#);
    }

    #[test]
    fn tree_sizes_match_design() {
        assert_eq!(tree_size(9, 3), 586);
        assert_eq!(tree_size(5, 3), 86);
        assert_eq!(tree_size(3, 5), 16);
    }

    #[test]
    fn parent_child_and_repeats() {
        let root = Curriculum::root();
        let a = root.child(3).unwrap();
        let ab = a.child(1).unwrap();
        assert_eq!(ab.tasks(), &[3, 1]);
        assert_eq!(ab.parent().unwrap(), a);
        assert!(ab.child(3).is_none());
        assert!(Curriculum::from_tasks(vec![1, 1]).is_none());
        assert_eq!(ab.children(4).count(), 2);
        assert_eq!(ab.to_string(), "[3,1]");
    }

    #[test]
    fn node_seeds_depend_on_prefix_and_run_seed_only() {
        let a = Curriculum::from_tasks(vec![0, 1]).unwrap();
        let b = Curriculum::from_tasks(vec![1, 0]).unwrap();
        assert_eq!(a.node_seed(5), a.clone().node_seed(5));
        assert_ne!(a.node_seed(5), b.node_seed(5));
        assert_ne!(a.node_seed(5), a.node_seed(6));
        assert_ne!(Curriculum::root().node_seed(5), a.node_seed(5));
    }
}
