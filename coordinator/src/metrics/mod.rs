//! Metrics for Prometheus (`--metrics-listen ADDR` on `cursus coordinator` and `cursus run`):
//! the run's figures, read at each scrape from the standing the `status` line shows
//! ([`crate::run_status`]) and the coordinator's cluster counts, so that nothing is counted twice.
//!
//! - [`exposition`]: the figures and their Prometheus text (`prometheus-client`).
//! - [`endpoint`]: the HTTP server that serves them at `GET /metrics`.

pub mod endpoint;
pub mod exposition;
