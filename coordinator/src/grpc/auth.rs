//! The shared-token check: every coordinator call must carry `authorization: Bearer <token>`.
//! Refused calls are logged with the peer's address, at most one line per
//! [`REFUSAL_LOG_INTERVAL`]; the next line counts the refusals left out meanwhile.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tonic::{Request, Status};
use tracing::warn;

use super::status::{to_status, ServiceError};

/// The shortest time between two log lines about refused calls.
pub const REFUSAL_LOG_INTERVAL: Duration = Duration::from_secs(1);

/// A tonic interceptor that refuses calls without the right token.
#[derive(Clone)]
pub struct TokenCheck {
    expected: Arc<[u8]>,
    refusals: Arc<Mutex<RefusalLog>>,
}

impl TokenCheck {
    /// Checks for `token`.
    pub fn new(token: &str) -> Self {
        TokenCheck {
            expected: format!("Bearer {token}").into_bytes().into(),
            refusals: Arc::new(Mutex::new(RefusalLog::default())),
        }
    }
}

impl tonic::service::Interceptor for TokenCheck {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        let presented = request
            .metadata()
            .get("authorization")
            .map(|value| value.as_bytes())
            .unwrap_or_default();
        if constant_time_equal(presented, &self.expected) {
            return Ok(request);
        }
        let due = self
            .refusals
            .lock()
            .expect("refusal log lock")
            .refused(Instant::now());
        if let Some(suppressed) = due {
            let peer = request.remote_addr();
            warn!(
                peer = %peer.map_or_else(|| "unknown".to_string(), |peer: SocketAddr| peer.to_string()),
                token_presented = !presented.is_empty(),
                suppressed,
                "call refused: missing or wrong token"
            );
        }
        Err(to_status(ServiceError::Unauthenticated))
    }
}

/// The rate limit of the refusal log lines (time is passed in).
#[derive(Debug, Default)]
struct RefusalLog {
    last_line: Option<Instant>,
    suppressed: u64,
}

impl RefusalLog {
    /// Counts one refusal; returns `Some(refusals left out since the last line)` if this one gets
    /// a log line.
    fn refused(&mut self, now: Instant) -> Option<u64> {
        let due = self
            .last_line
            .is_none_or(|last| now.saturating_duration_since(last) >= REFUSAL_LOG_INTERVAL);
        if !due {
            self.suppressed += 1;
            return None;
        }
        self.last_line = Some(now);
        Some(std::mem::take(&mut self.suppressed))
    }
}

/// Compares without an early exit on the first differing byte.
fn constant_time_equal(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic::service::Interceptor;

    fn request(header: Option<&str>) -> Request<()> {
        let mut request = Request::new(());
        if let Some(value) = header {
            request
                .metadata_mut()
                .insert("authorization", value.parse().unwrap());
        }
        request
    }

    #[test]
    fn only_the_right_token_passes() {
        let mut check = TokenCheck::new("s3cret");
        assert!(check.call(request(Some("Bearer s3cret"))).is_ok());
        for wrong in [
            None,
            Some("Bearer s3cre"),
            Some("Bearer s3cret2"),
            Some("s3cret"),
        ] {
            let status = check.call(request(wrong)).unwrap_err();
            assert_eq!(status.code(), tonic::Code::Unauthenticated, "{wrong:?}");
        }
    }

    #[test]
    fn refusals_get_at_most_one_line_per_interval_counting_the_rest() {
        let mut log = RefusalLog::default();
        let start = Instant::now();
        let at = |millis| start + Duration::from_millis(millis);
        // First refusal: a line. Two more within the second: none. After it: a line counting 2.
        assert_eq!(log.refused(at(0)), Some(0));
        assert_eq!(log.refused(at(10)), None);
        assert_eq!(log.refused(at(999)), None);
        assert_eq!(log.refused(at(1000)), Some(2));
        assert_eq!(log.refused(at(1500)), None);
        assert_eq!(log.refused(at(5000)), Some(1));
    }
}
