//! The shared-token check: every coordinator call must carry `authorization: Bearer <token>`.

use std::sync::Arc;

use tonic::{Request, Status};

use super::status::{to_status, ServiceError};

/// A tonic interceptor that refuses calls without the right token.
#[derive(Clone)]
pub struct TokenCheck {
    expected: Arc<[u8]>,
}

impl TokenCheck {
    /// Checks for `token`.
    pub fn new(token: &str) -> Self {
        TokenCheck {
            expected: format!("Bearer {token}").into_bytes().into(),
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
            Ok(request)
        } else {
            Err(to_status(ServiceError::Unauthenticated))
        }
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
}
