"""The channel to the coordinator: plain (http://) or TLS (https:// with --tls-ca), message limits,
HTTP/2 keep-alive and fast reconnects, and the token that every call carries as metadata.

The worker makes results over an asyncio channel (`grpc.aio`) and every other call over a
blocking one: a blocking client-streaming call (SubmitResult) starts a thread per call to read
its request iterator, about 1.5 ms a call on a loaded 2-core machine, the asyncio one ~0.5 ms.

The client stub is made from the service's descriptor in the generated `cursus_pb2` (its methods,
message types and streaming kinds), so the proto file is the only list of calls."""

from __future__ import annotations

import pathlib
import urllib.parse

import grpc
from google.protobuf import message_factory

from ._proto import cursus_pb2 as pb
from .exits import CONFIGURATION, WorkerExit

SERVICE = pb.DESCRIPTOR.services_by_name["Coordinator"]


def target_of(url: str) -> tuple[bool, str]:
    """(uses TLS, host:port) of a coordinator URL; a WorkerExit(2) if it is not one."""
    parsed = urllib.parse.urlparse(url)
    if parsed.scheme not in ("http", "https") or not parsed.hostname or parsed.port is None:
        raise WorkerExit(
            CONFIGURATION,
            f"coordinator: `{url}` must be http://HOST:PORT or https://HOST:PORT, e.g. http://127.0.0.1:50051",
        )
    host = f"[{parsed.hostname}]" if ":" in parsed.hostname else parsed.hostname
    return parsed.scheme == "https", f"{host}:{parsed.port}"


def read_ca_file(path: str) -> bytes:
    """The PEM CA file's bytes, checked to hold a certificate (else WorkerExit(2) naming the file)."""
    try:
        pem = pathlib.Path(path).read_bytes()
    except OSError as error:
        raise WorkerExit(CONFIGURATION, f"cannot read TLS file {path}: {error.strerror}") from None
    if b"-----BEGIN CERTIFICATE-----" not in pem:
        raise WorkerExit(CONFIGURATION, f"TLS CA file {path}: holds no PEM certificate (-----BEGIN CERTIFICATE-----)")
    return pem


def open_channel(url: str, tls_ca: str | None, tls_domain: str | None, max_message_bytes: int, kind=grpc):
    """A lazily connecting channel to the coordinator at `url`: blocking (`kind` grpc) or asyncio
    (`kind` grpc.aio, created inside the event loop that will use it)."""
    secure, target = target_of(url)
    options = [
        ("grpc.max_send_message_length", max_message_bytes),
        ("grpc.max_receive_message_length", max_message_bytes),
        ("grpc.keepalive_time_ms", 10_000),
        ("grpc.keepalive_timeout_ms", 10_000),
        ("grpc.keepalive_permit_without_calls", 1),
        ("grpc.http2.max_pings_without_data", 0),
        ("grpc.initial_reconnect_backoff_ms", 50),
        ("grpc.min_reconnect_backoff_ms", 50),
        ("grpc.max_reconnect_backoff_ms", 1000),
        ("grpc.enable_retries", 0),
    ]
    if tls_ca is not None and not secure:
        raise WorkerExit(CONFIGURATION, f"--tls-ca is given but `{url}` is http://: use https://")
    if not secure:
        return kind.insecure_channel(target, options=options)
    root = read_ca_file(tls_ca) if tls_ca is not None else None
    if tls_domain:
        options.append(("grpc.ssl_target_name_override", tls_domain))
    return kind.secure_channel(target, grpc.ssl_channel_credentials(root_certificates=root), options=options)


def token_metadata(token: str) -> tuple[tuple[str, str], ...]:
    """The `authorization: Bearer <token>` metadata of every call."""
    return (("authorization", f"Bearer {token}"),)


class CoordinatorStub:
    """The coordinator's calls on `channel` (blocking or asyncio), one attribute per method of
    `cursus.v1.Coordinator`: `stub.Register(request, metadata=..., timeout=...)` and so on."""

    def __init__(self, channel):
        for method in SERVICE.methods:
            call = _call_kind(channel, method.client_streaming, method.server_streaming)
            request = message_factory.GetMessageClass(method.input_type)
            reply = message_factory.GetMessageClass(method.output_type)
            setattr(
                self,
                method.name,
                call(
                    f"/{SERVICE.full_name}/{method.name}",
                    request_serializer=request.SerializeToString,
                    response_deserializer=reply.FromString,
                ),
            )


def _call_kind(channel, client_streaming: bool, server_streaming: bool):
    """The channel's constructor for a call that streams requests and/or replies as given."""
    if client_streaming:
        return channel.stream_stream if server_streaming else channel.stream_unary
    return channel.unary_stream if server_streaming else channel.unary_unary
