//! How the binary prints a run that failed on a worker: the worker's error (a Python traceback)
//! reaches the run's error escaped into one line, as the coordinator logs it (`\n` for each line
//! break, so that a worker cannot forge log lines); the final `error:` message gives it back its
//! line breaks and tabs. Other escapes (`\u{1b}`, ...) stay escaped, so a terminal shows them as
//! text rather than obeying them.

use cursus_coordinator::driver::DriverError;
use cursus_coordinator::evaluator::EvaluatorError;
use cursus_coordinator::run::RunError;

/// The text of `error` for the final message: a worker's message on lines of its own.
pub fn readable(error: &RunError) -> String {
    let text = error.to_string();
    let driver = match error {
        RunError::Driver(driver) => driver,
        RunError::Failed(failed) => &failed.error,
        _ => return text,
    };
    match driver {
        DriverError::Evaluator(EvaluatorError::Remote { message, .. }) if !message.is_empty() => {
            text.replacen(
                message.as_str(),
                &format!("\n{}", with_line_breaks(message)),
                1,
            )
        }
        _ => text,
    }
}

/// `escaped` (text escaped by `char::escape_debug`) with `\n`, `\r`, `\t`, `\\`, `\"` and `\'`
/// turned back into their characters; every other escape is kept as written.
pub fn with_line_breaks(escaped: &str) -> String {
    let mut out = String::with_capacity(escaped.len());
    let mut chars = escaped.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('r') => out.push('\r'),
            Some('t') => out.push('\t'),
            Some(kept @ ('\\' | '"' | '\'')) => out.push(kept),
            Some(other) => {
                out.push('\\');
                out.push(other);
            }
            None => out.push('\\'),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_traceback_gets_its_lines_back_and_escape_sequences_stay_text() {
        let traceback = "Traceback (most recent call last):\n  File \"x.py\", line 3, in score\n\traise KeyError('no such lake')\nKeyError: 'no such lake' \\ \u{1b}[31m";
        let escaped: String = traceback.chars().flat_map(char::escape_debug).collect();
        assert!(!escaped.contains('\n'));
        assert_eq!(
            with_line_breaks(&escaped),
            traceback.replace('\u{1b}', "\\u{1b}")
        );
        // A backslash before an `n` in the original is not a line break.
        let escaped: String = "a\\nb".chars().flat_map(char::escape_debug).collect();
        assert_eq!(with_line_breaks(&escaped), "a\\nb");
    }
}
