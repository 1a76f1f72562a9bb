//! The JSON log line format: one object per event, `timestamp`, `level`, then the event's fields
//! in the order they were written (`message` first), then `target` — tracing-subscriber's flattened
//! JSON layout, with one difference: the fields that hold a curriculum or the settings
//! ([`STRUCTURED_FIELDS`]) are logged as JSON text by the libraries (tracing cannot carry nested
//! values on stable Rust) and are written here as the JSON values they are, so that
//! `jq '.node[0]'` reads the first task of a node.

use std::fmt;

use serde_json::Value;
use tracing::field::{Field, Visit};
use tracing::{Event, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::{FormatTime, SystemTime};
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// Fields whose text is JSON (a list of task names, or the settings object), written as values.
pub const STRUCTURED_FIELDS: [&str; 4] =
    ["node", "best_curriculum", "verified_curriculum", "settings"];

/// The event formatter of `--log-format json`.
#[derive(Debug, Default, Clone, Copy)]
pub struct JsonLines;

impl<S, N> FormatEvent<S, N> for JsonLines
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        _context: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        let mut timestamp = String::new();
        SystemTime.format_time(&mut Writer::new(&mut timestamp))?;
        let metadata = event.metadata();
        let mut fields = Fields::default();
        event.record(&mut fields);
        let mut entries = vec![
            ("timestamp".to_string(), Value::String(timestamp)),
            (
                "level".to_string(),
                Value::String(metadata.level().to_string()),
            ),
        ];
        entries.extend(fields.entries);
        entries.push((
            "target".to_string(),
            Value::String(metadata.target().to_string()),
        ));
        writeln!(writer, "{}", object_line(&entries))
    }
}

/// `{"key":value,...}` in the given order.
fn object_line(entries: &[(String, Value)]) -> String {
    let members: Vec<String> = entries
        .iter()
        .map(|(key, value)| format!("{}:{value}", Value::String(key.clone())))
        .collect();
    format!("{{{}}}", members.join(","))
}

/// An event's fields, typed: numbers and booleans as JSON numbers and booleans, the
/// [`STRUCTURED_FIELDS`] as the JSON they hold, everything else as a string.
#[derive(Debug, Default)]
struct Fields {
    entries: Vec<(String, Value)>,
}

impl Fields {
    fn push(&mut self, field: &Field, value: Value) {
        self.entries.push((field.name().to_string(), value));
    }

    fn push_text(&mut self, field: &Field, text: String) {
        let value = if STRUCTURED_FIELDS.contains(&field.name()) {
            serde_json::from_str(&text).unwrap_or(Value::String(text))
        } else {
            Value::String(text)
        };
        self.push(field, value);
    }
}

impl Visit for Fields {
    fn record_f64(&mut self, field: &Field, value: f64) {
        // JSON has no NaN or infinity: those are written as null.
        let number = serde_json::Number::from_f64(value).map_or(Value::Null, Value::Number);
        self.push(field, number);
    }

    fn record_i64(&mut self, field: &Field, value: i64) {
        self.push(field, Value::from(value));
    }

    fn record_u64(&mut self, field: &Field, value: u64) {
        self.push(field, Value::from(value));
    }

    fn record_bool(&mut self, field: &Field, value: bool) {
        self.push(field, Value::Bool(value));
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        self.push_text(field, value.to_string());
    }

    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        self.push_text(field, format!("{value:?}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log_capture::Captured;

    fn logged(emit: impl FnOnce()) -> Value {
        let captured = Captured::default();
        let writer = captured.clone();
        let subscriber = tracing_subscriber::fmt()
            .event_format(JsonLines)
            .with_writer(move || writer.clone())
            .finish();
        tracing::subscriber::with_default(subscriber, emit);
        let text = captured.text();
        assert_eq!(text.lines().count(), 1, "{text}");
        serde_json::from_str(text.trim_end()).unwrap()
    }

    #[test]
    fn fields_are_typed_and_curricula_are_lists() {
        let line = logged(|| {
            tracing::info!(
                node = %r#"["4","pit_min"]"#,
                score = 12.5,
                cost = 300_u64,
                from_cache = false,
                reason = "[not json",
                "node committed"
            );
        });
        assert_eq!(line["message"], "node committed");
        assert_eq!(line["level"], "INFO");
        assert_eq!(line["node"], serde_json::json!(["4", "pit_min"]));
        assert_eq!(line["node"][0], "4");
        assert_eq!(line["score"], 12.5);
        assert_eq!(line["cost"], 300);
        assert_eq!(line["from_cache"], false);
        assert_eq!(
            line["reason"], "[not json",
            "only the structured fields are parsed"
        );
        assert!(line["timestamp"].as_str().is_some_and(|t| t.contains('T')));
        assert_eq!(line["target"], module_path!());
    }

    #[test]
    fn settings_are_an_object_and_non_finite_numbers_null() {
        let line = logged(|| {
            tracing::info!(settings = %r#"{"target_episodes":400}"#, score = f64::NAN, "run started");
        });
        assert_eq!(line["settings"]["target_episodes"], 400);
        assert!(line["score"].is_null());
    }

    #[test]
    fn every_curriculum_field_is_a_list_of_names() {
        for field in crate::text_log::CURRICULUM_FIELDS {
            assert!(STRUCTURED_FIELDS.contains(&field), "{field}");
        }
        let line = logged(|| {
            tracing::info!(
                verified_curriculum = Some(r#"["S4R2","S4R1"]"#),
                seconds = 1.234567891,
                "run finished"
            );
        });
        assert_eq!(
            line["verified_curriculum"],
            serde_json::json!(["S4R2", "S4R1"])
        );
        assert_eq!(line["seconds"], 1.234567891, "every digit");
    }

    #[test]
    fn the_keys_keep_the_event_order() {
        let entries = vec![
            ("timestamp".to_string(), Value::from("t")),
            ("level".to_string(), Value::from("INFO")),
            ("message".to_string(), Value::from("m \"quoted\"")),
            ("target".to_string(), Value::from("x")),
        ];
        assert_eq!(
            object_line(&entries),
            r#"{"timestamp":"t","level":"INFO","message":"m \"quoted\"","target":"x"}"#
        );
    }
}
