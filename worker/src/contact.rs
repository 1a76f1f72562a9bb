//! The worker's contact with a coordinator: when one last answered, and what a failed call means.
//! A failure is temporary (the coordinator restarts, or the network is down: keep trying) unless
//! it can never succeed as configured — the coordinator's certificate is not trusted, or the URL's
//! scheme (http:// or https://) is not what the coordinator serves — which ends the worker
//! (exit 4). A worker that hears from no coordinator for `give_up_after` gives up (exit 3); the
//! clock restarts whenever a coordinator answers.

use std::error::Error;
use std::sync::Mutex;
use std::time::Duration;

use tokio::time::Instant;
use tonic::{Code, Status};

use crate::error::WorkerError;

/// When a coordinator last answered; shared by the slots, the heartbeat and the registration.
#[derive(Debug)]
pub struct Contact {
    coordinator: String,
    give_up_after: Duration,
    last_answer: Mutex<Instant>,
}

impl Contact {
    /// Contact with `coordinator` (its URL, for messages), giving up after `give_up_after`
    /// without an answer; the clock starts now.
    pub fn new(coordinator: String, give_up_after: Duration) -> Self {
        Contact {
            coordinator,
            give_up_after,
            last_answer: Mutex::new(Instant::now()),
        }
    }

    /// A coordinator answered: the give-up clock restarts.
    pub fn answered(&self) {
        *self.last_answer.lock().expect("contact lock") = Instant::now();
    }

    /// How long ago a coordinator last answered.
    pub fn silence(&self) -> Duration {
        self.last_answer.lock().expect("contact lock").elapsed()
    }

    /// After a call failed with `status`: `Ok` to try again later, or why the worker must stop
    /// (a permanent handshake failure, or no answer for the give-up time). A status that the
    /// coordinator itself sent (the call reached it) counts as an answer.
    pub fn failed(&self, status: &Status) -> Result<(), WorkerError> {
        if let Some(reason) = permanent_failure(&self.coordinator, status) {
            return Err(WorkerError::Handshake {
                coordinator: self.coordinator.clone(),
                reason,
            });
        }
        if answered_by_coordinator(status) {
            self.answered();
            return Ok(());
        }
        self.check(&error_chain(status))
    }

    /// `Ok` while the give-up time has not passed since the last answer.
    pub fn check(&self, last_error: &str) -> Result<(), WorkerError> {
        let silence = self.silence();
        if silence >= self.give_up_after {
            return Err(WorkerError::Unreachable {
                coordinator: self.coordinator.clone(),
                tried: silence,
                last_error: last_error.to_string(),
            });
        }
        Ok(())
    }
}

/// True if `status` was sent by a coordinator rather than made up by the client because the call
/// did not get through (transport failures are UNAVAILABLE, UNKNOWN or CANCELLED, with a source).
fn answered_by_coordinator(status: &Status) -> bool {
    !matches!(
        status.code(),
        Code::Unavailable | Code::Unknown | Code::Cancelled | Code::DeadlineExceeded
    ) && status.source().is_none()
}

/// The status's message and every error it came from, as one line.
pub fn error_chain(status: &Status) -> String {
    let mut text = status.message().to_string();
    let mut source = status.source();
    while let Some(error) = source {
        let line = error.to_string();
        if !text.contains(&line) {
            text.push_str(": ");
            text.push_str(&line);
        }
        source = next_source(error);
    }
    text
}

/// The error under `error`; for an I/O error, the error it wraps (`io::Error::source` skips it).
fn next_source<'a>(error: &'a (dyn Error + 'static)) -> Option<&'a (dyn Error + 'static)> {
    if let Some(io) = error.downcast_ref::<std::io::Error>() {
        if let Some(inner) = io.get_ref() {
            return Some(inner);
        }
    }
    error.source()
}

/// Why `status` can never turn into success with this configuration, if it cannot: a TLS error
/// about the coordinator's certificate, or a TLS or HTTP/2 conversation with a peer that speaks
/// the other one.
pub fn permanent_failure(coordinator: &str, status: &Status) -> Option<String> {
    let https = coordinator.starts_with("https://");
    let mut source = status.source();
    while let Some(error) = source {
        if let Some(tls) = error.downcast_ref::<rustls::Error>() {
            return tls_failure(tls);
        }
        if !https {
            if let Some(reason) = plain_text_to_tls(error) {
                return Some(reason);
            }
        }
        source = next_source(error);
    }
    None
}

/// The permanent TLS errors, with what to do about them.
fn tls_failure(error: &rustls::Error) -> Option<String> {
    use rustls::{CertificateError, Error};
    match error {
        Error::InvalidCertificate(CertificateError::UnknownIssuer) => Some(format!(
            "the coordinator's certificate is not signed by the CA of --tls-ca ({error})"
        )),
        Error::InvalidCertificate(
            CertificateError::NotValidForName | CertificateError::NotValidForNameContext { .. },
        ) => Some(format!(
            "the coordinator's certificate is not valid for this host name; give the name it is \
             for with --tls-domain, or use a certificate with this name in its subjectAltName ({error})"
        )),
        Error::InvalidCertificate(other) => {
            let text = other.to_string();
            let hint = if text.contains("CaUsedAsEndEntity") {
                "; the coordinator serves a CA certificate (basicConstraints CA:TRUE) as its own: \
                 serve a certificate signed by that CA instead (README, Distributed runs)"
            } else {
                ""
            };
            Some(format!(
                "the coordinator's certificate is refused ({error}){hint}"
            ))
        }
        Error::InvalidMessage(_) | Error::InappropriateMessage { .. } => Some(format!(
            "the coordinator does not speak TLS ({error}): use an http:// URL without --tls-ca, \
             or give the coordinator --tls-cert and --tls-key"
        )),
        Error::AlertReceived(alert) => Some(format!(
            "the coordinator refused the TLS handshake (alert {alert:?})"
        )),
        Error::PeerIncompatible(_) => Some(format!(
            "the coordinator's TLS is incompatible with this worker's ({error})"
        )),
        _ => None,
    }
}

/// An HTTP/2 client (http:// URL) talking to a TLS server sees the server's TLS alert as a
/// malformed frame, or the connection closed before any frame.
fn plain_text_to_tls(error: &(dyn Error + 'static)) -> Option<String> {
    let text = error.to_string();
    let frame_error = [
        "frame with invalid size",
        "invalid HTTP/2 frame",
        "frame size",
    ]
    .iter()
    .any(|sign| text.contains(sign));
    frame_error.then(|| {
        format!(
            "the coordinator does not speak plain HTTP/2 ({text}); it probably serves TLS: use an \
             https:// URL with --tls-ca"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transport_failure(error: impl Error + Send + Sync + 'static) -> Status {
        Status::from_error(Box::new(error))
    }

    #[tokio::test(start_paused = true)]
    async fn the_worker_gives_up_after_the_silence_and_an_answer_restarts_the_clock() {
        let contact = Contact::new("http://c:1".into(), Duration::from_secs(10));
        let refused = transport_failure(std::io::Error::new(
            std::io::ErrorKind::ConnectionRefused,
            "connection refused",
        ));
        tokio::time::advance(Duration::from_secs(9)).await;
        assert!(contact.failed(&refused).is_ok());
        // The coordinator answered NOT_FOUND (it restarted): that is an answer.
        assert!(contact.failed(&Status::not_found("unknown worker")).is_ok());
        tokio::time::advance(Duration::from_secs(9)).await;
        assert!(contact.failed(&refused).is_ok());
        tokio::time::advance(Duration::from_secs(1)).await;
        let error = contact.failed(&refused).unwrap_err();
        assert_eq!(error.exit_code(), crate::error::EXIT_UNREACHABLE);
        let message = error.to_string();
        assert!(
            message.contains("http://c:1") && message.contains("10.0 s"),
            "{message}"
        );
        assert!(message.contains("connection refused"), "{message}");
    }

    #[test]
    fn certificate_errors_are_permanent_and_connection_errors_are_not() {
        let contact = Contact::new("https://c:1".into(), Duration::from_secs(10));
        let untrusted = transport_failure(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            rustls::Error::InvalidCertificate(rustls::CertificateError::UnknownIssuer),
        ));
        let error = contact.failed(&untrusted).unwrap_err();
        assert_eq!(error.exit_code(), crate::error::EXIT_REFUSED);
        assert!(error.to_string().contains("--tls-ca"), "{error}");
        let plain = transport_failure(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            rustls::Error::InvalidMessage(rustls::InvalidMessage::InvalidContentType),
        ));
        let error = contact.failed(&plain).unwrap_err().to_string();
        assert!(error.contains("does not speak TLS"), "{error}");
        let reset = transport_failure(std::io::Error::new(
            std::io::ErrorKind::ConnectionReset,
            "reset",
        ));
        assert!(contact.failed(&reset).is_ok());
    }
}
