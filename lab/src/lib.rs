//! Cursus lab: what measures and studies the search rather than runs it. It sits on top of the
//! coordinator (and, for the in-process gRPC bench, the worker); neither depends on it.
//!
//! - [`tree_evaluation`]: the whole tree evaluated depth by depth (one batch per depth), for
//!   experiments and benchmarks.
//! - [`local_search`]: the evaluator and search contexts of searches on local threads.
//! - [`experiment`]: `cursus experiment`, the chapter-6 experiments over many seeds (design.md §8).
//! - [`cpu_time`]: the thread and process CPU clocks (benchmarks; the experiment's CPU-seconds).
//! - [`bench`](mod@bench): `cursus bench`, measured figures for the speed targets (`docs/benchmarks.md`),
//!   the distributed layer's included ([`bench::grpc`]).

pub mod bench;
pub mod cpu_time;
pub mod experiment;
pub mod local_search;
pub mod tree_evaluation;
