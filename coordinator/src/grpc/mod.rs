//! Distributed evaluation over gRPC (design.md §6, §10): workers pull node evaluations from the
//! coordinator. A thin adapter over the driver's [`Evaluator`](crate::evaluator::Evaluator):
//! - [`cluster`]: workers, job queue, heartbeats, reassignment — pure state, unit-tested.
//! - [`attempts`]: failed attempts at a node and the error of its last (design.md §6.1).
//! - [`held_policies`]: which policies the coordinator believes a worker holds.
//! - [`evaluator`]: [`GrpcEvaluator`](evaluator::GrpcEvaluator), jobs through the cluster.
//! - [`service`]: the `cursus.v1.Coordinator` gRPC service over the cluster.
//! - [`status`]: service errors and their one mapping to gRPC status codes.
//! - [`auth`]: the shared-token interceptor.
//! - [`tls`]: server TLS from PEM files.
//! - [`config`]: server flags + file → validated [`ServerConfig`](config::ServerConfig).
//! - [`config_warnings`]: the WARN lines of a valid but exposed configuration (short token,
//!   plain text off loopback).
//! - [`incoming`]: the accept loop: connection bound, handshake and idle timeouts, EMFILE back-off.
//! - [`server`]: `serve(listener, config, shutdown)` and `run_coordinator`, the whole process.

pub mod attempts;
pub mod auth;
pub mod cluster;
pub mod config;
pub mod config_warnings;
pub mod evaluator;
pub mod held_policies;
pub mod incoming;
pub mod server;
pub mod service;
pub mod status;
pub mod tls;
