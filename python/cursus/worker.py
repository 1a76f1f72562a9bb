"""The worker's client loop: register, pull node evaluations, fetch what they need, evaluate them
with the user's domain, stream the results back; heartbeats on their own thread.

It keeps the Rust worker's contract (worker/src/lib.rs, README's exit-code table):
- exit 0 when the coordinator says the run is over (also at the first poll, from a coordinator
  whose run ended before this worker came), after a Leave so that the coordinator need not
  wait for it;
- NOT_FOUND on a call (the coordinator restarted, or declared this worker dead): register again;
- `coordinator_stopping` (the coordinator goes away before the run is over): keep reconnecting, keep
  a result it could not take and answer the same evaluation from it when a restarted coordinator
  asks again;
- exit 3 when no coordinator answered for `give_up_after` seconds (the clock restarts at every
  answer); exit 4 when refused for good (wrong token: UNAUTHENTICATED; another protocol or domain
  version: FAILED_PRECONDITION; a TLS handshake that cannot succeed);
- SIGTERM/SIGINT: the running evaluation has `drain_grace` seconds to finish (its result is sent),
  else its job is handed back; the worker leaves and exits 5.
Evaluations run on the calling (main) thread, so that one costs no thread hand-off; a drain
watchdog thread, started by the signal, enforces the grace period.
A job is a node evaluation (`Domain.evaluate`) or, from `cursus experiment --listen`, a test job
(protocol version 2): the `test` hook over the task file's target test tasks (`protocol.test_phase`),
answered with the score and curve and no policy, and not kept for a restarted coordinator.
An exception in the user's code is sent to the coordinator as the result's `error`: the traceback.
A job the coordinator says to abandon (it ran past `--evaluation-timeout` and went to another
worker; design.md §6.1) cannot be interrupted in the user's code: the heartbeat thread logs an
ERROR naming the job and starts this process again (`os.execv` of the same interpreter and
`sys.orig_argv`), which registers as a new worker. It does not leave first: its registration
stays until the coordinator's worker timeout, so a coordinator whose run ends meanwhile keeps
lingering for the restarted process and tells it the run is over (a leave would have ended the
linger at once once the other workers had left, and the restarted process would find no
coordinator).
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from typing import Any

import grpc

from . import envelope, tasks
from . import protocol as node_protocol
from ._proto import cursus_pb2 as pb
from .config import DEFAULT_MAX_MESSAGE_BYTES, WorkerConfig, check_config, default_worker_name
from .connection import ClientStream, CoordinatorStub, open_channel, token_metadata
from .exits import DRAINED, FINISHED, REFUSED, UNREACHABLE, WorkerExit
from .protocol import EVALUATE, TEST, ConvergenceSettings, Evaluation, Job, PolicyTest, Protocol

PROTOCOL_VERSION = 2
CHUNK_BYTES = 1 << 20
# Codes a coordinator sends when it refuses a registration for good.
REFUSALS = (
    grpc.StatusCode.UNAUTHENTICATED,
    grpc.StatusCode.FAILED_PRECONDITION,
    grpc.StatusCode.INVALID_ARGUMENT,
    grpc.StatusCode.PERMISSION_DENIED,
)
# Codes the client makes up when a call did not get through (not an answer).
TRANSPORT_FAILURES = (
    grpc.StatusCode.UNAVAILABLE,
    grpc.StatusCode.UNKNOWN,
    grpc.StatusCode.CANCELLED,
    grpc.StatusCode.DEADLINE_EXCEEDED,
)
# Signs, in a transport failure's details, of a TLS handshake that can never succeed.
TLS_FAILURES = ("CERTIFICATE_VERIFY_FAILED", "certificate verify failed", "Handshake failed", "WRONG_VERSION_NUMBER")
STOPPING_RETRY = 0.5

log = logging.getLogger("cursus.worker")


class RecentPolicies:
    """Recently used policies by their envelope's digest, held as payloads (decoded and checked
    once), bounded in payload bytes (least recently used out)."""

    def __init__(self, capacity_bytes: int):
        self.capacity = capacity_bytes
        self.size = 0
        self.entries: collections.OrderedDict[str, bytes] = collections.OrderedDict()

    def get(self, digest: str) -> bytes | None:
        data = self.entries.get(digest)
        if data is not None:
            self.entries.move_to_end(digest)
        return data

    def put(self, digest: str, data: bytes) -> None:
        if digest in self.entries:
            self.entries.move_to_end(digest)
            return
        self.entries[digest] = data
        self.size += len(data)
        while self.size > self.capacity and len(self.entries) > 1:
            _, dropped = self.entries.popitem(last=False)
            self.size -= len(dropped)


@dataclasses.dataclass
class Finished:
    """A finished evaluation: its numbers, the child policy's envelope and that envelope's digest
    (computed once), and the child's payload while the result is being delivered (not kept with a
    result kept for a restarted coordinator)."""

    evaluation: Evaluation
    child: bytes
    digest: str = ""
    payload: bytes | None = None

    def __post_init__(self):
        self.digest = self.digest or envelope.digest(self.child)


@dataclasses.dataclass
class AssignmentEnd:
    """How one assignment ended: the coordinator's reply may carry the next job."""

    next: Any = None
    run_finished: bool = False
    stopping: bool = False


class Worker:
    """One worker process's client (one evaluation at a time)."""

    def __init__(self, domain, config: WorkerConfig):
        self.domain = domain
        self.config = config
        self.name = config.name or default_worker_name()
        self.metadata = token_metadata(config.token)
        self.channel = open_channel(config.coordinator, config.tls_ca, config.tls_domain, config.max_message_bytes)
        self.stub = CoordinatorStub(self.channel)
        # Results go out on this thread (connection.py says why).
        self.submit_result = ClientStream(self.channel, "SubmitResult")
        self.shutdown = threading.Event()  # SIGTERM/SIGINT: drain
        self.stopped = threading.Event()  # the worker is ending: heartbeats stop
        self.lock = threading.RLock()
        self.worker_id: str | None = None
        self.heartbeat_interval = 0.2
        self.running: set[str] = set()
        self.last_answer = time.monotonic()
        self.policies = RecentPolicies(config.policy_cache_bytes)
        self.task_sets: dict[tuple, tasks.TaskSet] = {}
        self.kept: collections.OrderedDict[tuple, Finished] = collections.OrderedDict()
        # How the process starts again after an abandoned job (replaced by the unit tests).
        self.restart = restart_process

    # --- the give-up clock and failed calls -------------------------------------------------

    def answered(self) -> None:
        self.last_answer = time.monotonic()

    def failed(self, error: grpc.RpcError) -> None:
        """After a failed call: returns to try again later, or raises WorkerExit(3 or 4)."""
        details = error.details() or ""
        if error.code() in TRANSPORT_FAILURES and any(sign in details for sign in TLS_FAILURES):
            hint = ""
            if self.config.tls_ca is None and self.config.coordinator.startswith("https://"):
                hint = (
                    " (no --tls-ca given: the system's certificate roots do not trust the coordinator's certificate; "
                    "pass --tls-ca FILE, the PEM certificate of the CA that signed it)"
                )
            raise WorkerExit(
                REFUSED, f"cannot connect to {self.config.coordinator}: TLS handshake failed: {details}{hint}"
            )
        if error.code() not in TRANSPORT_FAILURES:
            self.answered()
            return
        self.check_give_up(details)

    def check_give_up(self, last_error: str) -> None:
        silence = time.monotonic() - self.last_answer
        if silence >= self.config.give_up_after:
            hint = ""
            if "Socket closed" in last_error and self.config.coordinator.startswith("http://"):
                hint = " (a coordinator serving TLS closes plain connections: use https:// with --tls-ca)"
            raise WorkerExit(
                UNREACHABLE,
                f"no coordinator answered at {self.config.coordinator} for {silence:.1f} s (--give-up-after): "
                f"giving up; last error: {last_error}{hint}",
            )

    def pause(self, seconds: float) -> None:
        """Sleeps `seconds`, or less if shutdown comes."""
        self.shutdown.wait(seconds)

    # --- registration and heartbeat ---------------------------------------------------------

    def register(self) -> bool:
        """Registers (with backoff); False if shutdown came first."""
        backoff, warned = 0.05, False
        request = pb.RegisterRequest(
            protocol_version=PROTOCOL_VERSION,
            worker_name=self.name,
            slots=1,
            domains=[pb.ServedDomain(name=self.domain.name, version=self.domain.version)],
        )
        while not self.shutdown.is_set():
            try:
                reply = self.stub.Register(request, metadata=self.metadata, timeout=10)
            except grpc.RpcError as error:
                if error.code() in REFUSALS:
                    raise WorkerExit(REFUSED, f"the coordinator refused this worker: {error.details()}") from None
                self.failed(error)
                if not warned:
                    log.warning("coordinator not reachable: retrying worker=%s error=%r", self.name, error.details())
                    warned = True
                self.pause(backoff)
                backoff = min(backoff * 2, 1.0)
                continue
            self.answered()
            if reply.protocol_version != PROTOCOL_VERSION:
                raise WorkerExit(
                    REFUSED,
                    f"protocol version mismatch: the coordinator speaks cursus.v{reply.protocol_version}, "
                    f"this worker speaks cursus.v{PROTOCOL_VERSION}",
                )
            with self.lock:
                self.worker_id = reply.worker_id
                self.heartbeat_interval = max(reply.heartbeat_interval_ms, 10) / 1000
            log.info(
                "registered with the coordinator worker=%s worker_id=%s domain=%s",
                self.name,
                reply.worker_id,
                self.domain.name,
            )
            self.warn_if_not_serving(reply)
            return True
        return False

    def warn_if_not_serving(self, reply) -> None:
        """One WARN when the run's domain (named in the reply by a coordinator that knows the field)
        is not this worker's: it is registered but gets no jobs (a misspelt `Domain.name`)."""
        if reply.HasField("run_domain") and reply.run_domain.name != self.domain.name:
            log.warning(
                "this worker does not serve the run's domain: it gets no jobs "
                "worker=%s domain=%s run_domain=%r run_version=%d",
                self.name,
                self.domain.name,
                reply.run_domain.name,
                reply.run_domain.version,
            )

    def invalidate(self, worker_id: str) -> None:
        """Forgets registration `worker_id` (the next call registers again)."""
        with self.lock:
            if self.worker_id == worker_id:
                self.worker_id = None

    def heartbeat_loop(self) -> None:
        """Every heartbeat interval, tells the coordinator which jobs run; on `known = false`,
        forgets the registration so that the main loop registers again; restarts the process
        when the coordinator says to abandon the running job."""
        while not self.stopped.wait(self.heartbeat_interval):
            with self.lock:
                worker_id, running = self.worker_id, sorted(self.running)
            if worker_id is None:
                continue
            try:
                reply = self.stub.Heartbeat(
                    pb.HeartbeatRequest(worker_id=worker_id, running_jobs=running), metadata=self.metadata, timeout=10
                )
            except grpc.RpcError:
                continue
            if not reply.coordinator_stopping:
                self.answered()
            if not reply.known:
                log.info("the coordinator does not know this worker: registering again worker=%s", self.name)
                self.invalidate(worker_id)
            abandoned = sorted(set(reply.abandon_jobs) & set(running))
            if abandoned:
                self.abandon(abandoned)

    def abandon(self, jobs: list[str]) -> None:
        """The coordinator took `jobs` (the running one) back past its evaluation deadline: the
        evaluation cannot be interrupted, so start this process again, without leaving (see the
        module header). While draining, the drain's grace period ends the process instead."""
        if self.shutdown.is_set():
            log.error("job abandoned while draining: the drain grace ends this worker job=%s", ",".join(jobs))
            return
        with self.lock:
            if not set(jobs) & self.running:
                return  # it ended meanwhile
            self.stopped.set()
            log.error(
                "job abandoned: it ran past the coordinator's evaluation deadline and went to another worker; "
                "the evaluation cannot be interrupted, so this worker process starts again job=%s worker=%s",
                ",".join(jobs),
                self.name,
            )
            for handler in logging.getLogger().handlers:
                handler.flush()
            sys.stdout.flush()
            sys.stderr.flush()
            self.restart()

    # --- the main loop ----------------------------------------------------------------------

    def run(self) -> int:
        """Runs until the run finishes (0) or shutdown (5); raises WorkerExit for 3 and 4."""
        if not self.register():
            return DRAINED
        threading.Thread(target=self.heartbeat_loop, name="cursus-heartbeat", daemon=True).start()
        pending = None
        backoff = 0.05
        while True:
            if self.shutdown.is_set():
                return self.leave([pending.job_id] if pending is not None else [])
            if pending is not None:
                assignment, pending = pending, None
                end = self.run_assignment(assignment)
                if end.run_finished:
                    return self.run_over()
                if end.stopping:
                    self.coordinator_stopping()
                pending = end.next
                continue
            with self.lock:
                worker_id = self.worker_id
            if worker_id is None:
                if not self.register():
                    return self.leave([])
                continue
            try:
                reply = self.stub.PollWork(
                    pb.PollWorkRequest(worker_id=worker_id, wait_ms=self.config.poll_wait_ms),
                    metadata=self.metadata,
                    timeout=self.config.poll_wait_ms / 1000 + 10,
                )
            except grpc.RpcError as error:
                if error.code() == grpc.StatusCode.NOT_FOUND:
                    self.answered()
                    self.invalidate(worker_id)
                    continue
                self.failed(error)
                if backoff == 0.05:
                    log.warning("poll failed: retrying worker=%s error=%r", self.name, error.details())
                self.pause(backoff)
                backoff = min(backoff * 2, 1.0)
                continue
            backoff = 0.05
            if reply.coordinator_stopping:
                self.coordinator_stopping()
                continue
            self.answered()
            if reply.run_finished:
                return self.run_over()
            if reply.HasField("assignment"):
                pending = reply.assignment

    def run_over(self) -> int:
        """The run is over (also when the first poll says so): leave, so that the coordinator's
        finish linger need not wait for this worker, and exit 0."""
        log.info("the coordinator says the run is finished: exiting worker=%s", self.name)
        self.send_leave([])
        return FINISHED

    def coordinator_stopping(self) -> None:
        log.info(
            "the coordinator is stopping before the run is over: reconnecting worker=%s kept_results=%d",
            self.name,
            len(self.kept),
        )
        self.check_give_up("the coordinator said it is stopping")
        self.pause(STOPPING_RETRY)

    def leave(self, handed_back: list[str]) -> int:
        """Tells the coordinator this worker leaves, handing back `handed_back`; exit code 5."""
        self.send_leave(handed_back)
        log.info("drained: left the coordinator worker=%s handed_back=%d", self.name, len(handed_back))
        return DRAINED

    def send_leave(self, handed_back: list[str]) -> None:
        """The Leave call, handing back `handed_back`; waits at most 2 s for the answer."""
        with self.lock:
            worker_id = self.worker_id
        if worker_id is None:
            return
        try:
            self.stub.Leave(
                pb.LeaveRequest(worker_id=worker_id, returned_jobs=handed_back), metadata=self.metadata, timeout=2
            )
        except grpc.RpcError as error:
            log.warning(
                "could not tell the coordinator that this worker leaves worker=%s error=%r", self.name, error.details()
            )

    # --- one assignment ---------------------------------------------------------------------

    def run_assignment(self, assignment) -> AssignmentEnd:
        worker_id, job_id = self.worker_id or "", assignment.job_id
        evaluation = assignment.evaluation
        key = (assignment.run_id, tuple(evaluation.curriculum), evaluation.seed, evaluation.parent_policy.digest)
        # A test job's result is not kept for a restarted coordinator (design.md §8): only evaluations.
        kept = self.kept.pop(key, None) if evaluation.kind == pb.JOB_KIND_EVALUATE else None
        if kept is not None:
            log.info("result kept from an earlier coordinator: sent without evaluating again job=%s", job_id)
            return self.deliver(worker_id, job_id, key, kept)
        with self.lock:
            self.running.add(job_id)  # held from now on: heartbeats list it while it is fetched
        try:
            try:
                job = self.prepare(worker_id, assignment)
            except grpc.RpcError as error:
                log.warning("cannot fetch what the job needs: handing it back job=%s error=%r", job_id, error.details())
                self.hand_back(worker_id, job_id, error.details() or str(error.code()))
                return AssignmentEnd()
            except (ValueError, envelope.EnvelopeError) as error:
                log.warning("malformed assignment job=%s error=%s", job_id, error)
                self.submit(
                    pb.ResultHeader(worker_id=worker_id, job_id=job_id, error=f"malformed assignment: {error}"), b""
                )
                return AssignmentEnd()
            label = "[" + ",".join(f'"{name}"' for name in job.curriculum) + "]"
            started = time.monotonic()
            outcome = self.evaluate(job) if job.kind == EVALUATE else self.run_test(job)
        finally:
            with self.lock:
                self.running.discard(job_id)
        if isinstance(outcome, PolicyTest):
            log.info(
                "test finished node=%s score=%s steps=%d seconds=%.3f",
                label,
                outcome.score,
                outcome.steps,
                time.monotonic() - started,
            )
            return self.deliver_test(worker_id, job_id, outcome)
        if isinstance(outcome, str):
            log.error("evaluation failed node=%s job=%s\n%s", label, job_id, outcome.rstrip())
            self.submit(pb.ResultHeader(worker_id=worker_id, job_id=job_id, error=outcome), b"")
            return AssignmentEnd()
        numbers = outcome.evaluation
        log.info(
            "evaluation finished node=%s score=%s steps=%d seconds=%.3f",
            label,
            numbers.score,
            numbers.source_steps + numbers.target_steps,
            time.monotonic() - started,
        )
        self.policies.put(outcome.digest, outcome.payload)
        return self.deliver(worker_id, job_id, key, outcome)

    def evaluate(self, job: Job) -> Finished | str:
        """Runs the user's evaluation (on this thread): a Finished, or the traceback of its failure."""
        try:
            self.domain.settings = job.settings
            self.domain.protocol = job.protocol
            evaluation = self.domain.evaluate(job)
            if not isinstance(evaluation, Evaluation):
                raise TypeError(f"evaluate must return a cursus.Evaluation, got {evaluation!r}")
            evaluation.check(job.appended_task, job.protocol.score_seeds)
            payload = self.domain.serialize(evaluation.child_policy)
            if not isinstance(payload, (bytes, bytearray)) or not payload:
                raise TypeError("serialize must return non-empty bytes (empty bytes mean 'no policy yet')")
            payload = bytes(payload)  # a copy only of a bytearray, which its maker could change
            return Finished(evaluation, envelope.encode(payload), payload=payload)
        except Exception:  # noqa: BLE001 - every failure of user code goes to the coordinator
            return traceback.format_exc()

    def run_test(self, job: Job) -> PolicyTest | str:
        """Runs the test phase of the job's policy with the user's `test` hook (on this thread): its
        result, or the traceback of its failure."""
        try:
            self.domain.settings = job.settings
            self.domain.protocol = job.protocol
            return node_protocol.test_phase(self.domain, job)
        except Exception:  # noqa: BLE001 - every failure of user code goes to the coordinator
            return traceback.format_exc()

    def deliver_test(self, worker_id: str, job_id: str, tested: PolicyTest) -> AssignmentEnd:
        """Sends a test job's result (no child policy), asking for the next job unless draining.
        Not kept if undelivered: the resumed experiment asks for the test again."""
        header = pb.ResultHeader(
            worker_id=worker_id,
            job_id=job_id,
            score=float(tested.score),
            target_steps=tested.steps,
            target_episodes=tested.episodes,
            test_curve=tested.curve,
        )
        if not self.shutdown.is_set():
            header.want_next = True
            header.next_wait_ms = self.config.poll_wait_ms
        reply = self.submit(header, b"")
        if reply is None:
            return AssignmentEnd()
        self.answered()
        return AssignmentEnd(
            next=reply.next_assignment if reply.HasField("next_assignment") else None,
            run_finished=reply.run_finished,
            stopping=reply.coordinator_stopping,
        )

    def drain(self) -> None:
        """SIGTERM/SIGINT: stop taking jobs; a running evaluation has the drain grace to finish,
        else its job is handed back and the process exits 5 (Python cannot stop the evaluation).
        Runs on its own thread; the main loop leaves by itself once no evaluation runs."""
        if self.shutdown.is_set():
            return
        self.shutdown.set()
        deadline = time.monotonic() + self.config.drain_grace
        with self.lock:
            if self.running:
                log.info("draining: the running evaluation may take %.1f s more", self.config.drain_grace)
        while time.monotonic() < deadline:
            with self.lock:
                if not self.running:
                    return
            self.stopped.wait(0.05)
        with self.lock:
            if not self.running:
                return
            handed_back = sorted(self.running)
            log.info("drain grace over: job handed back job=%s", ",".join(handed_back))
            self.leave(handed_back)
            logging.shutdown()
            os._exit(DRAINED)

    def prepare(self, worker_id: str, assignment) -> Job:
        """The job of `assignment`, with its task set and parent policy fetched and checked.
        Raises grpc.RpcError when a fetch fails, ValueError when something does not check."""
        if not assignment.HasField("evaluation"):
            raise ValueError("the assignment has no evaluation")
        evaluation = assignment.evaluation
        if evaluation.domain != self.domain.name:
            raise ValueError(f"the job is for domain `{evaluation.domain}`, this worker serves `{self.domain.name}`")
        task_set = self.task_set(worker_id, evaluation.task_set)
        if (task_set.domain, task_set.domain_version) != (self.domain.name, self.domain.version):
            raise ValueError(
                f"{task_set.origin}: the task file is for {task_set.domain} version {task_set.domain_version}, "
                f"this worker serves {self.domain.name} version {self.domain.version}"
            )
        for name in evaluation.curriculum:
            if name not in task_set.sources:
                raise ValueError(f"curriculum: `{name}` is not a source task of {task_set.origin}")
        if len(set(evaluation.curriculum)) != len(evaluation.curriculum):
            raise ValueError("curriculum: a source task repeats")
        if evaluation.kind == pb.JOB_KIND_EVALUATE:
            kind, targets = EVALUATE, task_set.target_training
        elif evaluation.kind == pb.JOB_KIND_TEST:
            kind, targets = TEST, task_set.target_test
            if not targets:
                raise ValueError(f"{task_set.origin}: a test job, but the task file lists no `target-test` tasks")
        else:
            raise ValueError(f"unknown job kind {evaluation.kind} (this worker knows evaluate and test)")
        parent = self.parent_payload(worker_id, evaluation.parent_policy, evaluation.parent_policy_bytes)
        settings = evaluation.settings
        convergence = settings.convergence
        protocol = Protocol(
            target_episodes=settings.target_episodes,
            test_episodes=settings.test_episodes,
            episode_step_cap=settings.episode_step_cap,
            convergence=ConvergenceSettings(
                window=convergence.window,
                tolerance=convergence.tolerance,
                patience=convergence.patience,
                max_episodes=convergence.max_episodes,
            ),
            score_seeds=settings.score_seeds if settings.HasField("score_seeds") else 1,
        )
        return Job(
            curriculum=tuple(evaluation.curriculum),
            seed=evaluation.seed,
            protocol=protocol,
            targets=targets,
            settings=task_set.settings,
            parent_payload=parent,
            kind=kind,
        )

    def task_set(self, worker_id: str, reference) -> tasks.TaskSet:
        """The task set `reference` names: fetched once, its digest checked, parsed."""
        selection = tuple(reference.selected_sources) if reference.has_selection else None
        key = (reference.content_digest, selection)
        if key in self.task_sets:
            return self.task_sets[key]
        content = self.stub.FetchTaskSet(
            pb.FetchTaskSetRequest(worker_id=worker_id, content_digest=reference.content_digest),
            metadata=self.metadata,
            timeout=30,
        )
        digest = tasks.content_digest(content.domain, content.content)
        if digest != reference.content_digest:
            raise ValueError(
                f"task set {content.origin}: its content's digest {digest} differs from the job's "
                f"{reference.content_digest}"
            )
        task_set = tasks.parse(content.content, content.origin or reference.origin)
        if selection is not None:
            task_set = tasks.select(task_set, selection)
        self.task_sets[key] = task_set
        return task_set

    def parent_payload(self, worker_id: str, reference, sent: bytes) -> bytes:
        """The parent's payload: held, or its envelope sent inline or fetched, checked against
        `reference` and decoded."""
        held = self.policies.get(reference.digest)
        if held is not None:
            return held
        if reference.size_bytes > envelope.MAX_PAYLOAD + (1 << 20):
            raise ValueError(f"parent_policy.size_bytes: {reference.size_bytes} is larger than any policy")
        data = sent if sent else self.fetch_policy(worker_id, reference)
        if len(data) != reference.size_bytes or envelope.digest(data) != reference.digest:
            raise ValueError("parent_policy: bytes do not match the digest and size")
        payload = envelope.decode(data)
        self.policies.put(reference.digest, payload)
        return payload

    def fetch_policy(self, worker_id: str, reference) -> bytearray:
        """The envelope `reference` names, its chunks copied as they come into one buffer of the
        declared size (no list of chunks joined at the end: at most one chunk more in memory)."""
        data = bytearray(reference.size_bytes)
        size = 0
        with memoryview(data) as view:
            for chunk in self.stub.FetchPolicy(
                pb.FetchPolicyRequest(worker_id=worker_id, digest=reference.digest), metadata=self.metadata, timeout=300
            ):
                part = chunk.data
                if size + len(part) > reference.size_bytes:
                    raise ValueError("parent_policy: more bytes than declared")
                view[size : size + len(part)] = part
                size += len(part)
        if size != reference.size_bytes:
            raise ValueError("parent_policy: bytes do not match the digest and size")
        return data

    # --- results ----------------------------------------------------------------------------

    def deliver(self, worker_id: str, job_id: str, key: tuple, finished: Finished) -> AssignmentEnd:
        """Sends a finished result, asking for the next job unless draining; keeps it for a
        restarted coordinator if this one could not take it."""
        # `Evaluation.check` has made every number a Python float or int.
        header = pb.ResultHeader(
            worker_id=worker_id,
            job_id=job_id,
            **finished.evaluation.numbers(),
            child_policy=pb.PolicyRef(
                digest=finished.digest, format=envelope.FORMAT_TAG, size_bytes=len(finished.child)
            ),
        )
        if not self.shutdown.is_set():
            header.want_next = True
            header.next_wait_ms = self.config.poll_wait_ms
        reply = self.submit(header, finished.child)
        stopping = reply is None or reply.coordinator_stopping
        if stopping:
            log.info("result kept for the coordinator that resumes the run job=%s", job_id)
            self.kept[key] = dataclasses.replace(finished, payload=None)
            while len(self.kept) > 64:
                self.kept.popitem(last=False)
        else:
            self.answered()
        if reply is None:
            return AssignmentEnd()
        return AssignmentEnd(
            next=reply.next_assignment if reply.HasField("next_assignment") else None,
            run_finished=reply.run_finished,
            stopping=stopping,
        )

    def submit(self, header, child: bytes):
        """Streams a result (header, then the policy in chunks of at most 1 MiB); the reply, or
        None if it was not delivered."""
        timeout = self.config.poll_wait_ms / 1000 + 60
        try:
            reply = self.submit_result(result_messages(header, child), metadata=self.metadata, timeout=timeout)
        except grpc.RpcError as error:
            log.warning("result not delivered job=%s error=%r", header.job_id, error.details())
            if error.code() == grpc.StatusCode.NOT_FOUND:
                self.invalidate(header.worker_id)
            else:
                self.failed(error)
            return None
        if not reply.accepted:
            log.info("result not needed: the job was done elsewhere job=%s", header.job_id)
        return reply

    def hand_back(self, worker_id: str, job_id: str, reason: str) -> None:
        try:
            self.stub.HandBack(
                pb.HandBackRequest(worker_id=worker_id, job_id=job_id, reason=reason), metadata=self.metadata, timeout=2
            )
        except grpc.RpcError as error:
            log.warning("could not hand the job back job=%s error=%r", job_id, error.details())


# A `ResultChunk` of policy bytes on the wire: the key of its `policy_data` field (length-delimited).
POLICY_DATA_KEY = bytes([pb.ResultChunk.DESCRIPTOR.fields_by_name["policy_data"].number << 3 | 2])


def result_messages(header, child: bytes) -> Iterator[bytes]:
    """The serialized `ResultChunk`s of a result: its header, then the policy `child` in chunks of
    at most CHUNK_BYTES, each made when it is asked for from a view of `child` (one copy per chunk,
    into the message, and no copy of the whole policy)."""
    yield pb.ResultChunk(header=header).SerializeToString()
    view = memoryview(child)
    for start in range(0, len(view), CHUNK_BYTES):
        part = view[start : start + CHUNK_BYTES]
        yield b"".join((POLICY_DATA_KEY, varint(len(part)), part))


def varint(value: int) -> bytes:
    """`value` (>= 0) as a protobuf base-128 varint."""
    out = bytearray()
    while value > 0x7F:
        out.append(value & 0x7F | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def restart_process() -> None:
    """Starts this process again: the same interpreter, arguments and environment (the pid stays)."""
    os.execv(sys.executable, sys.orig_argv)


def serve(
    domain,
    coordinator: str,
    *,
    token: str | None = None,
    token_file: str | None = None,
    tls_ca: str | None = None,
    tls_domain: str | None = None,
    name: str | None = None,
    drain_grace: float = 30.0,
    give_up_after: float = 300.0,
    max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES,
    handle_signals: bool = True,
) -> int:
    """Serves `domain` (a `cursus.Domain` instance) to the coordinator at `coordinator` until the
    run ends; returns the exit code (module header). The token is `token`, else the content of
    `token_file`, else $CURSUS_TOKEN. With `handle_signals` (main thread only), SIGTERM and SIGINT
    drain the worker."""
    try:
        config = check_config(
            coordinator=coordinator,
            token=token,
            token_file=token_file,
            tls_ca=tls_ca,
            tls_domain=tls_domain,
            name=name,
            drain_grace=drain_grace,
            give_up_after=give_up_after,
            max_message_bytes=max_message_bytes,
        )
        check_domain(domain)
        worker = Worker(domain, config)
    except WorkerExit as exit_:
        log.error("%s", exit_.message)
        return exit_.code
    if handle_signals and threading.current_thread() is threading.main_thread():

        def on_signal(*_) -> None:
            threading.Thread(target=worker.drain, name="cursus-drain", daemon=True).start()

        for number in (signal.SIGTERM, signal.SIGINT):
            signal.signal(number, on_signal)
    try:
        return worker.run()
    except WorkerExit as exit_:
        log.error("%s", exit_.message)
        return exit_.code
    finally:
        worker.stopped.set()


def check_domain(domain) -> None:
    """A WorkerExit(2) if `domain` cannot be served (no name, a bad version)."""
    from .domain import Domain
    from .exits import CONFIGURATION

    if not isinstance(domain, Domain):
        raise WorkerExit(CONFIGURATION, f"{domain!r} is not a cursus.Domain instance")
    if not isinstance(domain.name, str) or not tasks.NAME.match(domain.name or ""):
        raise WorkerExit(
            CONFIGURATION, f"{type(domain).__name__}.name must be the task file's domain name, found {domain.name!r}"
        )
    version = domain.version
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version < 2**32:
        raise WorkerExit(CONFIGURATION, f"{type(domain).__name__}.version must be an integer from 1 to 4294967295")
