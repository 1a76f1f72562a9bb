//! The files a run leaves (`docs/results.md`): the results JSON ([`results_file`]), beside it the
//! evaluations as CSV ([`evaluations_csv`]) and the anytime trace as SVG ([`trace_figure`]), and
//! how they are written ([`writing`]: atomically, after a check before the search that they can
//! be). The coordinator builds a [`ResultsFile`] from a search's outcome (or, for a failed run,
//! from the nodes committed before the failure, marked [`RunStatus::Failed`]); the lab draws its own
//! figures with the same legend ([`trace_figure::draw_legend`]). On `common` and `search` only.

pub mod evaluations_csv;
pub mod results_file;
pub mod trace_figure;
pub mod writing;

pub use results_file::{
    BestRecord, ComparisonRecord, EvaluationRecord, ExternalDomainRecord, ResultsFile,
    RunSettingsRecord, RunStatus, SpeculationRecord, VerificationRecord, VerifiedCandidateRecord,
};
pub use writing::{
    check_writable, csv_path, figure_path, write_atomically, write_results, write_run_files,
    RunFiles, WriteError,
};
