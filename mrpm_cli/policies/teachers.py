"""A learned team plays by itself: while its policy runs (``team_policy``, what `mrpm
evaluate RUN`, export and the figures play), the teachers refuse to run. ``assign``'s plan
enumeration and scoring (``Assign.decide``) and ``lookahead``'s simulated futures may label
states, start episodes or fly in training, never act for a learned team (issue 41).
A plan-level team's fixed controller (``Assign.fly``) is part of its action and allowed."""

from __future__ import annotations

import contextvars
from contextlib import contextmanager
from typing import Iterator

_LEARNED_TEAM_PLAYS = contextvars.ContextVar("learned_team_plays", default=False)


class TeacherCalled(RuntimeError):
    """A teacher was asked to decide inside a learned team's step."""


@contextmanager
def learned_team_plays() -> Iterator[None]:
    token = _LEARNED_TEAM_PLAYS.set(True)
    try:
        yield
    finally:
        _LEARNED_TEAM_PLAYS.reset(token)


def refuse_in_learned_play(teacher: str) -> None:
    if _LEARNED_TEAM_PLAYS.get():
        raise TeacherCalled(f"{teacher} was asked to decide while a learned team plays: a "
                            f"learned team's actions are its own")
