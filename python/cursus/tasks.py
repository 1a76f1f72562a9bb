"""External task files (`format = "cursus-external-tasks"`, TOML) and their digest.

    format = "cursus-external-tasks"   # must be the first statement
    version = 1
    domain = "frozenlake"              # the name workers declare
    domain-version = 1                 # the version workers declare
    sources = ["open-4x4", "holes-4x4"]
    target-training = ["lake-8x8"]
    target-test = ["lake-8x8"]
    [settings]                         # free-form, handed to the domain unread
    slippery = false

The coordinator names a task set by `content_digest`: the hex SHA-256 of the domain name, one NUL
byte and the file content (docs/external-tasks.md). A source selection (`--sources a,b`) travels
beside the digest, not in it; then the sources are exactly those, in that order.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
import tomllib
from collections.abc import Sequence
from typing import Any

FORMAT = "cursus-external-tasks"
FORMAT_VERSION = 1
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
KEYS = {"format", "version", "domain", "domain-version", "sources", "target-training", "target-test", "settings"}


class TaskFileError(ValueError):
    """A task file that cannot be used; the message names the file and what is wrong."""


@dataclasses.dataclass(frozen=True)
class TaskSet:
    """A parsed task file (with the coordinator's source selection applied)."""

    domain: str
    domain_version: int
    sources: tuple[str, ...]
    target_training: tuple[str, ...]
    target_test: tuple[str, ...]
    settings: dict[str, Any]
    origin: str = ""


def content_digest(domain: str, content: str) -> str:
    """The digest the coordinator names this task set by (module header)."""
    return hashlib.sha256(domain.encode() + b"\0" + content.encode()).hexdigest()


def parse(content: str, origin: str = "<task file>") -> TaskSet:
    """Parses and checks a task file's content; `origin` names it in errors."""

    def fail(reason: str) -> TaskFileError:
        return TaskFileError(f"{origin}: {reason}")

    try:
        data = tomllib.loads(content)
    except tomllib.TOMLDecodeError as error:
        raise fail(f"not valid TOML: {error}") from None
    if not data or next(iter(data)) != "format":
        raise fail(f'the first statement must be format = "{FORMAT}"')
    if data["format"] != FORMAT:
        raise fail(f'format is {data["format"]!r}, expected "{FORMAT}"')
    unknown = sorted(set(data) - KEYS)
    if unknown:
        raise fail(f"unknown field(s) {', '.join(unknown)}; the fields are {', '.join(sorted(KEYS))}")
    if data.get("version") != FORMAT_VERSION:
        raise fail(f"version must be {FORMAT_VERSION}, found {data.get('version')!r}")
    domain = data.get("domain")
    if not isinstance(domain, str) or not NAME.match(domain):
        raise fail(
            "domain must be 1 to 64 letters, digits, '-', '_' or '.', starting with a letter or digit, "
            f"found {domain!r}"
        )
    domain_version = data.get("domain-version")
    if not isinstance(domain_version, int) or isinstance(domain_version, bool) or not 1 <= domain_version < 2**32:
        raise fail(f"domain-version must be an integer from 1 to 4294967295, found {domain_version!r}")
    lists = {}
    for field in ("sources", "target-training", "target-test"):
        names = data.get(field)
        if not isinstance(names, list) or not names:
            raise fail(f"{field} must be a non-empty list of task names")
        for name in names:
            if not isinstance(name, str) or not NAME.match(name):
                raise fail(f"{field}: {name!r} is not a task name (letters, digits, '-', '_', '.')")
        if len(set(names)) != len(names):
            raise fail(f"{field}: a task name repeats")
        lists[field] = tuple(names)
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise fail("settings must be a table")
    return TaskSet(
        domain=domain,
        domain_version=domain_version,
        sources=lists["sources"],
        target_training=lists["target-training"],
        target_test=lists["target-test"],
        settings=settings,
        origin=origin,
    )


def select(task_set: TaskSet, selection: Sequence[str]) -> TaskSet:
    """`task_set` with exactly the sources of `selection`, in that order (each must exist)."""
    missing = [name for name in selection if name not in task_set.sources]
    if missing:
        raise TaskFileError(f"{task_set.origin}: selected source(s) not in the file: {', '.join(missing)}")
    return dataclasses.replace(task_set, sources=tuple(selection))
