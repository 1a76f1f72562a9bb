//! A worker played by the test itself over the generated gRPC client: for tests of what the
//! coordinator does with what a worker sends (hostile, broken, or of a domain Cursus does not
//! evaluate itself). Each call is sent with the shared token.

use cursus_proto::v1::{self, coordinator_client::CoordinatorClient, result_chunk::Part};
use tonic::transport::Channel;
use tonic::{Request, Status};

use super::TOKEN;

/// `message` with the shared token as `authorization: Bearer` metadata.
pub fn authed<T>(message: T) -> Request<T> {
    let mut request = Request::new(message);
    request
        .metadata_mut()
        .insert("authorization", format!("Bearer {TOKEN}").parse().unwrap());
    request
}

/// A client of the coordinator listening on `port` (plain text, loopback).
pub async fn client(port: u16) -> CoordinatorClient<Channel> {
    let channel = Channel::from_shared(format!("http://127.0.0.1:{port}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    CoordinatorClient::new(channel)
}

/// `domains`, as (name, version) pairs, in the form a registration lists them.
pub fn served(domains: &[(&str, u32)]) -> Vec<v1::ServedDomain> {
    domains
        .iter()
        .map(|&(name, version)| v1::ServedDomain {
            name: name.to_string(),
            version,
        })
        .collect()
}

/// A client of the coordinator on `port` registered as a worker named `name` (one slot) serving
/// `domains`, and its worker id.
pub async fn registered(
    port: u16,
    name: &str,
    domains: &[(&str, u32)],
) -> Result<(CoordinatorClient<Channel>, String), Status> {
    let mut client = client(port).await;
    let worker_id = register(&mut client, name, domains).await?;
    Ok((client, worker_id))
}

/// One `Register` call as a worker named `name` (one slot) serving `domains`; returns its worker
/// id.
pub async fn register(
    client: &mut CoordinatorClient<Channel>,
    name: &str,
    domains: &[(&str, u32)],
) -> Result<String, Status> {
    let reply = client
        .register(authed(v1::RegisterRequest {
            protocol_version: cursus_proto::PROTOCOL_VERSION,
            worker_name: name.to_string(),
            slots: 1,
            domains: served(domains),
        }))
        .await?;
    Ok(reply.into_inner().worker_id)
}

/// One `SubmitResult` call: `header`, then `policy` (if not empty) as one chunk.
pub async fn submit(
    client: &mut CoordinatorClient<Channel>,
    header: v1::ResultHeader,
    policy: Vec<u8>,
) -> Result<v1::SubmitResultReply, Status> {
    let mut chunks = vec![v1::ResultChunk {
        part: Some(Part::Header(header)),
    }];
    if !policy.is_empty() {
        chunks.push(v1::ResultChunk {
            part: Some(Part::PolicyData(policy)),
        });
    }
    Ok(client
        .submit_result(authed(tokio_stream::iter(chunks)))
        .await?
        .into_inner())
}

/// One `PollWork` call as the worker `worker_id`, waiting for a job at most `wait_ms`.
pub async fn poll(
    client: &mut CoordinatorClient<Channel>,
    worker_id: &str,
    wait_ms: u32,
) -> Result<v1::PollWorkReply, Status> {
    let reply = client
        .poll_work(authed(v1::PollWorkRequest {
            worker_id: worker_id.to_string(),
            wait_ms,
        }))
        .await?;
    Ok(reply.into_inner())
}
