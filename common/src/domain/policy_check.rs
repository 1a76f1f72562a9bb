//! Does a child policy belong to a task set? The one check every policy from outside the
//! evaluation passes before it is kept or trained on: a worker's result at the coordinator's
//! boundary, and a cache entry when it is read back (design.md §7, §10).
//!
//! [`check_child_policy`] decodes the bytes with the policy codec (envelope, version, checksum:
//! `docs/policy-format.md`), then asks the task set's domain ([`Tasks::check_policy`]) whether
//! its learner could have produced that policy: the kind (tile weights for Block Dude, a Q-table
//! for KeyCorridor, an opaque envelope for the others), the kind's payload rules (which the
//! domain's learner reads: sorted keys, the action count, the length), and the table's shape
//! and size (tile keys the tile coding can produce, observations that are
//! packed views, no more chain rows than the longest chain has positions, a synthetic policy of
//! the file's `policy-bytes`). A domain whose policies are opaque to Cursus (an external domain)
//! checks the envelope only.

use crate::agent::codec::{decode_policy, Policy, PolicyCodecError, WrongKind};

use super::Tasks;

/// Why a child policy does not belong to a task set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChildPolicyError {
    /// The bytes are not an encoded policy (garbage, empty, damaged: see `docs/policy-format.md`).
    #[error("the child policy does not decode: {0}")]
    Decode(#[from] PolicyCodecError),
    /// A policy of another kind than the domain's learner produces.
    #[error(
        "the child policy is of kind {}, but the {} domain's learner produces {} policies",
        .0.found,
        .0.domain,
        .0.expected
    )]
    Kind(WrongKind),
    /// A policy of the right kind whose table the domain cannot produce.
    #[error("the child policy cannot come from the {domain} domain: {detail}")]
    Shape {
        /// The task set's domain.
        domain: &'static str,
        /// What is wrong, with the offending key or size.
        detail: String,
    },
}

impl From<WrongKind> for ChildPolicyError {
    fn from(wrong: WrongKind) -> Self {
        ChildPolicyError::Kind(wrong)
    }
}

/// Checks that `encoded` is a policy the learner of `tasks` could have produced: it decodes,
/// and its domain accepts it ([`Tasks::check_policy`]). Returns the decoded policy.
pub fn check_child_policy(tasks: &dyn Tasks, encoded: &[u8]) -> Result<Policy, ChildPolicyError> {
    let policy = decode_policy(encoded)?;
    tasks.check_policy(&policy)?;
    Ok(policy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::codec::encode_policy;
    use crate::domain::keycorridor::learner::KeyCorridorLearner;
    use crate::domain::keycorridor::QTable;
    use crate::evaluation::Learner;
    use crate::registry::DomainKind;
    use crate::task_set::TaskSet;

    /// The error `check_child_policy` gives for `policy` in the shipped task set of `kind`.
    fn refusal(kind: DomainKind, policy: &Policy) -> ChildPolicyError {
        let task_set = TaskSet::shipped(kind);
        check_child_policy(&*task_set.tasks, &encode_policy(policy)).unwrap_err()
    }

    #[test]
    fn bytes_that_do_not_decode_are_refused_by_every_domain() {
        for &kind in DomainKind::ALL {
            let task_set = TaskSet::shipped(kind);
            for bytes in [&b""[..], b"CRSP", b"not a policy at all, but long enough"] {
                let error = check_child_policy(&*task_set.tasks, bytes).unwrap_err();
                assert!(
                    matches!(error, ChildPolicyError::Decode(_)),
                    "{kind:?}: {error}"
                );
            }
        }
    }

    #[test]
    fn a_table_its_learner_cannot_produce_is_refused_naming_what_is_wrong() {
        // A chain table of 1000 rows (two f32 each): the shipped chains are far shorter.
        let rows = Policy::opaque(vec![0; 1000 * 8]);
        let error = refusal(DomainKind::Chain, &rows).to_string();
        assert!(
            error.contains("1000 rows, but the longest chain has"),
            "{error}"
        );
        let error = refusal(DomainKind::Chain, &Policy::opaque(vec![0; 5])).to_string();
        assert!(
            error.contains("5 bytes is not a whole number of rows"),
            "{error}"
        );
        // A synthetic policy of another size than the file's policy-bytes (256).
        let error = refusal(DomainKind::Synthetic, &Policy::opaque(vec![0; 3])).to_string();
        assert!(error.contains("3 bytes, but every child policy"), "{error}");
        // An observation that is no packed view (0: the agent's own cell unseen).
        let mut table = QTable::new();
        table.set_action_value(0, 0, 1.0);
        let error = refusal(
            DomainKind::KeyCorridor,
            &KeyCorridorLearner::into_policy(table),
        )
        .to_string();
        assert!(
            error.contains("observation 0x0 is not a packed 5x5 view"),
            "{error}"
        );
    }

    proptest::proptest! {
        #![proptest_config(crate::tasks::fuzzing::fuzz_config(256))]

        /// Any bytes, bare or behind a valid-looking header, for every domain: no panic, and a
        /// policy accepted is of the kind of the domain's fresh policy.
        #[test]
        fn random_bytes_are_refused_or_of_the_domains_kind(
            bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..300),
            kind in proptest::sample::select(DomainKind::ALL.to_vec()),
        ) {
            let task_set = TaskSet::shipped(kind);
            let fresh = task_set.tasks.fresh_policy().kind();
            let mut framed = b"CRSP\x01\x00\x01\x00".to_vec();
            framed.extend_from_slice(&bytes);
            for candidate in [&bytes, &framed] {
                if let Ok(policy) = check_child_policy(&*task_set.tasks, candidate) {
                    proptest::prop_assert_eq!(policy.kind(), fresh);
                }
            }
        }
    }
}
