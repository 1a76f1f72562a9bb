//! The text log line format's fields: tracing-subscriber's own (`name=value`, the message bare,
//! ANSI only on a terminal), with two differences made for a reader rather than a parser. A
//! curriculum ([`CURRICULUM_FIELDS`], which the libraries log as JSON text for the JSON format)
//! reads as the summary writes it, `4 -> step_min -> 1_L` (the empty one, the root, as `[]`);
//! and a floating-point number is rounded to 3 decimals (`rate=198862.837`, `seconds=1.532`),
//! or to 3 significant digits when it is smaller than 0.001. `--log-format json` keeps every
//! digit and the curricula as lists ([`crate::json_log`]).

use std::fmt;

use tracing::field::{Field, Visit};
use tracing_subscriber::field::{MakeVisitor, VisitFmt, VisitOutput};
use tracing_subscriber::fmt::format::{DefaultVisitor, Writer};

/// Fields whose text is a curriculum: a JSON list of task names.
pub const CURRICULUM_FIELDS: [&str; 3] = ["node", "best_curriculum", "verified_curriculum"];

/// The field formatter of `--log-format text` (`fmt_fields`).
#[derive(Debug, Default, Clone, Copy)]
pub struct TextFields;

impl<'a> MakeVisitor<Writer<'a>> for TextFields {
    type Visitor = TextVisitor<'a>;

    fn make_visitor(&self, target: Writer<'a>) -> Self::Visitor {
        TextVisitor(DefaultVisitor::new(target, true))
    }
}

/// Writes one event's fields as tracing-subscriber's default visitor does, after rewriting the
/// curricula and the floating-point numbers.
pub struct TextVisitor<'a>(DefaultVisitor<'a>);

impl Visit for TextVisitor<'_> {
    fn record_f64(&mut self, field: &Field, value: f64) {
        self.0
            .record_debug(field, &format_args!("{}", rounded(value)));
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        match curriculum(field, value) {
            Some(text) => self.0.record_debug(field, &format_args!("{text}")),
            None => self.0.record_str(field, value),
        }
    }

    fn record_error(&mut self, field: &Field, value: &(dyn std::error::Error + 'static)) {
        self.0.record_error(field, value);
    }

    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        // `node = %label` arrives here: its Debug is the label's Display.
        if CURRICULUM_FIELDS.contains(&field.name()) {
            if let Some(text) = curriculum(field, &format!("{value:?}")) {
                return self.0.record_debug(field, &format_args!("{text}"));
            }
        }
        self.0.record_debug(field, value);
    }
}

impl VisitOutput<fmt::Result> for TextVisitor<'_> {
    fn finish(self) -> fmt::Result {
        self.0.finish()
    }
}

impl VisitFmt for TextVisitor<'_> {
    fn writer(&mut self) -> &mut dyn fmt::Write {
        self.0.writer()
    }
}

/// The curriculum of a [`CURRICULUM_FIELDS`] field as the summary writes it (`a -> b`; `[]` for
/// the empty one), or `None` if `field` is not one or `text` is not a JSON list of names.
fn curriculum(field: &Field, text: &str) -> Option<String> {
    if !CURRICULUM_FIELDS.contains(&field.name()) {
        return None;
    }
    let names: Vec<String> = serde_json::from_str(text).ok()?;
    Some(if names.is_empty() {
        "[]".to_string()
    } else {
        names.join(" -> ")
    })
}

/// `value` with 3 decimals, or 3 significant digits below 0.001 (`1.23e-5`); NaN and the
/// infinities as Rust writes them.
fn rounded(value: f64) -> String {
    if value.is_finite() && value != 0.0 && value.abs() < 0.001 {
        format!("{value:.2e}")
    } else if value.is_finite() {
        format!("{value:.3}")
    } else {
        format!("{value}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log_capture::Captured;

    fn logged(emit: impl FnOnce()) -> String {
        let captured = Captured::default();
        let writer = captured.clone();
        let subscriber = tracing_subscriber::fmt()
            .fmt_fields(TextFields)
            .with_ansi(false)
            .with_writer(move || writer.clone())
            .finish();
        tracing::subscriber::with_default(subscriber, emit);
        captured.text()
    }

    #[test]
    fn curricula_read_as_the_summary_writes_them() {
        let best = Some(r#"["4","step_min","1_L"]"#.to_string());
        let line = logged(|| {
            tracing::info!(
                node = %r#"["4","step_min"]"#,
                best_curriculum = best.as_deref(),
                verified_curriculum = %"[]",
                reason = "[\"not\",\"a curriculum field\"]",
                "status"
            );
        });
        assert!(
            line.contains(
                " status node=4 -> step_min best_curriculum=4 -> step_min -> 1_L verified_curriculum=[] "
            ),
            "{line}"
        );
        assert!(
            line.contains(r#"reason="[\"not\",\"a curriculum field\"]""#),
            "other strings as before: {line}"
        );
    }

    #[test]
    fn a_curriculum_field_that_is_not_a_list_of_names_is_left_as_it_is() {
        let line = logged(|| tracing::warn!(node = %"root", best_curriculum = "[1]", "x"));
        assert!(
            line.contains(r#"node=root best_curriculum="[1]""#),
            "{line}"
        );
    }

    #[test]
    fn numbers_are_rounded_to_three_decimals_and_counts_kept() {
        let line = logged(|| {
            tracing::info!(
                rate = 198862.83712345,
                seconds = 1.5,
                tiny = 0.0000123456,
                zero = 0.0,
                missing = f64::NAN,
                spent = 1988628_u64,
                left = -3_i64,
                "status"
            );
        });
        assert!(
            line.contains(
                "rate=198862.837 seconds=1.500 tiny=1.23e-5 zero=0.000 missing=NaN spent=1988628 left=-3"
            ),
            "{line}"
        );
    }
}
