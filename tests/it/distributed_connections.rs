//! The coordinator's connection handling with a real process and raw sockets: a connection that
//! sends nothing is closed after the handshake timeout, one that falls silent after its first
//! bytes after the idle timeout; connections beyond `--max-connections` wait while the open ones
//! are served; and with file descriptors exhausted the accept loop neither spins a core nor stays
//! silent (one rate-limited log line).

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;

use crate::support::idle_coordinator;

/// Waits (bounded by `limit`) for the server to close `stream`; returns how long that took.
fn closed_after(stream: &mut TcpStream, limit: Duration) -> Duration {
    let started = Instant::now();
    stream.set_read_timeout(Some(limit)).unwrap();
    let mut buffer = [0u8; 4096];
    loop {
        match stream.read(&mut buffer) {
            Ok(0) => return started.elapsed(),
            // The server's SETTINGS frame (HTTP/2) or anything else: keep reading.
            Ok(_) => continue,
            Err(error)
                if matches!(
                    error.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                panic!("the connection is still open after {limit:?}")
            }
            Err(_) => return started.elapsed(),
        }
    }
}

/// The HTTP/2 client preface and an empty SETTINGS frame: what a client sends first.
const HTTP2_PREFACE: &[u8] =
    b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\x00\x00\x00\x04\x00\x00\x00\x00\x00";

#[test]
fn silent_connections_are_closed_after_the_handshake_and_idle_timeouts() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = idle_coordinator(
        dir.path(),
        &[
            "--handshake-timeout",
            "1",
            "--idle-timeout",
            "4",
            "--keepalive-interval",
            "1",
            "--keepalive-timeout",
            "60",
        ],
    );
    // Nothing at all: closed by the handshake timeout (1 s).
    let mut silent = TcpStream::connect(("127.0.0.1", port)).unwrap();
    let took = closed_after(&mut silent, Duration::from_secs(20));
    assert!(
        took >= Duration::from_millis(800) && took < Duration::from_secs(3),
        "{took:?}"
    );
    // The preface, then nothing (not even the answers to the server's pings): closed by the idle
    // timeout (4 s after the last bytes), long before the keep-alive timeout (60 s).
    let mut idle = TcpStream::connect(("127.0.0.1", port)).unwrap();
    idle.write_all(HTTP2_PREFACE).unwrap();
    let took = closed_after(&mut idle, Duration::from_secs(30));
    assert!(
        took >= Duration::from_millis(3500) && took < Duration::from_secs(15),
        "{took:?}"
    );
    drop(coordinator);
}

async fn health_check(client: &mut HealthClient<tonic::transport::Channel>) -> bool {
    client
        .check(HealthCheckRequest {
            service: String::new(),
        })
        .await
        .is_ok()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_beyond_the_bound_wait_while_the_open_ones_are_served() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = idle_coordinator(
        dir.path(),
        &[
            "--max-connections",
            "2",
            "--handshake-timeout",
            "60",
            "--idle-timeout",
            "120",
        ],
    );
    let url = format!("http://127.0.0.1:{port}");
    let mut first = HealthClient::new(
        tonic::transport::Channel::from_shared(url.clone())
            .unwrap()
            .connect()
            .await
            .unwrap(),
    );
    assert!(health_check(&mut first).await);
    // The second connection reaches the bound; it sends nothing.
    let holder = TcpStream::connect(("127.0.0.1", port)).unwrap();
    coordinator.wait_for(&["connection limit reached"], 1, Duration::from_secs(10));
    // A third client waits in the listen queue...
    let mut third = HealthClient::new(
        tonic::transport::Channel::from_shared(url.clone())
            .unwrap()
            .connect_lazy(),
    );
    let waited = tokio::time::timeout(Duration::from_secs(2), health_check(&mut third)).await;
    assert!(waited.is_err(), "the third connection was served at once");
    // ...while the first one is still served.
    assert!(health_check(&mut first).await);
    // When a connection closes, the waiting one is served.
    drop(holder);
    let served = tokio::time::timeout(Duration::from_secs(20), health_check(&mut third)).await;
    assert_eq!(served, Ok(true), "the waiting connection is served");
    drop(coordinator);
}

/// User plus system CPU time of process `pid`, in clock ticks (`/proc/PID/stat` fields 14, 15).
fn cpu_ticks(pid: i32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap()
        .split_whitespace()
        .collect();
    // After the command name: field 3 is fields[0], so utime (14) and stime (15) are 11 and 12.
    fields[11].parse::<u64>().unwrap() + fields[12].parse::<u64>().unwrap()
}

#[allow(unsafe_code)] // one libc call, SAFETY note inside
fn ticks_per_second() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let ticks = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if ticks > 0 {
        ticks as u64
    } else {
        100
    }
}

#[test]
fn exhausted_file_descriptors_neither_spin_nor_stay_silent() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = idle_coordinator(dir.path(), &[]);
    let pid = coordinator.pid();
    // Leave the coordinator a handful of free descriptors, then open more connections than that.
    let open = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .count();
    let limit = (open + 4).to_string();
    let status = std::process::Command::new("prlimit")
        .args([
            "--pid",
            &pid.to_string(),
            &format!("--nofile={limit}:{limit}"),
        ])
        .status()
        .expect("prlimit (util-linux) runs");
    assert!(status.success(), "prlimit --pid {pid} --nofile={limit}");
    let connections: Vec<TcpStream> = (0..20)
        .map(|_| TcpStream::connect(("127.0.0.1", port)).unwrap())
        .collect();
    // The accept loop meets EMFILE within moments; measure from then.
    std::thread::sleep(Duration::from_millis(500));
    let before = cpu_ticks(pid);
    let started = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    let seconds = (cpu_ticks(pid) - before) as f64 / ticks_per_second() as f64;
    let share = seconds / started.elapsed().as_secs_f64();
    assert!(
        share < 0.15,
        "the coordinator used {:.0} % of a core while accepts failed",
        share * 100.0
    );
    coordinator.wait_for(
        &["accepting a connection failed"],
        1,
        Duration::from_secs(10),
    );
    // At most one line per 5 s (the first at once): 1, or 2 if the interval ended meanwhile.
    let lines = coordinator.count(&["accepting a connection failed"]);
    assert!((1..=2).contains(&lines), "{lines} lines");
    drop(connections);
    drop(coordinator);
}
