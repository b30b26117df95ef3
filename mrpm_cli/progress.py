"""Progress bars on stderr: off when stderr is not a terminal or with --quiet."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterator

from rich.console import Console
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)

stderr = Console(stderr=True)


def bars_enabled(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()


@contextmanager
def progress_bar(description: str, total: int, quiet: bool = False) -> Iterator["Bar"]:
    """A bar counting up to ``total``; ``bar.advance(n, **fields)``."""
    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                        MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                        TimeElapsedColumn(), TimeRemainingColumn(), console=stderr,
                        disable=not bars_enabled(quiet), transient=False)
    with progress:
        task = progress.add_task(description, total=total, info="")
        yield Bar(progress, task)


class Bar:
    def __init__(self, progress: Progress, task) -> None:
        self._progress, self._task = progress, task

    def advance(self, n: int, info: str = "") -> None:
        self._progress.update(self._task, advance=n, info=info)
