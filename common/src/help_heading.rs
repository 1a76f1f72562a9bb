//! The headings `--help` (and the man page) group every command's flags under, one constant each
//! so that the commands that share a heading spell it alike. The order of a command's headings in
//! its help is the order its flags are declared in.

/// What is searched: the domain, its task file, the sources, L.
pub const PROBLEM: &str = "Problem";
/// How it is searched: the generator, the budget and its unit, the seed.
pub const SEARCH: &str = "Search";
/// How nodes are evaluated: local threads, repeated scoring, speculation.
pub const EVALUATION: &str = "Evaluation";
/// The re-scoring of the best curricula at the end of a run (design.md §5.2).
pub const VERIFICATION: &str = "Verification";
/// The policy cache and the files a run writes.
pub const CACHE_AND_OUTPUT: &str = "Cache and output";
/// The coordinator and its workers: addresses, timeouts, message sizes, slots.
pub const CLUSTER: &str = "Cluster";
/// The coordinator's limits on each connection.
pub const CONNECTIONS: &str = "Connections";
/// The shared token and TLS files.
pub const TLS_AND_AUTH: &str = "TLS and auth";
/// Log format and level, and the periodic status line.
pub const LOGGING: &str = "Logging";
/// The metrics endpoint Prometheus scrapes (`--metrics-listen`).
pub const MONITORING: &str = "Monitoring";
/// The chapter-6 experiment's own flags (`cursus experiment`).
pub const EXPERIMENT: &str = "Experiment";
