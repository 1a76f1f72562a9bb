//! The flags that choose the problem — domain, task file, sources, L — shared by `cursus run`
//! (and so `cursus coordinator`) and `cursus experiment`.

use std::path::PathBuf;

use clap::Args;
use cursus_common::help_heading as heading;

/// Which tree is searched.
#[derive(Debug, Args)]
pub struct TaskArgs {
    /// Domain: blockdude, keycorridor, synthetic, chain, or external (your own, with --tasks FILE: docs/external-tasks.md) [default: blockdude].
    #[arg(long, help_heading = heading::PROBLEM)]
    pub domain: Option<String>,
    /// Task file [default: the task set shipped for the domain].
    #[arg(long, help_heading = heading::PROBLEM)]
    pub tasks: Option<PathBuf>,
    /// Use only these source tasks, comma separated, in this order [default: all].
    #[arg(long, value_delimiter = ',', help_heading = heading::PROBLEM)]
    pub sources: Option<Vec<String>>,
    /// L, the longest curriculum [default: 3, or the number of sources if fewer] [range: 1..=number of sources].
    #[arg(long, help_heading = heading::PROBLEM)]
    pub max_length: Option<usize>,
}
