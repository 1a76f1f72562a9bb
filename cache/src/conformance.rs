//! The behaviour every [`PolicyStore`] shows, checked on both stores: each check below is one
//! generic body, run once on a fresh sled [`PolicyCache`] (`conformance::on_sled::…`) and once on
//! a fresh [`MemoryPolicyStore`] (`conformance::in_memory::…`).

use std::sync::Arc;

use cursus_common::agent::codec::encode_policy;
use cursus_common::curriculum::Curriculum;
use cursus_common::node_result::{NodeRecord, NodeResult};
use cursus_common::registry::DomainKind;
use cursus_common::task_set::TaskSet;

use crate::entry::encode_entry;
use crate::entry::tests::{layout, opaque, record, tasks};
use crate::{
    InvalidEntry, Lookup, MemoryPolicyStore, Namespace, PolicyCache, PolicyStore, WriteOutcome,
};

/// A store whose raw entries a check can overwrite, as damage or an older version would.
trait RawWrites: PolicyStore {
    fn write_raw(&self, namespace: Namespace, node: &Curriculum, bytes: &[u8]);
}

impl RawWrites for PolicyCache {
    fn write_raw(&self, namespace: Namespace, node: &Curriculum, bytes: &[u8]) {
        self.overwrite_raw(namespace, node, bytes).unwrap();
    }
}

impl RawWrites for MemoryPolicyStore {
    fn write_raw(&self, namespace: Namespace, node: &Curriculum, bytes: &[u8]) {
        self.overwrite_raw(namespace, node, bytes);
    }
}

/// Runs each named check on a fresh sled store and on a fresh in-memory store.
macro_rules! on_both_stores {
    ($($check:ident),* $(,)?) => {
        mod on_sled {
            $(
                #[test]
                fn $check() {
                    let dir = tempfile::tempdir().unwrap();
                    super::$check(&crate::PolicyCache::open(dir.path()).unwrap());
                }
            )*
        }
        mod in_memory {
            $(
                #[test]
                fn $check() {
                    super::$check(&crate::MemoryPolicyStore::new());
                }
            )*
        }
    };
}

on_both_stores!(
    round_trip_first_writer_wins_and_namespaces_separate,
    corrupt_entries_are_detected_and_replaced,
    a_stored_record_with_invalid_numbers_is_recomputed_not_trusted,
    a_stored_record_whose_policy_does_not_belong_to_the_task_set_is_recomputed,
    a_standard_error_is_stored_and_an_entry_of_the_old_layout_reads_as_before,
);

/// Waits for a store's future on this thread.
fn block_on<T>(future: impl std::future::Future<Output = T>) -> T {
    tokio::runtime::Builder::new_current_thread()
        .build()
        .unwrap()
        .block_on(future)
}

fn round_trip_first_writer_wins_and_namespaces_separate(store: &impl RawWrites) {
    let ns = Namespace([1; 16]);
    let node = Curriculum::from_tasks(vec![2, 0]).unwrap();
    assert_eq!(store.get(&ns.key(&node), &tasks()).unwrap(), Lookup::Miss);
    assert_eq!(
        store.put(&ns.key(&node), &record(1.5), &tasks()).unwrap(),
        WriteOutcome::Written
    );
    assert_eq!(
        store.put(&ns.key(&node), &record(9.0), &tasks()).unwrap(),
        WriteOutcome::AlreadyPresent
    );
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Hit(record(1.5))
    );
    assert_eq!(
        store.get(&Namespace([2; 16]).key(&node), &tasks()).unwrap(),
        Lookup::Miss
    );
    // Flushing changes nothing that is read.
    block_on(store.flush()).unwrap();
    block_on(store.flush_if_due()).unwrap();
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Hit(record(1.5))
    );
    let stats = store.stats().unwrap();
    assert_eq!(
        (stats.entries, stats.policy_bytes),
        (1, record(1.5).policy.len() as u64)
    );
}

fn corrupt_entries_are_detected_and_replaced(store: &impl RawWrites) {
    let ns = Namespace([3; 16]);
    let node = Curriculum::root();
    store.put(&ns.key(&node), &record(2.0), &tasks()).unwrap();
    let mut bytes = encode_entry(&record(2.0));
    let last = bytes.len() - 1;
    bytes[last] ^= 0xff;
    store.write_raw(ns, &node, &bytes);
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Invalid(InvalidEntry::Checksum)
    );
    store.write_raw(ns, &node, b"CRSN");
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Invalid(InvalidEntry::Truncated)
    );
    assert_eq!(
        store.put(&ns.key(&node), &record(3.0), &tasks()).unwrap(),
        WriteOutcome::Written
    );
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Hit(record(3.0))
    );
}

fn a_stored_record_with_invalid_numbers_is_recomputed_not_trusted(store: &impl RawWrites) {
    let ns = Namespace([5; 16]);
    let node = Curriculum::from_tasks(vec![1]).unwrap();
    // Entries of valid layout, as a version without validation stored a worker's NaN.
    for poison in [
        record(f64::NAN),
        record(f64::INFINITY),
        NodeRecord {
            result: NodeResult {
                target_steps: u64::MAX,
                ..record(1.0).result
            },
            ..record(1.0)
        },
    ] {
        store.write_raw(ns, &node, &encode_entry(&poison));
        let lookup = store.get(&ns.key(&node), &tasks()).unwrap();
        assert!(matches!(lookup, Lookup::Invalid(_)), "{lookup:?}");
        // The recomputed record replaces it (an invalid entry is no first writer).
        assert_eq!(
            store.put(&ns.key(&node), &record(4.0), &tasks()).unwrap(),
            WriteOutcome::Written
        );
        assert_eq!(
            store.get(&ns.key(&node), &tasks()).unwrap(),
            Lookup::Hit(record(4.0))
        );
    }
}

fn a_stored_record_whose_policy_does_not_belong_to_the_task_set_is_recomputed(
    store: &impl RawWrites,
) {
    let ns = Namespace([6; 16]);
    let node = Curriculum::from_tasks(vec![0]).unwrap();
    let block_dude = TaskSet::shipped(DomainKind::BlockDude);
    let real = encode_policy(&block_dude.tasks.fresh_policy());
    let mut flipped = real.clone();
    let last_payload_byte = flipped.len() - 5; // before the Adler-32 trailer
    flipped[last_payload_byte] ^= 0x01;
    // As a version that did not check policies stored a worker's bytes: valid numbers, a valid
    // record, a policy that does not decode or is not Block Dude's.
    for (policy, expected) in [
        (b"garbage".to_vec(), "does not decode"),
        (Vec::new(), "does not decode"),
        (flipped, "does not decode"),
        (opaque(&[1, 2, 3]).to_vec(), "of kind opaque"),
    ] {
        let poisoned = NodeRecord {
            policy: Arc::new(policy),
            ..record(1.0)
        };
        store.write_raw(ns, &node, &encode_entry(&poisoned));
        match store.get(&ns.key(&node), &block_dude).unwrap() {
            Lookup::Invalid(InvalidEntry::Policy(error)) => {
                assert!(error.to_string().contains(expected), "{error}")
            }
            other => panic!("{other:?}"),
        }
        // The recomputed record replaces it (an invalid entry is no first writer).
        let recomputed = NodeRecord {
            policy: Arc::new(real.clone()),
            ..record(4.0)
        };
        assert_eq!(
            store.put(&ns.key(&node), &recomputed, &block_dude).unwrap(),
            WriteOutcome::Written
        );
        assert_eq!(
            store.get(&ns.key(&node), &block_dude).unwrap(),
            Lookup::Hit(recomputed)
        );
    }
}

fn a_standard_error_is_stored_and_an_entry_of_the_old_layout_reads_as_before(
    store: &impl RawWrites,
) {
    let once = record(1.5);
    let repeated = NodeRecord {
        result: NodeResult {
            score_stderr: Some(0.625),
            ..once.result
        },
        ..once.clone()
    };
    let (ns, node) = (Namespace([7; 16]), Curriculum::from_tasks(vec![1]).unwrap());
    store.put(&ns.key(&node), &repeated, &tasks()).unwrap();
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Hit(repeated.clone())
    );
    assert_eq!(
        store.stats().unwrap().policy_bytes,
        repeated.policy.len() as u64
    );
    // An entry of the old layout (written by hand) reads as before.
    store.write_raw(ns, &node, &layout(&once, None));
    assert_eq!(
        store.get(&ns.key(&node), &tasks()).unwrap(),
        Lookup::Hit(once)
    );
}
