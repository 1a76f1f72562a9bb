//! The async runtime every command runs on: tokio on the calling thread alone.
//!
//! The async side of Cursus is coordination — RPCs, the cluster state, the driver, sled — while
//! evaluations run on their own dedicated threads (`cursus_common::evaluation_threads`). On one
//! thread, handing work between tasks needs no cross-thread wake-up, which on a virtual machine
//! costs tens of microseconds each: over gRPC with the synthetic domain, one in-process worker
//! measured ~200 µs per evaluation on tokio's multi-thread runtime against ~130 µs here
//! (`cursus bench`, section 6).

/// A single-threaded tokio runtime with I/O and timers.
pub fn new() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a tokio runtime")
}
