//! The evaluations of a results file as CSV (RFC 4180, one header line, one row per committed
//! node in commit order), written beside the JSON as `<results stem>.evaluations.csv` so that
//! `pandas.read_csv` loads it. Columns, one per field of
//! [`EvaluationRecord`] (`docs/results.md` documents each):
//!
//! `index, curriculum, length, score, policy_change, source_steps, source_episodes, target_steps,
//! target_episodes, capped_configurations, cost, cumulative_cost, best_score_so_far, from_cache`
//!
//! A run that scores every node K ≥ 2 times (design.md §5.1) has one more column, `score_stderr`,
//! after `score`; a K = 1 run's file is the one above, byte for byte.
//!
//! `curriculum` is the task names in training order separated by single spaces (task names have
//! no spaces), empty for the root; `length` is their number. Numbers are written as Rust prints
//! them (the shortest text that reads back to the same `f64`), booleans as `true`/`false`.

use std::fmt::Write as _;

use cursus_common::node_result::NodeResult;

use crate::results_file::EvaluationRecord;

/// The header line's column names, in order: the record's place, the node's numbers (named as
/// [`NodeResult::FIELDS`], with [`NodeResult::SCORE_STDERR`] after `score` if `score_stderr`),
/// then the record's budget columns.
pub fn columns(score_stderr: bool) -> Vec<&'static str> {
    let mut columns = vec!["index", "curriculum", "length"];
    for field in NodeResult::FIELDS {
        columns.push(field);
        if score_stderr && field == "score" {
            columns.push(NodeResult::SCORE_STDERR);
        }
    }
    columns.extend(["cost", "cumulative_cost", "best_score_so_far", "from_cache"]);
    columns
}

/// The CSV text of `evaluations`, header included; with a `score_stderr` column if
/// `score_stderr` (a run of K ≥ 2 scorings: every node has one; one without is left empty).
pub fn evaluations_csv(evaluations: &[EvaluationRecord], score_stderr: bool) -> String {
    let mut text = columns(score_stderr).join(",");
    text.push('\n');
    for record in evaluations {
        let stderr = match (score_stderr, record.result.score_stderr) {
            (false, _) => String::new(),
            (true, Some(value)) => format!(",{value}"),
            (true, None) => ",".to_string(),
        };
        writeln!(
            text,
            "{},{},{},{}{},{},{},{},{},{},{},{},{},{},{}",
            record.index,
            quoted(&record.curriculum.join(" ")),
            record.curriculum.len(),
            record.result.score,
            stderr,
            record.result.policy_change,
            record.result.source_steps,
            record.result.source_episodes,
            record.result.target_steps,
            record.result.target_episodes,
            record.result.capped_configurations,
            record.cost,
            record.cumulative_cost,
            record.best_score_so_far,
            record.from_cache,
        )
        .expect("writing to a String");
    }
    text
}

/// A field as CSV: as is, or in double quotes (inner quotes doubled) if it holds a comma, a quote
/// or a line break.
fn quoted(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::testing::sample_result;

    fn record(index: usize, curriculum: &[&str], score: f64) -> EvaluationRecord {
        EvaluationRecord {
            index,
            curriculum: curriculum.iter().map(|name| name.to_string()).collect(),
            result: sample_result(score),
            cost: 40,
            cumulative_cost: 40 * (index as u64 + 1),
            best_score_so_far: score.max(1.5),
            from_cache: index == 1,
        }
    }

    #[test]
    fn one_row_per_evaluation_with_every_field_in_its_column() {
        let text = evaluations_csv(
            &[
                record(0, &[], 1.5),
                record(1, &["4", "pit_min"], -0.125),
                record(2, &["odd,name"], 2.0),
            ],
            false,
        );
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "index,curriculum,length,score,policy_change,source_steps,source_episodes,\
             target_steps,target_episodes,capped_configurations,cost,cumulative_cost,\
             best_score_so_far,from_cache"
        );
        assert_eq!(lines[1], "0,,0,1.5,0.25,10,2,30,4,1,40,40,1.5,false");
        assert_eq!(
            lines[2],
            "1,4 pit_min,2,-0.125,0.25,10,2,30,4,1,40,80,1.5,true"
        );
        assert_eq!(
            lines[3],
            "2,\"odd,name\",1,2,0.25,10,2,30,4,1,40,120,2,false"
        );
        assert_eq!(lines.len(), 4);
        assert!(text.ends_with('\n'));
    }

    #[test]
    fn a_run_of_repeated_scorings_has_a_score_stderr_column_after_the_score() {
        let mut first = record(0, &[], 1.5);
        first.result.score_stderr = Some(0.25);
        let mut second = record(1, &["4"], -0.125);
        second.result.score_stderr = Some(0.0);
        let text = evaluations_csv(&[first, second], true);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "index,curriculum,length,score,score_stderr,policy_change,source_steps,\
             source_episodes,target_steps,target_episodes,capped_configurations,cost,\
             cumulative_cost,best_score_so_far,from_cache"
        );
        assert_eq!(lines[1], "0,,0,1.5,0.25,0.25,10,2,30,4,1,40,40,1.5,false");
        assert_eq!(lines[2], "1,4,1,-0.125,0,0.25,10,2,30,4,1,40,80,1.5,true");
        assert_eq!(columns(true).len(), columns(false).len() + 1);
    }
}
