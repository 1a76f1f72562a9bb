//! The integration tests of the `cursus` binary, one test binary (so that cargo links one
//! executable instead of one per file): each module below is one concern, its tests named
//! `module::test` (`cargo test --test it distributed_faults::` runs one file's); `support` holds
//! the plumbing they share (processes, TLS files, raw gRPC calls, log checks). All the tests run
//! in this one process, side by side: none may change process-wide state (the environment, the
//! current directory, signal handlers, a fixed port); each gives its child processes what they
//! need on their own command line and environment.

mod cache_damage;
mod chain_domain;
mod cli;
mod concurrent_runs;
mod deploy_manifests;
mod distributed_connections;
mod distributed_faults;
mod distributed_integrity;
mod distributed_lifecycle;
mod distributed_runs;
mod distributed_security;
mod experiment;
mod experiment_served;
mod external_domain;
mod golden_results;
mod logs_and_results;
mod metrics;
mod parallel_workers;
mod python_workers;
mod repeated_scoring;
mod search_runs;
mod speculation;
mod verification;

// The plumbing the modules above share.
mod support;
