//! What a valid server configuration still exposes, said once at start: a token short enough to
//! guess ([`MIN_TOKEN_CHARS`]), and a plain-text listener reachable from other hosts (the token
//! and every policy then cross the network readable). Neither is refused (a test cluster on a
//! private network may want both); each is one WARN line naming what to change.

use std::net::SocketAddr;

use tracing::warn;

use super::config::ServerConfig;

/// Tokens shorter than this many characters are warned about.
pub const MIN_TOKEN_CHARS: usize = 16;

/// A risky but accepted server setting.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigWarning {
    /// The token has fewer than [`MIN_TOKEN_CHARS`] characters.
    ShortToken {
        /// Its length in characters.
        chars: usize,
    },
    /// The listener is not on a loopback address and serves no TLS.
    PlainTextListener {
        /// The address.
        listen: SocketAddr,
    },
}

/// The warnings of `config`, in the order they are logged.
pub fn warnings(config: &ServerConfig) -> Vec<ConfigWarning> {
    let mut warnings = Vec::new();
    let chars = config.token.chars().count();
    if chars < MIN_TOKEN_CHARS {
        warnings.push(ConfigWarning::ShortToken { chars });
    }
    if config.tls.is_none() && !config.listen.ip().is_loopback() {
        warnings.push(ConfigWarning::PlainTextListener {
            listen: config.listen,
        });
    }
    warnings
}

/// Logs each of [`warnings`] as one WARN line.
pub fn log_warnings(config: &ServerConfig) {
    for warning in warnings(config) {
        match warning {
            ConfigWarning::ShortToken { chars } => warn!(
                token_chars = chars,
                min_chars = MIN_TOKEN_CHARS,
                "short token: anyone who guesses it can join as a worker and send results; use at least 16 random characters (e.g. `openssl rand -hex 16 > token`)"
            ),
            ConfigWarning::PlainTextListener { listen } => warn!(
                address = %listen,
                "plain-text listener reachable from other hosts: the token and the policies cross the network unencrypted; serve TLS (--tls-cert, --tls-key) or listen on 127.0.0.1"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grpc::config::ServerOptions;

    fn config(listen: &str, token: &str) -> ServerConfig {
        let options = ServerOptions {
            listen: Some(listen.parse().unwrap()),
            ..Default::default()
        };
        ServerConfig::resolve(options, Some(token.into())).unwrap()
    }

    #[test]
    fn a_short_token_and_a_plain_text_listener_off_loopback_are_warned_about() {
        let long = "0123456789abcdef";
        assert_eq!(warnings(&config("127.0.0.1:0", long)), []);
        assert_eq!(warnings(&config("[::1]:0", long)), []);
        assert_eq!(
            warnings(&config("127.0.0.1:0", "x")),
            [ConfigWarning::ShortToken { chars: 1 }]
        );
        assert_eq!(
            warnings(&config("127.0.0.1:0", &long[..15])),
            [ConfigWarning::ShortToken { chars: 15 }]
        );
        for listen in ["0.0.0.0:50051", "[::]:50051", "10.1.2.3:50051"] {
            assert_eq!(
                warnings(&config(listen, "x")),
                [
                    ConfigWarning::ShortToken { chars: 1 },
                    ConfigWarning::PlainTextListener {
                        listen: listen.parse().unwrap()
                    }
                ],
                "{listen}"
            );
        }
    }
}
