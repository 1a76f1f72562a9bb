//! The Cursus worker: joins a coordinator by its address, pulls node evaluations over gRPC, runs
//! them with `cursus_common::task_set_evaluation::evaluate_encoded` on dedicated evaluation threads, and streams the
//! results back (design.md §6, §10).
//!
//! # Lifecycle and exit codes
//!
//! The worker contract that deployment files rely on (`cursus worker --help` says the same):
//! - **0**: the coordinator said the run is over (`run_finished`: it finished, or failed on its
//!   own). A worker that arrives while such a coordinator still lingers (`--finish-linger`, 5 s
//!   after it printed its result) learns it at its first poll too.
//! - **2**: bad usage or configuration, found at start: a flag or file field out of range, no
//!   token, an unreadable or unusable `--tls-ca` file.
//! - **3**: no coordinator could be reached, or none answered, for `--give-up-after` seconds
//!   (default 300); the clock restarts whenever a coordinator answers. The message names the URL
//!   and how long the worker tried.
//! - **4**: refused for good: wrong token, another protocol version, or a TLS handshake that can
//!   never succeed (the coordinator's certificate is not trusted or not valid for the name, or
//!   the URL's scheme is not what the coordinator serves: http:// against TLS, https:// against
//!   plain text).
//! - **5**: drained: stopped by SIGTERM/SIGINT before the coordinator said the run is finished
//!   (running jobs finished within `--drain-grace` or handed back, then the worker left). Not 0,
//!   so that a scheduler can tell a stopped worker from one whose run is over (a Kubernetes Job
//!   replaces it; one exiting 0 would count as complete).
//!
//! A coordinator going away before the run is over (SIGTERM) says
//! `coordinator_stopping` instead of `run_finished`; a coordinator that simply stops answering
//! means the same. The worker then keeps running its evaluations, keeps the results it cannot
//! deliver, keeps reconnecting (within `--give-up-after`), registers with the restarted
//! coordinator and hands it the kept results when it asks for the same evaluations.
//!
//! Layout:
//! - [`config`]: flags + file → one validated [`WorkerConfig`].
//! - [`connection`]: the channel (TLS, message limits, keep-alive), the CA file check, and the
//!   token on every call.
//! - [`contact`]: when a coordinator last answered (the give-up clock), and which failures are
//!   permanent.
//! - [`recent_policies`]: recently used policies by digest, bounded in bytes (LRU), so a parent
//!   the worker holds (often its own last child) is not sent again.
//! - [`task_set_store`]: task sets by digest and selection, fetched once.
//! - [`kept_results`]: finished results a stopping coordinator could not take, for the next one.
//! - [`transport`]: the coordinator's calls as the worker makes them; gRPC implements them.
//! - [`session`]: registration with backoff, re-registration after a coordinator restart.
//! - [`lifecycle`]: the process from start to end: register, run the slots and the heartbeat,
//!   end (run finished, drained and left, or failed).
//! - `slot_loop`: one slot's poll → fetch → evaluate → submit loop, and its decisions on
//!   shutdown (finish within the drain grace or hand back), a finished run, a stopping
//!   coordinator and failed calls.
//! - `fetch`: what a job needs (task set, parent policy), fetched and checked.
//! - `submit`: results streamed back, jobs handed back.
//! - `shared`: the state the slots and the heartbeat share.
//! - [`error`]: the worker's error type and its exit codes.

pub mod config;
pub mod connection;
pub mod contact;
pub mod error;
mod fetch;
pub mod kept_results;
pub mod lifecycle;
pub mod recent_policies;
pub mod session;
mod shared;
mod slot_loop;
mod submit;
pub mod task_set_store;
#[cfg(test)]
mod test_coordinator;
pub mod transport;

pub use config::WorkerConfig;
pub use error::WorkerError;
pub use lifecycle::{run_worker, run_worker_on, WorkerExit};
