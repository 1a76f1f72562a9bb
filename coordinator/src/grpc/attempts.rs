//! Failed attempts at a node's job (design.md §6.1): why each failed, and the error that ends the
//! run at the third ([`NodeFailure`]). An attempt fails when its worker reports that the
//! evaluation failed, when it runs past the evaluation deadline, or when the worker holding it is
//! lost or dropped; a hand-back, a leave or a refused result is not an attempt.

use std::fmt;
use std::time::Duration;

/// The most characters of one line of a worker's message kept in the summary of an attempt.
const SUMMARY_CHARS: usize = 200;

/// Why one attempt at a job failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AttemptFailure {
    /// The worker reported that the evaluation failed, with its message (for a Python worker,
    /// the exception's traceback).
    Failed(String),
    /// The attempt ran past the evaluation deadline (`--evaluation-timeout`).
    TimedOut(Duration),
    /// The worker holding the job was not heard from for the worker timeout (it died, or hung
    /// with its heartbeats).
    WorkerLost,
    /// The worker holding the job was dropped for sending too many invalid results.
    WorkerDropped,
}

/// One failed attempt: the worker (by name) and the cause.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FailedAttempt {
    /// The worker's registered name.
    pub worker: String,
    /// What went wrong.
    pub cause: AttemptFailure,
}

impl fmt::Display for FailedAttempt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let worker = &self.worker;
        match &self.cause {
            AttemptFailure::Failed(message) => {
                write!(f, "evaluation failed on {worker} ({})", summary(message))
            }
            AttemptFailure::TimedOut(after) => write!(
                f,
                "timed out after {} s on {worker} (--evaluation-timeout)",
                after.as_secs_f64()
            ),
            AttemptFailure::WorkerLost => write!(
                f,
                "worker {worker} was lost holding it (silent for the worker timeout)"
            ),
            AttemptFailure::WorkerDropped => write!(
                f,
                "worker {worker} was dropped holding it (too many invalid results)"
            ),
        }
    }
}

/// The end of a node whose every attempt failed: it ends the run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct NodeFailure {
    /// The node as log lines name it, `[a,b]`.
    pub node: String,
    /// Every failed attempt, in order.
    pub attempts: Vec<FailedAttempt>,
}

impl fmt::Display for NodeFailure {
    /// `node [a,b] failed 3 times: <cause>; <cause>; <cause>`, then the whole message of the
    /// last attempt that reported one (a traceback keeps its lines).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let count = self.attempts.len();
        let times = if count == 1 { "time" } else { "times" };
        write!(f, "node {} failed {count} {times}: ", self.node)?;
        for (index, attempt) in self.attempts.iter().enumerate() {
            if index > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{attempt}")?;
        }
        let last_message = self
            .attempts
            .iter()
            .rev()
            .find_map(|attempt| match &attempt.cause {
                AttemptFailure::Failed(message) => Some((&attempt.worker, message)),
                _ => None,
            });
        if let Some((worker, message)) = last_message {
            write!(
                f,
                "\nthe last error, from {worker}:\n{}",
                printable(message)
            )?;
        }
        Ok(())
    }
}

/// The last non-blank line of `message` (a traceback's exception line), printable and at most
/// [`SUMMARY_CHARS`] characters.
fn summary(message: &str) -> String {
    let line = message
        .lines()
        .rev()
        .map(str::trim)
        .find(|line| !line.is_empty())
        .unwrap_or("no message");
    let mut kept: String = printable(&line.chars().take(SUMMARY_CHARS).collect::<String>());
    if line.chars().nth(SUMMARY_CHARS).is_some() {
        kept.push_str("...");
    }
    kept
}

/// `text` with its line breaks and tabs kept and every other control character (escape
/// sequences a worker could send to the operator's terminal) escaped.
fn printable(text: &str) -> String {
    text.trim_end()
        .chars()
        .flat_map(|c| {
            let keep = !c.is_control() || c == '\n' || c == '\t';
            let escaped: Vec<char> = if keep {
                vec![c]
            } else {
                c.escape_default().collect()
            };
            escaped
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_failure_names_the_node_and_each_cause_in_order() {
        let failure = NodeFailure {
            node: "[a,b]".into(),
            attempts: vec![
                FailedAttempt {
                    worker: "w1".into(),
                    cause: AttemptFailure::WorkerLost,
                },
                FailedAttempt {
                    worker: "w2".into(),
                    cause: AttemptFailure::TimedOut(Duration::from_secs(600)),
                },
                FailedAttempt {
                    worker: "w3".into(),
                    cause: AttemptFailure::Failed(
                        "Traceback (most recent call last):\n  File \"d.py\", line 3, in train\nValueError: \x1b[31mboom\n"
                            .into(),
                    ),
                },
            ],
        };
        assert_eq!(
            failure.to_string(),
            "node [a,b] failed 3 times: worker w1 was lost holding it (silent for the worker \
             timeout); timed out after 600 s on w2 (--evaluation-timeout); evaluation failed on \
             w3 (ValueError: \\u{1b}[31mboom)\nthe last error, from w3:\nTraceback (most recent \
             call last):\n  File \"d.py\", line 3, in train\nValueError: \\u{1b}[31mboom"
        );
    }

    #[test]
    fn a_failure_without_a_message_has_no_last_error_and_long_lines_are_cut() {
        let failure = NodeFailure {
            node: "[]".into(),
            attempts: vec![FailedAttempt {
                worker: "w".into(),
                cause: AttemptFailure::WorkerDropped,
            }],
        };
        assert_eq!(
            failure.to_string(),
            "node [] failed 1 time: worker w was dropped holding it (too many invalid results)"
        );
        let long = "x".repeat(500);
        assert_eq!(summary(&long), format!("{}...", "x".repeat(SUMMARY_CHARS)));
        assert_eq!(summary("  \n"), "no message");
    }
}
