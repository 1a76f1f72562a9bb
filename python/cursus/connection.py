"""The channel to the coordinator: plain (http://) or TLS (https:// with --tls-ca), message limits,
HTTP/2 keep-alive and fast reconnects, and the token that every call carries as metadata.

The client stub is made from the service's descriptor in the generated `cursus_pb2` (its methods,
message types and streaming kinds), so the proto file is the only list of calls.

Results (SubmitResult, client-streaming) go out by `ClientStream`, on the calling thread: grpcio's
blocking stub starts a thread per client-streaming call to read its request iterator and hands
every message between the two threads (about 1.5 ms a call on a loaded 2-core machine), and an
asyncio channel wakes its event loop through a poller thread once per operation (send the
metadata, each message, the close; receive the metadata, the reply): 0.5-0.9 ms more per result.
`ClientStream` starts the call's operations in batches on a completion queue of its own (the
metadata with the first message; the reply's metadata, message and status; then each further
message, the last with the close: three batches for a result with a small policy) and waits for
them on the calling thread, as grpcio's blocking unary calls do; it uses
grpcio's Cython layer (`grpc._cython.cygrpc`, stable for years but not a public API), so where
that layer is not as expected it falls back to the blocking stub."""

from __future__ import annotations

import itertools
import logging
import pathlib
import time
import urllib.parse
from collections.abc import Iterator

import grpc
from google.protobuf import message_factory

from ._proto import cursus_pb2 as pb
from .exits import CONFIGURATION, WorkerExit

SERVICE = pb.DESCRIPTOR.services_by_name["Coordinator"]

log = logging.getLogger("cursus.connection")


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


def open_channel(url: str, tls_ca: str | None, tls_domain: str | None, max_message_bytes: int):
    """A lazily connecting (blocking) channel to the coordinator at `url`."""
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
        return grpc.insecure_channel(target, options=options)
    root = read_ca_file(tls_ca) if tls_ca is not None else None
    if tls_domain:
        options.append(("grpc.ssl_target_name_override", tls_domain))
    return grpc.secure_channel(target, grpc.ssl_channel_credentials(root_certificates=root), options=options)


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


#: grpcio's status codes by number (the numbers the Cython layer reports).
STATUS_CODES = {code.value[0]: code for code in grpc.StatusCode}


class CallFailed(grpc.RpcError):
    """A `ClientStream` call that did not end OK: `code()` and `details()` as grpcio's errors."""

    def __init__(self, code: grpc.StatusCode, details: str):
        super().__init__(f"{code.name}: {details}")
        self._code, self._details = code, details

    def code(self) -> grpc.StatusCode:
        return self._code

    def details(self) -> str:
        return self._details


def _cython_layer(channel):
    """grpcio's Cython module and `channel`'s Cython channel, or None if they are not as expected."""
    try:
        from grpc._cython import cygrpc
    except ImportError:
        return None
    inner = getattr(channel, "_channel", None)
    needed = (
        "SendInitialMetadataOperation",
        "SendMessageOperation",
        "SendCloseFromClientOperation",
        "ReceiveInitialMetadataOperation",
        "ReceiveMessageOperation",
        "ReceiveStatusOnClientOperation",
        "PropagationConstants",
        "OperationType",
    )
    if inner is None or not hasattr(inner, "segregated_call") or not all(hasattr(cygrpc, name) for name in needed):
        return None
    return cygrpc, inner


class ClientStream:
    """A client-streaming call of the service on a blocking `channel`, made on the calling thread
    (module header): `stream(messages, metadata=..., timeout=...)` sends the serialized request
    messages of the iterator `messages` (bytes, taken one at a time, so a large policy's chunks
    are made as they are sent) and returns the reply, parsed; raises grpc.RpcError (code and
    details) when the call fails."""

    def __init__(self, channel, method: str):
        descriptor = SERVICE.methods_by_name[method]
        assert descriptor.client_streaming and not descriptor.server_streaming, method
        self.path = f"/{SERVICE.full_name}/{method}"
        self.method = self.path.encode()
        self.reply = message_factory.GetMessageClass(descriptor.output_type)
        self.layer = _cython_layer(channel)
        # A method registered with the channel once: its calls skip looking the path up.
        self.handle = None
        if self.layer is not None and hasattr(self.layer[1], "get_registered_call_handle"):
            self.handle = self.layer[1].get_registered_call_handle(self.method)
        # The fallback: grpcio's blocking stub, sending the bytes as they are.
        self.fallback = channel.stream_unary(
            self.path, request_serializer=None, response_deserializer=self.reply.FromString
        )
        if self.layer is None:
            log.debug("grpcio's Cython layer is not as expected: results use the blocking stub")

    def __call__(self, messages: Iterator[bytes], *, metadata, timeout: float):
        if self.layer is None:
            return self.fallback(messages, metadata=metadata, timeout=timeout)
        cygrpc, inner = self.layer
        first, following = next(messages), next(messages, None)
        try:
            call = inner.segregated_call(
                cygrpc.PropagationConstants.GRPC_PROPAGATE_DEFAULTS,
                self.method,
                None,
                time.time() + timeout,
                metadata,
                None,
                (
                    ((cygrpc.SendInitialMetadataOperation(metadata, 0), *_send(cygrpc, first, following)), None),
                    (
                        (
                            cygrpc.ReceiveInitialMetadataOperation(0),
                            cygrpc.ReceiveMessageOperation(0),
                            cygrpc.ReceiveStatusOnClientOperation(0),
                        ),
                        None,
                    ),
                ),
                None,
                self.handle,
            )
        except (TypeError, AttributeError) as error:
            # Another grpcio's Cython layer: the blocking stub from now on.
            log.debug("grpcio's Cython layer is not as expected (%s): results use the blocking stub", error)
            self.layer = None
            rest = (first,) if following is None else (first, following)
            return self.fallback(itertools.chain(rest, messages), metadata=metadata, timeout=timeout)
        return self._finish(cygrpc, call, following, messages)

    def _finish(self, cygrpc, call, following: bytes | None, messages: Iterator[bytes]):
        """Sends `following` and the rest of `messages`, each once the one before is sent (the last
        with the close), and waits for every batch: the call's completion queue is freed with its
        last batch, so no wait may follow it."""
        send_message = cygrpc.OperationType.send_message
        receive_message = cygrpc.OperationType.receive_message
        receive_status = cygrpc.OperationType.receive_status_on_client
        pending, reply, status = 2, None, None
        while pending:
            event = call.next_event()
            pending -= 1
            for operation in event.batch_operations:
                kind = operation.type()
                if kind == send_message:
                    if following is None or not event.success:
                        continue  # all sent, or the call ended (its status says why)
                    try:
                        current, following = following, next(messages, None)
                        started = call.operate(_send(cygrpc, current, following), None)
                    except Exception:
                        # No message to send: cancel the call, wait for its batches, say why.
                        call.cancel(cygrpc.StatusCode.cancelled, "the request messages failed")
                        for _ in range(pending):
                            call.next_event()
                        raise
                    pending += int(bool(started))
                elif kind == receive_message:
                    reply = operation.message()
                elif kind == receive_status:
                    status = (operation.code(), operation.details())
        if status is None:
            raise CallFailed(grpc.StatusCode.UNKNOWN, "the call ended without a status")
        code = STATUS_CODES.get(int(status[0]), grpc.StatusCode.UNKNOWN)
        if code != grpc.StatusCode.OK:
            raise CallFailed(code, status[1] or "")
        if reply is None:
            raise CallFailed(grpc.StatusCode.INTERNAL, "the call ended OK without a reply")
        return self.reply.FromString(reply)


def _send(cygrpc, message: bytes, following: bytes | None) -> tuple:
    """The operations that send `message`, and the close if no message follows it."""
    if following is None:
        return (cygrpc.SendMessageOperation(message, 0), cygrpc.SendCloseFromClientOperation(0))
    return (cygrpc.SendMessageOperation(message, 0),)
