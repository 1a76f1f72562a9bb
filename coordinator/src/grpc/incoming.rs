//! The server's accept loop: the connections tonic serves, within [`ConnectionSettings`]. At most
//! `max_connections` are open at once (a permit per connection; more wait in the kernel's listen
//! queue until one closes); each connection is watched, and closed when its first bytes do not
//! come within the handshake timeout or it then sends nothing for the idle timeout; and a failing
//! `accept` (no file descriptors left: EMFILE) is logged at most every
//! [`ACCEPT_ERROR_LOG_INTERVAL`] and retried after a growing pause instead of at once, so that it
//! does not spin a core.

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::StreamExt;
use tokio_util::sync::CancellationToken;
use tonic::transport::server::{Connected, TcpConnectInfo, TcpIncoming};
use tracing::{info, warn};

use super::config::ConnectionSettings;

/// The least time between two log lines about failing accepts.
pub const ACCEPT_ERROR_LOG_INTERVAL: Duration = Duration::from_secs(5);
/// The first pause after a failed accept; it doubles up to [`ACCEPT_BACKOFF_MAX`].
const ACCEPT_BACKOFF_MIN: Duration = Duration::from_millis(10);
/// The longest pause after failed accepts.
const ACCEPT_BACKOFF_MAX: Duration = Duration::from_secs(1);

/// The stream of watched connections tonic serves (`serve_with_incoming_shutdown`).
pub type Incoming = ReceiverStream<io::Result<WatchedConnection>>;

/// Accepts connections on `listener` until `stop` or until the returned stream is dropped.
pub fn accept_loop(
    listener: TcpListener,
    settings: ConnectionSettings,
    stop: CancellationToken,
) -> Incoming {
    let (sender, receiver) = mpsc::channel(1);
    let incoming = TcpIncoming::from(listener)
        .with_nodelay(Some(true))
        .with_keepalive(Some(settings.tcp_keepalive));
    tokio::spawn(accept_connections(incoming, settings, sender, stop));
    ReceiverStream::new(receiver)
}

/// Logs a repeated failure at most once per interval, counting the lines left out.
#[derive(Debug, Default)]
struct RateLimitedLog {
    last: Option<Instant>,
    suppressed: u64,
}

impl RateLimitedLog {
    /// `Some(number left out since the last line)` if a line may be logged now.
    fn admit(&mut self, now: Instant, interval: Duration) -> Option<u64> {
        if self
            .last
            .is_some_and(|last| now.duration_since(last) < interval)
        {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.suppressed))
    }
}

async fn accept_connections(
    mut incoming: TcpIncoming,
    settings: ConnectionSettings,
    sender: mpsc::Sender<io::Result<WatchedConnection>>,
    stop: CancellationToken,
) {
    let permits = Arc::new(Semaphore::new(settings.max_connections));
    let mut errors = RateLimitedLog::default();
    let mut full = RateLimitedLog::default();
    let mut backoff = ACCEPT_BACKOFF_MIN;
    loop {
        let permit = match permits.clone().try_acquire_owned() {
            Ok(permit) => permit,
            Err(_) => {
                if let Some(suppressed) = full.admit(Instant::now(), ACCEPT_ERROR_LOG_INTERVAL) {
                    warn!(
                        max_connections = settings.max_connections,
                        suppressed, "connection limit reached: new connections wait"
                    );
                }
                tokio::select! {
                    permit = permits.clone().acquire_owned() => permit.expect("the semaphore is never closed"),
                    () = stop.cancelled() => return,
                    () = sender.closed() => return,
                }
            }
        };
        let accepted = tokio::select! {
            accepted = incoming.next() => accepted,
            () = stop.cancelled() => return,
            () = sender.closed() => return,
        };
        match accepted {
            Some(Ok(stream)) => {
                backoff = ACCEPT_BACKOFF_MIN;
                let connection = WatchedConnection::new(stream, permit, settings);
                if sender.send(Ok(connection)).await.is_err() {
                    return;
                }
            }
            Some(Err(error)) => {
                if let Some(suppressed) = errors.admit(Instant::now(), ACCEPT_ERROR_LOG_INTERVAL) {
                    warn!(%error, suppressed, retry_ms = backoff.as_millis() as u64, "accepting a connection failed");
                }
                drop(permit);
                tokio::select! {
                    () = tokio::time::sleep(backoff) => {}
                    () = stop.cancelled() => return,
                }
                backoff = (backoff * 2).min(ACCEPT_BACKOFF_MAX);
            }
            None => {
                info!("listener closed");
                return;
            }
        }
    }
}

/// An accepted connection with its permit and its watchdog: reading fails with `TimedOut` once
/// the deadline passes — the handshake timeout until the first bytes arrive, then the idle
/// timeout after the last bytes read — which makes the server close the connection.
#[derive(Debug)]
pub struct WatchedConnection {
    stream: TcpStream,
    _permit: OwnedSemaphorePermit,
    deadline: Pin<Box<Sleep>>,
    idle_timeout: Duration,
}

impl WatchedConnection {
    fn new(stream: TcpStream, permit: OwnedSemaphorePermit, settings: ConnectionSettings) -> Self {
        let first_bytes = settings.handshake_timeout.min(settings.idle_timeout);
        WatchedConnection {
            stream,
            _permit: permit,
            deadline: Box::pin(tokio::time::sleep(first_bytes)),
            idle_timeout: settings.idle_timeout,
        }
    }
}

impl Connected for WatchedConnection {
    type ConnectInfo = TcpConnectInfo;

    fn connect_info(&self) -> TcpConnectInfo {
        self.stream.connect_info()
    }
}

impl AsyncRead for WatchedConnection {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        match Pin::new(&mut self.stream).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                if buf.filled().len() > before {
                    let deadline = Instant::now() + self.idle_timeout;
                    self.deadline.as_mut().reset(deadline);
                }
                Poll::Ready(Ok(()))
            }
            Poll::Ready(Err(error)) => Poll::Ready(Err(error)),
            Poll::Pending => match self.deadline.as_mut().poll(cx) {
                Poll::Ready(()) => Poll::Ready(Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "connection silent past its timeout",
                ))),
                Poll::Pending => Poll::Pending,
            },
        }
    }
}

impl AsyncWrite for WatchedConnection {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_failure_is_logged_once_per_interval_with_the_count_left_out() {
        let mut log = RateLimitedLog::default();
        let start = Instant::now();
        let interval = Duration::from_secs(5);
        assert_eq!(log.admit(start, interval), Some(0));
        for millis in [1, 10, 4999] {
            assert_eq!(
                log.admit(start + Duration::from_millis(millis), interval),
                None
            );
        }
        assert_eq!(log.admit(start + interval, interval), Some(3));
        assert_eq!(log.admit(start + interval * 2, interval), Some(0));
    }

    #[tokio::test(start_paused = true)]
    async fn a_silent_connection_is_closed_after_the_handshake_timeout() {
        use tokio::io::AsyncReadExt;
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let address = listener.local_addr().unwrap();
        let settings = ConnectionSettings {
            handshake_timeout: Duration::from_secs(3),
            idle_timeout: Duration::from_secs(7),
            ..ConnectionSettings::default()
        };
        let mut incoming = accept_loop(listener, settings, CancellationToken::new());
        let _client = TcpStream::connect(address).await.unwrap();
        let mut connection = incoming.next().await.unwrap().unwrap();
        let started = Instant::now();
        let mut byte = [0u8; 1];
        let error = connection.read(&mut byte).await.unwrap_err();
        assert_eq!(error.kind(), io::ErrorKind::TimedOut);
        // Paused time: the read fails exactly when the first-bytes deadline passes.
        assert_eq!(started.elapsed(), Duration::from_secs(3));
    }
}
