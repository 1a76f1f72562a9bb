//! The future a library's entry point returns to the `cursus` binary: boxed, so that its state
//! machine is compiled once, in the library that defines it.
//!
//! An `async fn`'s state machine (and every generic function it reaches) is compiled in the crate
//! that polls it, not the one that defines it. Before the entry points returned an
//! [`EntryFuture`], the binary polled `run_experiment`, `run_bench`, `run_worker`, … itself and so
//! compiled all of cursus-lab's, -coordinator's and -worker's async code a second time, as the
//! last and longest step of a release build (docs/benchmarks.md, "Build times"). Boxing the future
//! where it is made compiles it there; the binary polls it through one pointer.

use std::future::Future;
use std::pin::Pin;

/// A boxed future of `T`, borrowing for `'a`.
pub type EntryFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// An [`EntryFuture`] that need not be `Send`: for the futures the binary only polls on its own
/// thread (`block_on`) and the compiler cannot prove `Send` (its limit on the higher-ranked
/// lifetimes of their closures: the experiment's and the bench's).
pub type LocalEntryFuture<'a, T> = Pin<Box<dyn Future<Output = T> + 'a>>;
