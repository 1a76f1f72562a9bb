//! A worker played by the test itself over the generated gRPC client: for tests of what the
//! coordinator does with what a worker sends (hostile, broken, or of a domain Cursus does not
//! evaluate itself).

use cursus_proto::v1::coordinator_client::CoordinatorClient;
use tonic::transport::Channel;
use tonic::Request;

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
