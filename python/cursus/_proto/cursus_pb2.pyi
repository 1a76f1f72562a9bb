from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ProtocolVersion(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    PROTOCOL_VERSION_UNSPECIFIED: _ClassVar[ProtocolVersion]
    PROTOCOL_VERSION_CURRENT: _ClassVar[ProtocolVersion]
PROTOCOL_VERSION_UNSPECIFIED: ProtocolVersion
PROTOCOL_VERSION_CURRENT: ProtocolVersion

class RegisterRequest(_message.Message):
    __slots__ = ("protocol_version", "worker_name", "slots", "domains")
    PROTOCOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    WORKER_NAME_FIELD_NUMBER: _ClassVar[int]
    SLOTS_FIELD_NUMBER: _ClassVar[int]
    DOMAINS_FIELD_NUMBER: _ClassVar[int]
    protocol_version: int
    worker_name: str
    slots: int
    domains: _containers.RepeatedCompositeFieldContainer[ServedDomain]
    def __init__(self, protocol_version: _Optional[int] = ..., worker_name: _Optional[str] = ..., slots: _Optional[int] = ..., domains: _Optional[_Iterable[_Union[ServedDomain, _Mapping]]] = ...) -> None: ...

class ServedDomain(_message.Message):
    __slots__ = ("name", "version")
    NAME_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    name: str
    version: int
    def __init__(self, name: _Optional[str] = ..., version: _Optional[int] = ...) -> None: ...

class RegisterReply(_message.Message):
    __slots__ = ("worker_id", "protocol_version", "heartbeat_interval_ms")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    PROTOCOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    HEARTBEAT_INTERVAL_MS_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    protocol_version: int
    heartbeat_interval_ms: int
    def __init__(self, worker_id: _Optional[str] = ..., protocol_version: _Optional[int] = ..., heartbeat_interval_ms: _Optional[int] = ...) -> None: ...

class HeartbeatRequest(_message.Message):
    __slots__ = ("worker_id", "running_jobs")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    RUNNING_JOBS_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    running_jobs: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, worker_id: _Optional[str] = ..., running_jobs: _Optional[_Iterable[str]] = ...) -> None: ...

class HeartbeatReply(_message.Message):
    __slots__ = ("known", "coordinator_stopping")
    KNOWN_FIELD_NUMBER: _ClassVar[int]
    COORDINATOR_STOPPING_FIELD_NUMBER: _ClassVar[int]
    known: bool
    coordinator_stopping: bool
    def __init__(self, known: _Optional[bool] = ..., coordinator_stopping: _Optional[bool] = ...) -> None: ...

class PollWorkRequest(_message.Message):
    __slots__ = ("worker_id", "wait_ms")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    WAIT_MS_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    wait_ms: int
    def __init__(self, worker_id: _Optional[str] = ..., wait_ms: _Optional[int] = ...) -> None: ...

class PollWorkReply(_message.Message):
    __slots__ = ("assignment", "run_finished", "coordinator_stopping")
    ASSIGNMENT_FIELD_NUMBER: _ClassVar[int]
    RUN_FINISHED_FIELD_NUMBER: _ClassVar[int]
    COORDINATOR_STOPPING_FIELD_NUMBER: _ClassVar[int]
    assignment: Assignment
    run_finished: bool
    coordinator_stopping: bool
    def __init__(self, assignment: _Optional[_Union[Assignment, _Mapping]] = ..., run_finished: _Optional[bool] = ..., coordinator_stopping: _Optional[bool] = ...) -> None: ...

class Assignment(_message.Message):
    __slots__ = ("job_id", "run_id", "evaluation")
    JOB_ID_FIELD_NUMBER: _ClassVar[int]
    RUN_ID_FIELD_NUMBER: _ClassVar[int]
    EVALUATION_FIELD_NUMBER: _ClassVar[int]
    job_id: str
    run_id: str
    evaluation: Evaluation
    def __init__(self, job_id: _Optional[str] = ..., run_id: _Optional[str] = ..., evaluation: _Optional[_Union[Evaluation, _Mapping]] = ...) -> None: ...

class Evaluation(_message.Message):
    __slots__ = ("domain", "task_set", "curriculum", "settings", "seed", "parent_policy", "parent_policy_bytes")
    DOMAIN_FIELD_NUMBER: _ClassVar[int]
    TASK_SET_FIELD_NUMBER: _ClassVar[int]
    CURRICULUM_FIELD_NUMBER: _ClassVar[int]
    SETTINGS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    PARENT_POLICY_FIELD_NUMBER: _ClassVar[int]
    PARENT_POLICY_BYTES_FIELD_NUMBER: _ClassVar[int]
    domain: str
    task_set: TaskSetRef
    curriculum: _containers.RepeatedScalarFieldContainer[str]
    settings: EvaluationSettings
    seed: int
    parent_policy: PolicyRef
    parent_policy_bytes: bytes
    def __init__(self, domain: _Optional[str] = ..., task_set: _Optional[_Union[TaskSetRef, _Mapping]] = ..., curriculum: _Optional[_Iterable[str]] = ..., settings: _Optional[_Union[EvaluationSettings, _Mapping]] = ..., seed: _Optional[int] = ..., parent_policy: _Optional[_Union[PolicyRef, _Mapping]] = ..., parent_policy_bytes: _Optional[bytes] = ...) -> None: ...

class TaskSetRef(_message.Message):
    __slots__ = ("origin", "content_digest", "selected_sources", "has_selection")
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    CONTENT_DIGEST_FIELD_NUMBER: _ClassVar[int]
    SELECTED_SOURCES_FIELD_NUMBER: _ClassVar[int]
    HAS_SELECTION_FIELD_NUMBER: _ClassVar[int]
    origin: str
    content_digest: str
    selected_sources: _containers.RepeatedScalarFieldContainer[str]
    has_selection: bool
    def __init__(self, origin: _Optional[str] = ..., content_digest: _Optional[str] = ..., selected_sources: _Optional[_Iterable[str]] = ..., has_selection: _Optional[bool] = ...) -> None: ...

class PolicyRef(_message.Message):
    __slots__ = ("digest", "format", "size_bytes")
    DIGEST_FIELD_NUMBER: _ClassVar[int]
    FORMAT_FIELD_NUMBER: _ClassVar[int]
    SIZE_BYTES_FIELD_NUMBER: _ClassVar[int]
    digest: str
    format: str
    size_bytes: int
    def __init__(self, digest: _Optional[str] = ..., format: _Optional[str] = ..., size_bytes: _Optional[int] = ...) -> None: ...

class EvaluationSettings(_message.Message):
    __slots__ = ("target_episodes", "test_episodes", "episode_step_cap", "convergence", "sarsa_lambda", "q_learning", "no_agent")
    TARGET_EPISODES_FIELD_NUMBER: _ClassVar[int]
    TEST_EPISODES_FIELD_NUMBER: _ClassVar[int]
    EPISODE_STEP_CAP_FIELD_NUMBER: _ClassVar[int]
    CONVERGENCE_FIELD_NUMBER: _ClassVar[int]
    SARSA_LAMBDA_FIELD_NUMBER: _ClassVar[int]
    Q_LEARNING_FIELD_NUMBER: _ClassVar[int]
    NO_AGENT_FIELD_NUMBER: _ClassVar[int]
    target_episodes: int
    test_episodes: int
    episode_step_cap: int
    convergence: ConvergenceSettings
    sarsa_lambda: SarsaLambdaSettings
    q_learning: QLearningSettings
    no_agent: NoAgent
    def __init__(self, target_episodes: _Optional[int] = ..., test_episodes: _Optional[int] = ..., episode_step_cap: _Optional[int] = ..., convergence: _Optional[_Union[ConvergenceSettings, _Mapping]] = ..., sarsa_lambda: _Optional[_Union[SarsaLambdaSettings, _Mapping]] = ..., q_learning: _Optional[_Union[QLearningSettings, _Mapping]] = ..., no_agent: _Optional[_Union[NoAgent, _Mapping]] = ...) -> None: ...

class ConvergenceSettings(_message.Message):
    __slots__ = ("window", "tolerance", "patience", "max_episodes")
    WINDOW_FIELD_NUMBER: _ClassVar[int]
    TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    PATIENCE_FIELD_NUMBER: _ClassVar[int]
    MAX_EPISODES_FIELD_NUMBER: _ClassVar[int]
    window: int
    tolerance: float
    patience: int
    max_episodes: int
    def __init__(self, window: _Optional[int] = ..., tolerance: _Optional[float] = ..., patience: _Optional[int] = ..., max_episodes: _Optional[int] = ...) -> None: ...

class SarsaLambdaSettings(_message.Message):
    __slots__ = ("alpha", "gamma", "epsilon", "trace_threshold")
    LAMBDA_FIELD_NUMBER: _ClassVar[int]
    ALPHA_FIELD_NUMBER: _ClassVar[int]
    GAMMA_FIELD_NUMBER: _ClassVar[int]
    EPSILON_FIELD_NUMBER: _ClassVar[int]
    TRACE_THRESHOLD_FIELD_NUMBER: _ClassVar[int]
    alpha: float
    gamma: float
    epsilon: float
    trace_threshold: float
    def __init__(self, alpha: _Optional[float] = ..., gamma: _Optional[float] = ..., epsilon: _Optional[float] = ..., trace_threshold: _Optional[float] = ..., **kwargs) -> None: ...

class QLearningSettings(_message.Message):
    __slots__ = ("alpha", "gamma", "epsilon")
    ALPHA_FIELD_NUMBER: _ClassVar[int]
    GAMMA_FIELD_NUMBER: _ClassVar[int]
    EPSILON_FIELD_NUMBER: _ClassVar[int]
    alpha: float
    gamma: float
    epsilon: float
    def __init__(self, alpha: _Optional[float] = ..., gamma: _Optional[float] = ..., epsilon: _Optional[float] = ...) -> None: ...

class NoAgent(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class FetchTaskSetRequest(_message.Message):
    __slots__ = ("worker_id", "content_digest")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    CONTENT_DIGEST_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    content_digest: str
    def __init__(self, worker_id: _Optional[str] = ..., content_digest: _Optional[str] = ...) -> None: ...

class TaskSetContent(_message.Message):
    __slots__ = ("domain", "origin", "content", "content_digest")
    DOMAIN_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    CONTENT_FIELD_NUMBER: _ClassVar[int]
    CONTENT_DIGEST_FIELD_NUMBER: _ClassVar[int]
    domain: str
    origin: str
    content: str
    content_digest: str
    def __init__(self, domain: _Optional[str] = ..., origin: _Optional[str] = ..., content: _Optional[str] = ..., content_digest: _Optional[str] = ...) -> None: ...

class FetchPolicyRequest(_message.Message):
    __slots__ = ("worker_id", "digest")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    DIGEST_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    digest: str
    def __init__(self, worker_id: _Optional[str] = ..., digest: _Optional[str] = ...) -> None: ...

class PolicyChunk(_message.Message):
    __slots__ = ("data",)
    DATA_FIELD_NUMBER: _ClassVar[int]
    data: bytes
    def __init__(self, data: _Optional[bytes] = ...) -> None: ...

class ResultChunk(_message.Message):
    __slots__ = ("header", "policy_data")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    POLICY_DATA_FIELD_NUMBER: _ClassVar[int]
    header: ResultHeader
    policy_data: bytes
    def __init__(self, header: _Optional[_Union[ResultHeader, _Mapping]] = ..., policy_data: _Optional[bytes] = ...) -> None: ...

class ResultHeader(_message.Message):
    __slots__ = ("worker_id", "job_id", "score", "policy_change", "source_steps", "source_episodes", "target_steps", "target_episodes", "capped_configurations", "child_policy", "error", "want_next", "next_wait_ms")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    JOB_ID_FIELD_NUMBER: _ClassVar[int]
    SCORE_FIELD_NUMBER: _ClassVar[int]
    POLICY_CHANGE_FIELD_NUMBER: _ClassVar[int]
    SOURCE_STEPS_FIELD_NUMBER: _ClassVar[int]
    SOURCE_EPISODES_FIELD_NUMBER: _ClassVar[int]
    TARGET_STEPS_FIELD_NUMBER: _ClassVar[int]
    TARGET_EPISODES_FIELD_NUMBER: _ClassVar[int]
    CAPPED_CONFIGURATIONS_FIELD_NUMBER: _ClassVar[int]
    CHILD_POLICY_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    WANT_NEXT_FIELD_NUMBER: _ClassVar[int]
    NEXT_WAIT_MS_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    job_id: str
    score: float
    policy_change: float
    source_steps: int
    source_episodes: int
    target_steps: int
    target_episodes: int
    capped_configurations: int
    child_policy: PolicyRef
    error: str
    want_next: bool
    next_wait_ms: int
    def __init__(self, worker_id: _Optional[str] = ..., job_id: _Optional[str] = ..., score: _Optional[float] = ..., policy_change: _Optional[float] = ..., source_steps: _Optional[int] = ..., source_episodes: _Optional[int] = ..., target_steps: _Optional[int] = ..., target_episodes: _Optional[int] = ..., capped_configurations: _Optional[int] = ..., child_policy: _Optional[_Union[PolicyRef, _Mapping]] = ..., error: _Optional[str] = ..., want_next: _Optional[bool] = ..., next_wait_ms: _Optional[int] = ...) -> None: ...

class SubmitResultReply(_message.Message):
    __slots__ = ("accepted", "next_assignment", "run_finished", "coordinator_stopping")
    ACCEPTED_FIELD_NUMBER: _ClassVar[int]
    NEXT_ASSIGNMENT_FIELD_NUMBER: _ClassVar[int]
    RUN_FINISHED_FIELD_NUMBER: _ClassVar[int]
    COORDINATOR_STOPPING_FIELD_NUMBER: _ClassVar[int]
    accepted: bool
    next_assignment: Assignment
    run_finished: bool
    coordinator_stopping: bool
    def __init__(self, accepted: _Optional[bool] = ..., next_assignment: _Optional[_Union[Assignment, _Mapping]] = ..., run_finished: _Optional[bool] = ..., coordinator_stopping: _Optional[bool] = ...) -> None: ...

class LeaveRequest(_message.Message):
    __slots__ = ("worker_id", "returned_jobs")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    RETURNED_JOBS_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    returned_jobs: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, worker_id: _Optional[str] = ..., returned_jobs: _Optional[_Iterable[str]] = ...) -> None: ...

class LeaveReply(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class HandBackRequest(_message.Message):
    __slots__ = ("worker_id", "job_id", "reason")
    WORKER_ID_FIELD_NUMBER: _ClassVar[int]
    JOB_ID_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    worker_id: str
    job_id: str
    reason: str
    def __init__(self, worker_id: _Optional[str] = ..., job_id: _Optional[str] = ..., reason: _Optional[str] = ...) -> None: ...

class HandBackReply(_message.Message):
    __slots__ = ("requeued",)
    REQUEUED_FIELD_NUMBER: _ClassVar[int]
    requeued: bool
    def __init__(self, requeued: _Optional[bool] = ...) -> None: ...
