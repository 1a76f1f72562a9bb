//! Writing the files of a run: the results JSON, and beside it the evaluations as CSV
//! ([`csv_path`], [`crate::evaluations_csv`]) and the anytime trace as SVG ([`figure_path`],
//! [`crate::trace_figure`]). The target is checked before the search ([`check_writable`]); each
//! file is written atomically through `<file>.tmp`, which is removed again if the write fails.

use std::path::{Path, PathBuf};

use crate::evaluations_csv::evaluations_csv;
use crate::results_file::ResultsFile;
use crate::trace_figure::{trace_figure, FigureError};

/// Why the files of a run could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// A file could not be written (or, before the search, its directory made).
    #[error("cannot write the results file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The anytime trace figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] FigureError),
}

/// Where the three files of a run were written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunFiles {
    /// The results JSON.
    pub results: PathBuf,
    /// The evaluations as CSV, beside it.
    pub csv: PathBuf,
    /// The anytime trace as SVG, beside it.
    pub figure: PathBuf,
}

/// Writes `file` to `path`, its evaluations as CSV to [`csv_path`] and its anytime trace, titled
/// `figure_title` with `unit` on the x axis, as SVG to [`figure_path`]; each atomically.
pub fn write_run_files(
    path: &Path,
    file: &ResultsFile<'_>,
    figure_title: &str,
    unit: &str,
) -> Result<RunFiles, WriteError> {
    let io_error = |path: &Path| {
        let path = path.to_path_buf();
        move |source| WriteError::Io { path, source }
    };
    let results = write_results(path, file).map_err(io_error(path))?;
    let csv = csv_path(path);
    write_atomically(
        &csv,
        evaluations_csv(&file.evaluations, file.settings.evaluation.score_seeds >= 2).as_bytes(),
    )
    .map_err(io_error(&csv))?;
    let figure = figure_path(path);
    let svg = trace_figure(figure_title, unit, &file.evaluations)?;
    write_atomically(&figure, svg.as_bytes()).map_err(io_error(&figure))?;
    Ok(RunFiles {
        results,
        csv,
        figure,
    })
}

/// The temporary file a results file is written through: `<file>.tmp`, beside it.
fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Checks, before a search, that [`write_results`] will be able to write `path`: creates its
/// directory, then creates and removes its temporary file, and refuses a directory as the target.
pub fn check_writable(path: &Path) -> std::io::Result<()> {
    if path.file_name().is_none() || path.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "the path is a directory, not a file",
        ));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let temporary = temporary_path(path);
    std::fs::write(&temporary, b"")?;
    std::fs::remove_file(&temporary)
}

/// Writes the file (creating its directory), atomically via a temporary file and a rename; on
/// failure the temporary file is removed.
pub fn write_results(path: &Path, file: &ResultsFile<'_>) -> std::io::Result<PathBuf> {
    let json = serde_json::to_vec_pretty(file).map_err(std::io::Error::other)?;
    write_atomically(path, &json)?;
    Ok(path.to_path_buf())
}

/// The CSV file of the evaluations beside results file `path`: `<stem>.evaluations.csv`.
pub fn csv_path(path: &Path) -> PathBuf {
    path.with_extension("evaluations.csv")
}

/// The SVG figure of the anytime trace beside results file `path`: `<stem>.trace.svg`.
pub fn figure_path(path: &Path) -> PathBuf {
    path.with_extension("trace.svg")
}

/// Writes `bytes` to `path` (creating its directory) through `<path>.tmp` and a rename; on failure
/// the temporary file is removed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let temporary = temporary_path(path);
    let written =
        std::fs::write(&temporary, bytes).and_then(|()| std::fs::rename(&temporary, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_csv_and_the_figure_sit_beside_the_results_file() {
        let results = Path::new(".cursus/results/767337e6b363.json");
        assert_eq!(
            csv_path(results),
            Path::new(".cursus/results/767337e6b363.evaluations.csv")
        );
        assert_eq!(
            figure_path(results),
            Path::new(".cursus/results/767337e6b363.trace.svg")
        );
        assert_eq!(csv_path(Path::new("out")), Path::new("out.evaluations.csv"));
    }

    #[test]
    fn an_unwritable_target_is_refused_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("blocker");
        std::fs::write(&blocker, "a file, not a directory").unwrap();
        assert!(check_writable(&blocker.join("results.json")).is_err());
        let directory = dir.path().join("a-directory");
        std::fs::create_dir(&directory).unwrap();
        let error = check_writable(&directory).unwrap_err();
        assert!(error.to_string().contains("is a directory"), "{error}");
        let fine = dir.path().join("new/sub/results.json");
        check_writable(&fine).unwrap();
        let mut left: Vec<_> = std::fs::read_dir(dir.path().join("new/sub"))
            .unwrap()
            .map(|entry| entry.unwrap().file_name())
            .collect();
        left.extend(
            std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name()),
        );
        left.sort();
        assert_eq!(
            left,
            ["a-directory", "blocker", "new"],
            "no probe file is left"
        );
    }
}
