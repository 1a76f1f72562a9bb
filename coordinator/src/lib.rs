//! Cursus coordinator: runs the curriculum search under a budget.
//!
//! Layout (data flows CLI → driver → evaluator → worker → back to the driver, which commits):
//! The crates it builds on are named by their own names, never re-exported: the search tree,
//! heuristics, traversals and anytime trace (`cursus-search`: pure, synchronous code, design.md
//! §2, §4, §5), the sled policy cache (`cursus-cache`, design.md §7), the results files
//! (`cursus-results`) and a node's numbers and record (`cursus_common::node_result`).
//!
//! - [`evaluator`]: the interface the driver dispatches node evaluations through.
//! - [`local_evaluator`]: evaluations on local threads.
//! - [`interruptible`]: an evaluator that ends as a shutdown on a signal (`cursus run`'s Ctrl-C).
//! - [`driver`]: commit order, budget and the anytime trace (design.md §5 "Result", §6).
//! - [`run_config`]: flags + file → one validated run configuration.
//! - [`results`]: the results file built from a search's outcome (its shape and writers, JSON and
//!   beside it CSV and SVG, are `cursus-results`).
//! - [`run_status`]: the periodic `status` line (spend, rate, ETA, best so far).
//! - [`metrics`]: the same standing, and the cluster's counts, for Prometheus (`--metrics-listen`).
//! - [`run`]: `cursus run`, the main job.
//! - [`verification`]: `--verify-top N`, re-scoring the search's leaders with fresh seeds at the
//!   end of a run (design.md §5.2).
//! - [`grpc`]: distributed evaluation — gRPC service, cluster state, `GrpcEvaluator`, server.
//!
//! Benchmarks, experiments and full-tree evaluation live in the `cursus-lab` crate, on top of this
//! one; this crate does not depend on the worker crate.

pub mod any_evaluator;
pub mod driver;
pub mod evaluator;
pub mod grpc;
pub mod interruptible;
pub mod local_evaluator;
pub mod metrics;
pub mod results;
pub mod run;
pub mod run_config;
pub mod run_status;
pub mod verification;
