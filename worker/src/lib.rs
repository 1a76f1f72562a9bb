//! The Cursus worker: joins a coordinator by its address, pulls node evaluations over gRPC, runs
//! them with `cursus_common::evaluation::evaluate_encoded` on dedicated evaluation threads, and streams the
//! results back (DESIGN §6, §10).
//!
//! Layout:
//! - [`config`]: flags + file → one validated [`WorkerConfig`](config::WorkerConfig).
//! - [`connection`]: the channel (TLS, message limits) and the token on every call.
//! - [`policy_store`]: recently used policies by digest, bounded in bytes (LRU), so a parent the
//!   worker holds (often its own last child) is not sent again.
//! - [`task_set_store`]: task sets by digest and selection, fetched once.
//! - [`session`]: registration with backoff, re-registration after a coordinator restart.
//! - [`client_loop`]: the slots' poll → fetch → evaluate → submit loops, the heartbeat, and the
//!   drain on shutdown (finish or hand back, then leave).
//! - [`error`]: the worker's error type.

pub mod client_loop;
pub mod config;
pub mod connection;
pub mod error;
pub mod policy_store;
pub mod session;
pub mod task_set_store;

pub use client_loop::{run_worker, WorkerExit};
pub use config::WorkerConfig;
pub use error::WorkerError;
