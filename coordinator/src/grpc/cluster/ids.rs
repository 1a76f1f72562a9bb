//! Worker and job ids. They are not guessable: they carry 128 bits of SipHash (std's
//! `RandomState`, keyed from the OS's randomness once per cluster) of a counter, so a token holder
//! cannot name another worker's job. Jobs keep their submission number separately, for requeue
//! order.

use std::hash::{BuildHasher, RandomState};

/// A worker's id, unique across coordinator restarts (it starts with the incarnation), with 128
/// random bits.
pub type WorkerId = String;
/// A job's id: 128 random bits in hex.
pub type JobId = String;

/// 128-bit ids from SipHash keyed by the OS's randomness (see the module header).
#[derive(Debug)]
pub(super) struct IdSource {
    key: RandomState,
    counter: u64,
}

impl IdSource {
    pub(super) fn new() -> Self {
        IdSource {
            key: RandomState::new(),
            counter: 0,
        }
    }

    pub(super) fn next(&mut self, kind: u8) -> String {
        self.counter += 1;
        let high = self.key.hash_one((kind, self.counter, 0u8));
        let low = self.key.hash_one((kind, self.counter, 1u8));
        format!("{high:016x}{low:016x}")
    }
}
