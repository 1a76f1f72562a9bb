"""`cursus-worker`: serves a Python domain to a Cursus coordinator.

    cursus-worker --coordinator http://HOST:50051 --token-file token.txt my_module:MyDomain

`module:Class` names a `cursus.Domain` subclass; the module is imported with the current directory
on the path (like `python -m`). Exit codes: 0 the run finished, 2 bad usage or configuration,
3 no coordinator answered for --give-up-after seconds, 4 refused for good, 5 drained (SIGTERM).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import time

from .config import DEFAULT_MAX_MESSAGE_BYTES
from .exits import CONFIGURATION, WorkerExit
from .worker import serve

EPILOG = """\
exit codes:
  0  the coordinator said the run is finished
  2  bad usage or configuration (a flag out of range, no token, an unusable --tls-ca file,
     a module:Class that does not import)
  3  no coordinator answered for --give-up-after seconds (the clock restarts at every answer)
  4  refused for good: wrong token, other protocol version, the run's domain at another version,
     a TLS handshake that cannot succeed
  5  drained: stopped by SIGTERM/SIGINT before the run was finished (the running evaluation
     finished within --drain-grace or was handed back, then the worker left)
"""


def load_domain(spec: str):
    """An instance of the `cursus.Domain` subclass that `module:Class` names; WorkerExit(2) saying
    what is wrong otherwise."""
    from .domain import Domain

    module_name, _, class_name = spec.partition(":")
    if not module_name or not class_name:
        raise WorkerExit(CONFIGURATION, f"`{spec}` must be module:Class, e.g. frozenlake_domain:FrozenLake")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # noqa: BLE001 - any import failure is the user's to fix
        raise WorkerExit(
            CONFIGURATION, f"cannot import module `{module_name}` (from `{spec}`): {type(error).__name__}: {error}"
        ) from None
    cls = module
    for part in class_name.split("."):
        cls = getattr(cls, part, None)
        if cls is None:
            raise WorkerExit(CONFIGURATION, f"module `{module_name}` ({module.__file__}) has no `{class_name}`")
    if not isinstance(cls, type) or not issubclass(cls, Domain):
        raise WorkerExit(CONFIGURATION, f"`{spec}` is not a subclass of cursus.Domain")
    try:
        return cls()
    except Exception as error:  # noqa: BLE001
        raise WorkerExit(CONFIGURATION, f"`{spec}()` failed: {type(error).__name__}: {error}") from None


class UtcFormatter(logging.Formatter):
    converter = time.gmtime

    def formatTime(self, record, datefmt=None):  # logging's name for the hook
        return time.strftime("%Y-%m-%dT%H:%M:%S", self.converter(record.created)) + f".{int(record.msecs):03d}Z"


def parser() -> argparse.ArgumentParser:
    arguments = argparse.ArgumentParser(
        prog="cursus-worker",
        description="Serve a Python domain (a cursus.Domain subclass) to a Cursus coordinator.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    arguments.add_argument("domain", metavar="module:Class", help="the cursus.Domain subclass to serve")
    arguments.add_argument("--coordinator", required=True, help="the coordinator's URL, e.g. http://127.0.0.1:50051")
    arguments.add_argument("--token-file", help="file holding the shared token [default: $CURSUS_TOKEN]")
    arguments.add_argument("--tls-ca", help="PEM CA certificate to trust (https:// URL)")
    arguments.add_argument(
        "--tls-domain", help="name to expect in the coordinator's certificate [default: the URL's host]"
    )
    arguments.add_argument("--name", help="name shown in the coordinator's logs [default: <host name>-<pid>]")
    arguments.add_argument(
        "--drain-grace",
        type=float,
        default=30.0,
        help="seconds a draining worker may finish its evaluation, 0 to 86400 [default: 30]",
    )
    arguments.add_argument(
        "--give-up-after",
        type=float,
        default=300.0,
        help="seconds without an answer before exit 3, 0.1 to 604800 [default: 300]",
    )
    arguments.add_argument(
        "--max-message-bytes",
        type=int,
        default=DEFAULT_MAX_MESSAGE_BYTES,
        help="largest gRPC message, either direction, 2 MiB to 1 GiB [default: 1073741824, the most a coordinator allows]",
    )
    arguments.add_argument(
        "--slots",
        type=int,
        default=1,
        help="evaluations run at once, each in its own worker process (named NAME-1 … NAME-N), 1 to 64 [default: 1]",
    )
    arguments.add_argument("--verbose", "-v", action="store_true", help="DEBUG lines")
    return arguments


MAX_SLOTS = 64


def slot_command(args: argparse.Namespace, name: str) -> list[str]:
    """The command line of one slot's worker: these flags, one slot, its own name."""
    command = [sys.executable, "-m", "cursus.cli", args.domain, "--coordinator", args.coordinator, "--name", name]
    for flag, value in (
        ("--token-file", args.token_file),
        ("--tls-ca", args.tls_ca),
        ("--tls-domain", args.tls_domain),
    ):
        if value is not None:
            command += [flag, value]
    command += ["--drain-grace", repr(args.drain_grace), "--give-up-after", repr(args.give_up_after)]
    command += ["--max-message-bytes", str(args.max_message_bytes)]
    return command + (["--verbose"] if args.verbose else [])


def run_slots(args: argparse.Namespace) -> int:
    """`--slots N`: N one-slot workers in child processes, each a worker of its own to the
    coordinator; SIGTERM and SIGINT are passed on to them (each drains as one worker does). The
    exit code is 0 if every one exited 0, else the first other code in slot order."""
    import signal
    import socket
    import subprocess

    base = args.name or f"{socket.gethostname()}-{os.getpid()}"
    children = [subprocess.Popen(slot_command(args, f"{base}-{slot}")) for slot in range(1, args.slots + 1)]

    def forward(signum, _frame):
        for child in children:
            if child.poll() is None:
                child.send_signal(signum)

    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    codes = [child.wait() for child in children]
    return next((code for code in codes if code != 0), 0)


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(UtcFormatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, handlers=[handler])
    if not 1 <= args.slots <= MAX_SLOTS:
        print(f"error: --slots {args.slots} is out of range: expected 1 to {MAX_SLOTS}", file=sys.stderr)
        sys.exit(CONFIGURATION)
    try:
        domain = load_domain(args.domain)
    except WorkerExit as exit_:
        print(f"error: {exit_.message}", file=sys.stderr)
        sys.exit(exit_.code)
    if args.slots > 1:
        # The domain imported once here, so that a module:Class that does not load fails at once.
        sys.exit(run_slots(args))
    code = serve(
        domain,
        args.coordinator,
        token_file=args.token_file,
        tls_ca=args.tls_ca,
        tls_domain=args.tls_domain,
        name=args.name,
        drain_grace=args.drain_grace,
        give_up_after=args.give_up_after,
        max_message_bytes=args.max_message_bytes,
    )
    sys.stdout.flush()
    sys.stderr.flush()
    # An evaluation handed back may still run on its thread: exit without waiting for it.
    os._exit(code)


if __name__ == "__main__":
    main()
