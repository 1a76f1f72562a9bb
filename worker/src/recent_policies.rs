//! Recently used policies by digest, bounded in bytes: the parents the worker received and the
//! children it produced (often the next job's parent), the least recently used going first. A
//! policy larger than the whole bound is not kept.

use std::sync::Arc;

use rustc_hash::FxHashMap;

/// Encoded policies by digest, least recently used evicted first.
#[derive(Debug)]
pub struct RecentPolicies {
    capacity_bytes: u64,
    held_bytes: u64,
    clock: u64,
    entries: FxHashMap<String, (Arc<Vec<u8>>, u64)>,
}

impl RecentPolicies {
    /// Room for at most `capacity_bytes` of policies.
    pub fn new(capacity_bytes: u64) -> Self {
        RecentPolicies {
            capacity_bytes,
            held_bytes: 0,
            clock: 0,
            entries: FxHashMap::default(),
        }
    }

    /// The policy with this digest, marked as just used.
    pub fn get(&mut self, digest: &str) -> Option<Arc<Vec<u8>>> {
        self.clock += 1;
        let clock = self.clock;
        self.entries.get_mut(digest).map(|(bytes, used)| {
            *used = clock;
            bytes.clone()
        })
    }

    /// Keeps a policy, evicting the least recently used ones to stay within the bound.
    pub fn insert(&mut self, digest: String, bytes: Arc<Vec<u8>>) {
        let size = bytes.len() as u64;
        if size > self.capacity_bytes {
            return;
        }
        self.clock += 1;
        if let Some((old, _)) = self.entries.insert(digest, (bytes, self.clock)) {
            self.held_bytes -= old.len() as u64;
        }
        self.held_bytes += size;
        while self.held_bytes > self.capacity_bytes {
            let oldest = self
                .entries
                .iter()
                .min_by_key(|(_, (_, used))| *used)
                .map(|(digest, _)| digest.clone())
                .expect("over capacity means not empty");
            let (removed, _) = self.entries.remove(&oldest).expect("just found");
            self.held_bytes -= removed.len() as u64;
        }
    }

    /// Bytes held now.
    pub fn held_bytes(&self) -> u64 {
        self.held_bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(n: usize) -> Arc<Vec<u8>> {
        Arc::new(vec![0; n])
    }

    #[test]
    fn the_least_recently_used_policy_is_evicted_first() {
        let mut store = RecentPolicies::new(100);
        store.insert("a".into(), bytes(40));
        store.insert("b".into(), bytes(40));
        assert!(store.get("a").is_some());
        store.insert("c".into(), bytes(40));
        assert!(store.get("b").is_none(), "b was the least recently used");
        assert!(store.get("a").is_some() && store.get("c").is_some());
        assert_eq!(store.held_bytes(), 80);
    }

    #[test]
    fn a_policy_larger_than_the_bound_is_not_kept_and_reinsertion_counts_once() {
        let mut store = RecentPolicies::new(100);
        store.insert("huge".into(), bytes(101));
        assert!(store.get("huge").is_none());
        assert_eq!(store.held_bytes(), 0);
        store.insert("a".into(), bytes(30));
        store.insert("a".into(), bytes(30));
        assert!(store.get("a").is_some());
        assert_eq!(store.held_bytes(), 30, "held once");
    }
}
