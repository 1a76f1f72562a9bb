//! TLS for the tests: a self-signed certificate for `localhost` as PEM files, the coordinator's
//! flags that serve it, and a `cursus worker` that reaches its coordinator over `https://`.

use std::path::{Path, PathBuf};

use super::Process;

/// A self-signed certificate for `localhost` and its key, written to `dir` as
/// `{prefix}-cert.pem` and `{prefix}-key.pem`; returns their paths.
pub fn self_signed(dir: &Path, prefix: &str) -> (PathBuf, PathBuf) {
    let certified = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
    let cert = dir.join(format!("{prefix}-cert.pem"));
    let key = dir.join(format!("{prefix}-key.pem"));
    std::fs::write(&cert, certified.cert.pem()).unwrap();
    std::fs::write(&key, certified.signing_key.serialize_pem()).unwrap();
    (cert, key)
}

/// The coordinator's options that serve TLS with `cert` and `key`.
pub fn tls_flags<'a>(cert: &'a Path, key: &'a Path) -> [&'a str; 4] {
    [
        "--tls-cert",
        cert.to_str().unwrap(),
        "--tls-key",
        key.to_str().unwrap(),
    ]
}

/// Starts a worker named `name` for the TLS coordinator on `port` (at `https://localhost`),
/// trusting the CA certificate `ca`.
pub fn tls_worker(dir: &Path, port: u16, name: &str, ca: &Path) -> Process {
    let url = format!("https://localhost:{port}");
    let args = [
        "worker",
        "--coordinator",
        &url,
        "--tls-ca",
        ca.to_str().unwrap(),
        "--name",
        name,
    ];
    Process::spawn(name, dir, &args)
}
