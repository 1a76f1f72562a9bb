"""Cursus Python SDK: write a `Domain` (hooks `initial_policy`, `train`, `score`, optionally
`policy_change`, and `test` for experiments), then `serve(MyDomain(), "http://HOST:50051")` or run
`cursus-worker --coordinator URL --token-file F module:Class`. docs/python-sdk.md is the contract."""

from .convergence import Convergence
from .domain import Domain
from .protocol import ConvergenceSettings, Evaluation, Job, Protocol, Scored, Tested, Trained
from .worker import serve

__all__ = [
    "Convergence",
    "ConvergenceSettings",
    "Domain",
    "Evaluation",
    "Job",
    "Protocol",
    "Scored",
    "Tested",
    "Trained",
    "serve",
]
