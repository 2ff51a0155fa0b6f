"""Append-only deployment histories: which model (or policy) serves is the newest row of a table, and a
rollback appends a row too, a copy of the one before the active one. One rule for cost models
(``deployments``) and VOILA's policies (``policy_deployments``): a switch is one insert, atomic on any database,
and the history says who served when."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from .errors import Conflict

DEPLOYMENT_POLL_S = 0.5  # how stale a serving process's view of the active deployment may be (another replica's switch)


class ActiveDeployment:
    """A serving process's view of a deployment table's active row: ``read`` (which raises when nothing is
    deployed) is called at most every DEPLOYMENT_POLL_S, so a switch made through another replica is seen within
    that time; ``forget`` after a switch made through this process, which is then seen at once. (A read per query
    was a tenth of a plan that reuses its cells.)"""

    def __init__(self, read: Callable[[], Any]):
        self._read = read
        self._cached: tuple[float, Any] | None = None  # (monotonic time read, the row)

    def get(self) -> Any:
        now, cached = time.monotonic(), self._cached
        if cached is not None and now - cached[0] < DEPLOYMENT_POLL_S:
            return cached[1]
        row = self._read()
        self._cached = (now, row)
        return row

    def forget(self) -> None:
        self._cached = None


def newest(s: Session, table) -> Any | None:
    """The active row (highest ``seq``) of a deployment table, None if nothing was ever deployed."""
    return s.scalars(select(table).order_by(table.seq.desc()).limit(1)).first()


def append_deploy(s: Session, table, **fields) -> Any:
    """Add a ``deploy`` row with ``fields``, pointing back at the active one; returns it."""
    active = newest(s, table)
    row = table(action="deploy", previous_seq=active.seq if active else None, **fields)
    s.add(row)
    return row


def append_rollback(s: Session, table, copied: tuple[str, ...]) -> Any:
    """Add a ``rollback`` row that serves what the row before the active one served (its ``copied`` fields);
    Conflict when there is nothing earlier."""
    active = newest(s, table)
    if active is None or active.previous_seq is None:
        raise Conflict("there is no earlier deployment to roll back to")
    target = s.get(table, active.previous_seq)
    if target is None:  # rows are never deleted: a history with a hole was edited by hand
        raise Conflict(f"deployment {active.previous_seq}, which the active one follows, is missing from the history")
    row = table(action="rollback", previous_seq=target.previous_seq, **{f: getattr(target, f) for f in copied})
    s.add(row)
    return row


def history(s: Session, table, limit: int = 50) -> list:
    """Newest first."""
    return list(s.scalars(select(table).order_by(table.seq.desc()).limit(limit)))
