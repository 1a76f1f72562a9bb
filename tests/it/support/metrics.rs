//! Scraping a real metrics endpoint (`--metrics-listen`): its address from the process's log, one
//! `GET /metrics` over a plain TCP connection, and the Prometheus text format parsed strictly
//! (every sample after its `# TYPE` line, every value a number).

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use super::{field_value, Process};

/// The address a process logged as `serving metrics address=...`.
pub fn metrics_address(process: &Process) -> SocketAddr {
    let line = process.wait_for(&["serving metrics", "address="], 1, Duration::from_secs(20));
    field_value(&line, "address")
        .and_then(|address| address.parse().ok())
        .unwrap_or_else(|| panic!("no address in {line}"))
}

/// One sample of a scrape.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The metric's name (`cursus_evaluations_committed_total`).
    pub name: String,
    /// Its labels, in order.
    pub labels: Vec<(String, String)>,
    /// Its value.
    pub value: f64,
}

/// A parsed scrape: its samples, and each metric's type from its `# TYPE` line.
#[derive(Debug, Clone, Default)]
pub struct Scrape {
    pub samples: Vec<Sample>,
    pub types: HashMap<String, String>,
}

impl Scrape {
    /// The value of the unlabelled sample `name`, if present.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.samples
            .iter()
            .find(|sample| sample.name == name && sample.labels.is_empty())
            .map(|sample| sample.value)
    }

    /// [`Scrape::value`], which must be present.
    pub fn get(&self, name: &str) -> f64 {
        self.value(name)
            .unwrap_or_else(|| panic!("no {name} in the scrape: {self:?}"))
    }

    /// The labels of the sample `name`, which must be present.
    pub fn labels(&self, name: &str) -> &[(String, String)] {
        &self
            .samples
            .iter()
            .find(|sample| sample.name == name)
            .unwrap_or_else(|| panic!("no {name} in the scrape: {self:?}"))
            .labels
    }
}

/// `GET /metrics` from `address`: the parsed body of a 200 answer with the Prometheus text
/// format's content type, or `None` if nothing listens there (any other answer panics).
pub fn scrape(address: SocketAddr) -> Option<Scrape> {
    let mut stream = TcpStream::connect_timeout(&address, Duration::from_secs(5)).ok()?;
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .ok()?;
    stream
        .write_all(format!("GET /metrics HTTP/1.1\r\nHost: {address}\r\n\r\n").as_bytes())
        .ok()?;
    let mut answer = String::new();
    // The process may end mid-answer (the run is over): no scrape then.
    stream.read_to_string(&mut answer).ok()?;
    if answer.is_empty() {
        return None;
    }
    let (head, body) = answer
        .split_once("\r\n\r\n")
        .unwrap_or_else(|| panic!("no HTTP head in {answer:?}"));
    assert!(head.starts_with("HTTP/1.1 200 OK\r\n"), "{head}");
    assert!(
        head.to_ascii_lowercase()
            .contains("content-type: text/plain; version=0.0.4; charset=utf-8"),
        "{head}"
    );
    Some(parse(body))
}

/// Parses Prometheus text (version 0.0.4) strictly: `# HELP` and `# TYPE` lines, then samples
/// `name{label="value",...} value` of a declared metric (a counter's samples end in `_total`).
pub fn parse(text: &str) -> Scrape {
    let mut scrape = Scrape::default();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# TYPE ") {
            let (name, kind) = rest.split_once(' ').expect("# TYPE name type");
            assert!(
                ["counter", "gauge", "untyped", "histogram", "summary"].contains(&kind),
                "{line}"
            );
            scrape.types.insert(name.to_string(), kind.to_string());
            continue;
        }
        if line.starts_with("# HELP ") {
            continue;
        }
        assert!(!line.is_empty() && !line.starts_with('#'), "{line:?}");
        let (series, value) = line.rsplit_once(' ').expect("a sample: series value");
        let value: f64 = match value {
            "+Inf" => f64::INFINITY,
            "-Inf" => f64::NEG_INFINITY,
            other => other
                .parse()
                .unwrap_or_else(|_| panic!("not a number: {line}")),
        };
        let (name, labels) = match series.split_once('{') {
            None => (series.to_string(), Vec::new()),
            Some((name, rest)) => {
                let inner = rest.strip_suffix('}').expect("labels end with }");
                let labels = inner
                    .split("\",")
                    .map(|pair| {
                        let (key, value) = pair.split_once("=\"").expect("label=\"value\"");
                        (key.to_string(), value.trim_end_matches('"').to_string())
                    })
                    .collect();
                (name.to_string(), labels)
            }
        };
        let kind = scrape
            .types
            .get(&name)
            .unwrap_or_else(|| panic!("{name} sampled before its # TYPE line"));
        if kind == "counter" {
            assert!(name.ends_with("_total"), "counter {name}");
        }
        scrape.samples.push(Sample {
            name,
            labels,
            value,
        });
    }
    scrape
}
