//! The metrics endpoint (`--metrics-listen ADDR`): a minimal HTTP/1.1 server, on the hyper that
//! tonic builds on, whose one page is `GET /metrics`, the run's figures rendered at each request
//! ([`RunMetrics::render`]). Other paths are 404, other methods 405.
//!
//! [`MetricsListener::bind`] binds at start, before any work, so that a bad address or a port in
//! use fails the command at once with an error naming `--metrics-listen`; it logs the bound
//! address (`serving metrics address=...`; port 0 picks a free one). [`MetricsListener::serve`]
//! answers until its task is aborted. Each connection serves one request (no keep-alive), must
//! send its request head within [`HEADER_TIMEOUT`], and at most [`MAX_CONNECTIONS`] are served at
//! once (more wait in the listen queue), so a scraper that misbehaves cannot hold the process.
//! The endpoint has neither TLS nor a token: bind it to a private network.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use cursus_common::entry_future::EntryFuture;
use http_body_util::Full;
use hyper::body::{Bytes, Incoming};
use hyper::header::{HeaderValue, ALLOW, CONTENT_TYPE};
use hyper::server::conn::http1;
use hyper::service::service_fn;
use hyper::{Method, Request, Response, StatusCode};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tracing::{debug, info, warn};

use super::exposition::{RunMetrics, CONTENT_TYPE as METRICS_CONTENT_TYPE};

/// The path of the figures.
pub const METRICS_PATH: &str = "/metrics";
/// Connections served at once.
pub const MAX_CONNECTIONS: usize = 16;
/// How long a connection may take to send its request head.
pub const HEADER_TIMEOUT: Duration = Duration::from_secs(10);
/// How long to wait after a failed accept (out of file descriptors, say) before the next one.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(100);

/// Why the metrics endpoint cannot start.
#[derive(Debug, thiserror::Error)]
pub enum MetricsError {
    /// The address cannot be bound (in use, not this machine's, not permitted).
    #[error("metrics-listen: cannot listen on {address}: {source} (give --metrics-listen an address of this machine with a free port, or port 0 for any free one)")]
    Bind {
        /// The address asked for.
        address: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The endpoint's bound listener, not serving yet.
#[derive(Debug)]
pub struct MetricsListener {
    listener: TcpListener,
    address: SocketAddr,
}

impl MetricsListener {
    /// Binds `address` and logs the bound address.
    pub async fn bind(address: SocketAddr) -> Result<Self, MetricsError> {
        let bind_error = |source| MetricsError::Bind { address, source };
        let listener = TcpListener::bind(address).await.map_err(bind_error)?;
        let bound = listener.local_addr().map_err(bind_error)?;
        info!(address = %bound, path = METRICS_PATH, "serving metrics");
        Ok(MetricsListener {
            listener,
            address: bound,
        })
    }

    /// The bound address (with the port picked for port 0).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Answers requests with `metrics` until the task is aborted. Boxed, so that the HTTP server
    /// is compiled here ([`EntryFuture`]).
    pub fn serve(self, metrics: RunMetrics) -> EntryFuture<'static, ()> {
        Box::pin(self.answer(metrics))
    }

    async fn answer(self, metrics: RunMetrics) {
        let metrics = Arc::new(metrics);
        let slots = Arc::new(Semaphore::new(MAX_CONNECTIONS));
        loop {
            let slot = slots
                .clone()
                .acquire_owned()
                .await
                .expect("the semaphore is never closed");
            let stream = match self.listener.accept().await {
                Ok((stream, _)) => stream,
                Err(error) => {
                    warn!(%error, "metrics endpoint: cannot accept a connection");
                    tokio::time::sleep(ACCEPT_BACKOFF).await;
                    continue;
                }
            };
            let metrics = metrics.clone();
            tokio::spawn(async move {
                let service = service_fn(move |request: Request<Incoming>| {
                    let response = respond(&metrics, &request);
                    async move { Ok::<_, Infallible>(response) }
                });
                let served = http1::Builder::new()
                    .timer(TokioTimer::new())
                    .header_read_timeout(HEADER_TIMEOUT)
                    .keep_alive(false)
                    .serve_connection(TokioIo::new(stream), service)
                    .await;
                if let Err(error) = served {
                    debug!(%error, "metrics connection ended with an error");
                }
                drop(slot);
            });
        }
    }
}

/// The answer to `request`: the figures for `GET /metrics`, else 404 or 405.
fn respond<B>(metrics: &RunMetrics, request: &Request<B>) -> Response<Full<Bytes>> {
    if request.uri().path() != METRICS_PATH {
        return plain(
            StatusCode::NOT_FOUND,
            "not found: the metrics are at /metrics\n".into(),
        );
    }
    if request.method() != Method::GET {
        let mut response = plain(
            StatusCode::METHOD_NOT_ALLOWED,
            "method not allowed: GET /metrics\n".into(),
        );
        response
            .headers_mut()
            .insert(ALLOW, HeaderValue::from_static("GET"));
        return response;
    }
    let mut response = Response::new(Full::new(Bytes::from(metrics.render())));
    response
        .headers_mut()
        .insert(CONTENT_TYPE, HeaderValue::from_static(METRICS_CONTENT_TYPE));
    response
}

/// A plain-text answer with `status`.
fn plain(status: StatusCode, body: String) -> Response<Full<Bytes>> {
    let mut response = Response::new(Full::new(Bytes::from(body)));
    *response.status_mut() = status;
    response.headers_mut().insert(
        CONTENT_TYPE,
        HeaderValue::from_static("text/plain; charset=utf-8"),
    );
    response
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::exposition::RunLabels;
    use crate::run_status::RunStatus;
    use std::sync::Mutex;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    /// Sends `request` to `address` and reads the whole answer (the server closes the connection).
    async fn exchange(address: SocketAddr, request: &str) -> String {
        let mut stream = tokio::net::TcpStream::connect(address).await.unwrap();
        stream.write_all(request.as_bytes()).await.unwrap();
        let mut answer = String::new();
        stream.read_to_string(&mut answer).await.unwrap();
        answer
    }

    #[tokio::test]
    async fn the_endpoint_serves_the_figures_at_metrics_and_nothing_else() {
        let listener = MetricsListener::bind("127.0.0.1:0".parse().unwrap())
            .await
            .unwrap();
        let address = listener.address();
        assert_ne!(address.port(), 0, "port 0 picks a free port");
        // A second bind of the same port fails, naming the flag.
        let taken = MetricsListener::bind(address)
            .await
            .unwrap_err()
            .to_string();
        assert!(
            taken.starts_with(&format!("metrics-listen: cannot listen on {address}: ")),
            "{taken}"
        );
        let labels = RunLabels {
            run: "r".into(),
            domain: "synthetic".into(),
            generator: "BFS".into(),
            unit: "steps".into(),
        };
        let status = Arc::new(Mutex::new(RunStatus::new(Some(100))));
        let server = tokio::spawn(listener.serve(RunMetrics::new(labels, status)));
        let ok = exchange(address, "GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n").await;
        assert!(ok.starts_with("HTTP/1.1 200 OK\r\n"), "{ok}");
        assert!(
            ok.contains("content-type: text/plain; version=0.0.4; charset=utf-8\r\n"),
            "{ok}"
        );
        assert!(ok.contains("\ncursus_budget_left 100\n"), "{ok}");
        let elsewhere = exchange(address, "GET / HTTP/1.1\r\nHost: x\r\n\r\n").await;
        assert!(elsewhere.starts_with("HTTP/1.1 404 "), "{elsewhere}");
        let posted = exchange(
            address,
            "POST /metrics HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n",
        )
        .await;
        assert!(posted.starts_with("HTTP/1.1 405 "), "{posted}");
        assert!(posted.contains("allow: GET\r\n"), "{posted}");
        server.abort();
    }
}
