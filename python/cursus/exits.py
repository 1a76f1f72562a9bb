"""The worker's exit codes, the same contract as the Rust `cursus worker` (README's table)."""

FINISHED = 0  # the coordinator said the run is finished
CONFIGURATION = 2  # bad usage or configuration
UNREACHABLE = 3  # no coordinator answered for --give-up-after seconds
REFUSED = 4  # refused for good: wrong token, other protocol or domain version, TLS that cannot succeed
DRAINED = 5  # stopped by SIGTERM/SIGINT before the run was finished


class WorkerExit(Exception):
    """Ends the worker with `code`; `message` says why (printed as `error: …` for codes 2–4)."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code
        self.message = message
