//! What the coordinator believes one worker holds: the digests of the policies it was sent or
//! produced, most recent last, at most [`HELD_POLICIES`] of them. A belief, not a guarantee — the
//! worker may have evicted one — so the worker still fetches a parent it lacks; the belief only
//! decides whether a small parent policy travels inside the assignment (so a parent the worker
//! already holds is not sent again).

use std::collections::VecDeque;

use rustc_hash::FxHashSet;

/// Digests remembered per worker.
pub const HELD_POLICIES: usize = 4096;

/// A bounded set of policy digests, oldest evicted first.
#[derive(Debug, Default)]
pub struct HeldPolicies {
    order: VecDeque<String>,
    digests: FxHashSet<String>,
}

impl HeldPolicies {
    /// True if `digest` is believed held.
    pub fn contains(&self, digest: &str) -> bool {
        self.digests.contains(digest)
    }

    /// Records that `digest` is held (evicting the oldest beyond [`HELD_POLICIES`]); false if it
    /// was held already.
    pub fn insert(&mut self, digest: &str) -> bool {
        if !self.digests.insert(digest.to_string()) {
            return false;
        }
        self.order.push_back(digest.to_string());
        if self.order.len() > HELD_POLICIES {
            let oldest = self.order.pop_front().expect("longer than the bound");
            self.digests.remove(&oldest);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remembers_up_to_the_bound_and_forgets_the_oldest_first() {
        let mut held = HeldPolicies::default();
        for index in 0..=HELD_POLICIES {
            held.insert(&format!("d{index}"));
        }
        held.insert("d5");
        assert!(!held.contains("d0"), "the oldest is forgotten");
        assert!(held.contains("d1") && held.contains(&format!("d{HELD_POLICIES}")));
        assert!(held.contains("d5"));
        assert!(!held.contains("never"));
    }
}
