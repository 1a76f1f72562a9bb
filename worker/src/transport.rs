//! What the worker asks of a coordinator: one method per call of the `cursus.v1.Coordinator`
//! service (proto/cursus/v1/cursus.proto), request in, reply or gRPC status out. The gRPC
//! [`CoordinatorClient`] implements it, and the rest of the worker (registration, slots, fetch,
//! submit, heartbeat, leave) is written against this trait only, so that the worker's unit tests
//! can drive the real worker logic, evaluations included, with a coordinator held in the test
//! process instead of one behind a socket.

use std::future::Future;

use cursus_proto::v1;
use tokio_stream::Stream;
use tonic::Status;

use crate::connection::CoordinatorClient;

/// The coordinator's calls, as the worker makes them.
pub trait Transport: Send + Sync + 'static {
    /// The chunks of a fetched policy, in order.
    type PolicyChunks: Stream<Item = Result<v1::PolicyChunk, Status>> + Send + Unpin;

    /// `Register`: join the coordinator.
    fn register(
        &self,
        request: v1::RegisterRequest,
    ) -> impl Future<Output = Result<v1::RegisterReply, Status>> + Send;

    /// `Heartbeat`: say which jobs run now.
    fn heartbeat(
        &self,
        request: v1::HeartbeatRequest,
    ) -> impl Future<Output = Result<v1::HeartbeatReply, Status>> + Send;

    /// `PollWork`: ask for a job, waiting up to `wait_ms` for one; with `ahead`, for a job to
    /// hold ahead of the worker's busy slots (design.md §10: the [`AHEAD_METADATA`] metadata).
    ///
    /// [`AHEAD_METADATA`]: cursus_proto::AHEAD_METADATA
    fn poll_work(
        &self,
        request: v1::PollWorkRequest,
        ahead: bool,
    ) -> impl Future<Output = Result<v1::PollWorkReply, Status>> + Send;

    /// `FetchTaskSet`: a task set's file content by digest.
    fn fetch_task_set(
        &self,
        request: v1::FetchTaskSetRequest,
    ) -> impl Future<Output = Result<v1::TaskSetContent, Status>> + Send;

    /// `FetchPolicy`: a policy's bytes by digest, in chunks.
    fn fetch_policy(
        &self,
        request: v1::FetchPolicyRequest,
    ) -> impl Future<Output = Result<Self::PolicyChunks, Status>> + Send;

    /// `SubmitResult`: a result header, then the child policy's chunks; with `ahead`, the next
    /// job the header asks for (`want_next`) is to be held ahead of the worker's busy slots.
    fn submit_result(
        &self,
        chunks: Vec<v1::ResultChunk>,
        ahead: bool,
    ) -> impl Future<Output = Result<v1::SubmitResultReply, Status>> + Send;

    /// `HandBack`: give back a job this worker cannot run.
    fn hand_back(
        &self,
        request: v1::HandBackRequest,
    ) -> impl Future<Output = Result<v1::HandBackReply, Status>> + Send;

    /// `Leave`: the worker goes, handing back the jobs it did not finish.
    fn leave(
        &self,
        request: v1::LeaveRequest,
    ) -> impl Future<Output = Result<v1::LeaveReply, Status>> + Send;
}

/// The real coordinator, over gRPC. Each call runs on a clone of the client (clones share the
/// channel), through the generated client's own method of the same name (called by its path:
/// `client.register(…)` would resolve to this trait's method).
impl Transport for CoordinatorClient {
    type PolicyChunks = tonic::Streaming<v1::PolicyChunk>;

    async fn register(&self, request: v1::RegisterRequest) -> Result<v1::RegisterReply, Status> {
        let reply = CoordinatorClient::register(&mut self.clone(), request).await?;
        Ok(reply.into_inner())
    }

    async fn heartbeat(&self, request: v1::HeartbeatRequest) -> Result<v1::HeartbeatReply, Status> {
        let reply = CoordinatorClient::heartbeat(&mut self.clone(), request).await?;
        Ok(reply.into_inner())
    }

    async fn poll_work(
        &self,
        request: v1::PollWorkRequest,
        ahead: bool,
    ) -> Result<v1::PollWorkReply, Status> {
        let reply = CoordinatorClient::poll_work(&mut self.clone(), asking(request, ahead)).await?;
        Ok(reply.into_inner())
    }

    async fn fetch_task_set(
        &self,
        request: v1::FetchTaskSetRequest,
    ) -> Result<v1::TaskSetContent, Status> {
        let reply = CoordinatorClient::fetch_task_set(&mut self.clone(), request).await?;
        Ok(reply.into_inner())
    }

    async fn fetch_policy(
        &self,
        request: v1::FetchPolicyRequest,
    ) -> Result<Self::PolicyChunks, Status> {
        let reply = CoordinatorClient::fetch_policy(&mut self.clone(), request).await?;
        Ok(reply.into_inner())
    }

    async fn submit_result(
        &self,
        chunks: Vec<v1::ResultChunk>,
        ahead: bool,
    ) -> Result<v1::SubmitResultReply, Status> {
        let chunks = asking(tokio_stream::iter(chunks), ahead);
        let reply = CoordinatorClient::submit_result(&mut self.clone(), chunks).await?;
        Ok(reply.into_inner())
    }

    async fn hand_back(&self, request: v1::HandBackRequest) -> Result<v1::HandBackReply, Status> {
        let reply = CoordinatorClient::hand_back(&mut self.clone(), request).await?;
        Ok(reply.into_inner())
    }

    async fn leave(&self, request: v1::LeaveRequest) -> Result<v1::LeaveReply, Status> {
        let reply = CoordinatorClient::leave(&mut self.clone(), request).await?;
        Ok(reply.into_inner())
    }
}

/// A request carrying, with `ahead`, the metadata that asks for a job held ahead.
fn asking<T>(message: T, ahead: bool) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    if ahead {
        request.metadata_mut().insert(
            cursus_proto::AHEAD_METADATA,
            tonic::metadata::MetadataValue::from_static(cursus_proto::AHEAD_VALUE),
        );
    }
    request
}
