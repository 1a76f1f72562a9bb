//! Cursus coordinator: runs the curriculum search under a budget.
//!
//! Layout (data flows CLI → driver → evaluator → worker → back to the driver, which commits):
//! - [`search`]: the search tree, heuristics, traversals and anytime trace — pure, synchronous code
//!   (DESIGN §2, §4, §5).
//! - [`node_record`]: a node's result numbers, its encoded child policy, and the budget unit.
//! - [`cache`]: the sled policy cache (DESIGN §7).
//! - [`evaluator`]: the interface the driver dispatches node evaluations through.
//! - [`local_evaluator`]: evaluations on local threads.
//! - [`driver`]: commit order, budget and the anytime trace (DESIGN §5 "Result", §6).
//! - [`run_config`]: flags + file → one validated run configuration.
//! - [`results`]: the JSON results file, and beside it the evaluations as CSV ([`evaluations_csv`])
//!   and the anytime trace as SVG ([`trace_figure`]).
//! - [`run_status`]: the periodic `status` line (spend, rate, ETA, best so far).
//! - [`run`]: `cursus run`, the main job.
//! - [`tree_evaluation`]: the whole tree evaluated depth by depth (one batch per depth), for experiments.
//! - [`experiment`]: `cursus experiment`, the chapter-6 experiments over many seeds (DESIGN §8).
//! - [`bench`]: `cursus bench`, measured figures for the speed targets (`docs/benchmarks.md`).
//! - [`grpc`]: distributed evaluation — gRPC service, cluster state, `GrpcEvaluator`, server.

pub mod bench;
pub mod cache;
pub mod driver;
pub mod evaluations_csv;
pub mod evaluator;
pub mod experiment;
pub mod grpc;
pub mod local_evaluator;
pub mod node_record;
pub mod results;
pub mod run;
pub mod run_config;
pub mod run_status;
pub mod search;
pub mod trace_figure;
pub mod tree_evaluation;
