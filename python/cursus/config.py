"""A worker's settings: one validated `WorkerConfig` from the CLI's flags or `serve`'s arguments,
with the Rust worker's defaults and ranges; an error names the flag (exit 2)."""

from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import socket

from .exits import CONFIGURATION, WorkerExit

NAME = re.compile(r"^[A-Za-z0-9_.:@+-]{1,128}$")
# The largest gRPC message, either direction, by default: 1 GiB, the most a coordinator's
# --max-message-bytes allows, so that raising the coordinator's flag is enough (the task file
# travels in one message). gRPC checks each message as it arrives; nothing this large is reserved.
DEFAULT_MAX_MESSAGE_BYTES = 1 << 30


@dataclasses.dataclass
class WorkerConfig:
    """A worker's settings (the CLI's flags; `serve`'s keyword arguments)."""

    coordinator: str
    token: str
    tls_ca: str | None = None
    tls_domain: str | None = None
    name: str | None = None
    drain_grace: float = 30.0
    give_up_after: float = 300.0
    max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES
    poll_wait_ms: int = 1000
    policy_cache_bytes: int = 256 << 20


def default_worker_name() -> str:
    """`<host name>-<pid>`, as the Rust worker names itself."""
    return f"{socket.gethostname() or 'worker'}-{os.getpid()}"


def check_config(
    *,
    coordinator: str | None,
    token: str | None,
    token_file: str | None,
    tls_ca: str | None,
    tls_domain: str | None,
    name: str | None,
    drain_grace: float,
    give_up_after: float,
    max_message_bytes: int,
) -> WorkerConfig:
    """The validated settings; WorkerExit(2) naming the flag otherwise (the Rust worker's ranges)."""

    def invalid(field: str, reason: str) -> WorkerExit:
        return WorkerExit(CONFIGURATION, f"{field}: {reason}")

    if not coordinator:
        raise invalid("coordinator", "the coordinator's URL is required, e.g. http://127.0.0.1:50051")
    if not coordinator.startswith(("http://", "https://")):
        raise invalid("coordinator", f"`{coordinator}` must start with http:// or https://")
    if token is None and token_file is not None:
        try:
            token = pathlib.Path(token_file).read_text().strip()
        except OSError as error:
            raise WorkerExit(CONFIGURATION, f"cannot read token file {token_file}: {error.strerror}") from None
    if token is None:
        token = os.environ.get("CURSUS_TOKEN")
    if token is None:
        raise invalid("token", "no token: give --token-file FILE or set CURSUS_TOKEN")
    if not token or not all(33 <= ord(c) <= 126 for c in token):
        raise invalid("token", "must be printable ASCII without white space")
    if name is not None and not NAME.match(name):
        raise invalid("name", f"{name!r} must be 1 to 128 characters from A-Z a-z 0-9 - _ . : @ +")
    for field, value, low, high in (
        ("drain-grace", drain_grace, 0.0, 86_400.0),
        ("give-up-after", give_up_after, 0.1, 604_800.0),
    ):
        if not isinstance(value, (int, float)) or not low <= value <= high:
            raise invalid(field, f"{value} must be between {low:g} and {high:g} seconds")
    if not 2 << 20 <= max_message_bytes <= 1 << 30:
        raise invalid(
            "max-message-bytes", f"{max_message_bytes} must be between 2 MiB (2097152) and 1 GiB (1073741824)"
        )
    return WorkerConfig(
        coordinator=coordinator,
        token=token,
        tls_ca=tls_ca,
        tls_domain=tls_domain,
        name=name or default_worker_name(),
        drain_grace=float(drain_grace),
        give_up_after=float(give_up_after),
        max_message_bytes=max_message_bytes,
    )
