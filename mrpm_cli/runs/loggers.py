"""Live views of a run's metrics beside ``metrics.h5``: ``--logger none|tensorboard``.

``metrics.h5`` is the record; a logger only mirrors it. Each time the training loop writes
metrics.h5 it hands the logger every row so far, and the logger sends the rows it has not
sent yet. ``tensorboard`` writes every per-generation column (a vector column one scalar
per entry, ``pop_member_fitness_max/0``, ...) to ``RUN/tensorboard/`` three times, against
three steps: ``generation/<column>`` (step: the generation), ``env_steps/<column>`` (step:
environment steps so far) and ``wall_time_s/<column>`` (step: training wall-clock seconds,
rounded), so that ``tensorboard --logdir runs/`` shows a sweep while it trains.

A resumed run continues its event files: the logger reads which generations they hold and
sends only the others. Should they hold generations past the resumed checkpoint (a run
killed between a metrics write and its checkpoint trains those again), the event files are
written afresh from the rows, so every generation is there exactly once. A failure to write
an event file is one warning line on stderr and ends the view; metrics.h5 is never touched
by it.

The extra is optional (``pip install 'mrpm[tensorboard]'``) and imported only when asked
for.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..errors import ConfigError, echo

LOGGERS = ("none", "tensorboard")
EVENTS = "tensorboard"  # the event files' folder inside a run folder
AXES = {"generation": "generation", "env_steps": "env_steps", "wall_time_s": "wall_time"}
COUNT_TAG = "generation/generation"  # one point per generation sent: what a file holds


def check_logger(name: str) -> str:
    """``name`` if it is a logger whose extra is installed, else ConfigError (one line)."""
    if name not in LOGGERS:
        raise ConfigError(f"unknown logger {echo(repr(name))} (known: {', '.join(LOGGERS)})")
    if name == "tensorboard":
        _summary_writer()
    return name


def make_logger(name: str, run_dir: Path) -> "NoLogger | TensorBoardLogger":
    return TensorBoardLogger(run_dir / EVENTS) if check_logger(name) == "tensorboard" else NoLogger()


class NoLogger:
    stop = False  # a logger never ends a run

    def start(self, columns: Mapping[str, Sequence]) -> None:
        pass

    def write(self, columns: Mapping[str, Sequence]) -> None:
        pass

    def close(self) -> None:
        pass


def _summary_writer():
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # torch raises ImportError when the tensorboard package is missing
        raise ConfigError("--logger tensorboard needs TensorBoard: "
                          "pip install 'mrpm[tensorboard]'") from None
    return SummaryWriter


def scalar_series(columns: Mapping[str, Sequence]) -> dict[str, np.ndarray]:
    """Per-generation columns -> one float series per scalar (a column of vectors gives
    ``name/0``, ``name/1``, ...): what the event files hold under each axis."""
    out = {}
    for name, values in columns.items():
        array = np.asarray(values, dtype=np.float64)
        flat = array.reshape(len(array), -1)
        if array.ndim == 1:
            out[name] = flat[:, 0]
        else:
            out.update({f"{name}/{i}": flat[:, i] for i in range(flat.shape[1])})
    return out


def logged_generations(folder: Path) -> list[int]:
    """The generations the event files in ``folder`` hold (one per point of
    ``generation/generation``, in file order)."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    found = []
    for path in sorted(folder.glob("events.out.tfevents.*")):
        for event in EventFileLoader(str(path)).Load():
            if any(v.tag == COUNT_TAG for v in event.summary.value):
                found.append(int(event.step))
    return found


class TensorBoardLogger:
    """Event files in ``folder``, written as metrics.h5 is (the module docstring)."""

    stop = False

    def __init__(self, folder: Path):
        self.folder, self.writer, self.failed = folder, None, False
        self.sent: int | None = None  # rows already in the event files (None: not read yet)
        self.kept: list[int] = []  # the generations a resumed run kept from metrics.h5

    def start(self, columns: Mapping[str, Sequence]) -> None:
        """A resumed run's rows, as loaded from metrics.h5 (before it trains again)."""
        self.kept = [int(g) for g in columns.get("generation", [])]

    def write(self, columns: Mapping[str, Sequence]) -> None:
        if self.failed or "generation" not in columns:
            return
        try:
            self._write(columns)
        except Exception as exc:  # the view may fail; the record must not
            self.failed = True
            from ..progress import stderr

            stderr.print(f"mrpm: warning: cannot write the TensorBoard event file in "
                         f"{echo(self.folder)} ({type(exc).__name__}: {echo(exc)}); "
                         f"metrics.h5 keeps every generation, the event file stops here",
                         highlight=False, soft_wrap=True)
            self.close()

    def _write(self, columns: Mapping[str, Sequence]) -> None:
        generations = [int(g) for g in columns["generation"]]
        stale: list[Path] = []
        if self.sent is None:
            held = logged_generations(self.folder) if self.folder.is_dir() else []
            if held == self.kept[:len(held)]:
                self.sent = len(held)
            else:  # points of generations that are trained again: write every row afresh
                stale, self.sent = sorted(self.folder.glob("events.out.tfevents.*")), 0
        if self.sent >= len(generations):
            return
        if self.writer is None:
            self.writer = _summary_writer()(str(self.folder), max_queue=1000, flush_secs=3600)
        series = scalar_series(columns)
        steps = {axis: np.asarray(columns[col], dtype=np.float64) for axis, col in AXES.items()
                 if col in columns}
        for row in range(self.sent, len(generations)):
            for axis, step in steps.items():
                step_value = int(round(step[row])) if math.isfinite(step[row]) else 0
                for name, values in series.items():
                    self.writer.add_scalar(f"{axis}/{name}", float(values[row]), step_value)
        self.writer.flush()
        self.sent = len(generations)
        for path in stale:
            path.unlink(missing_ok=True)

    def close(self) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception:
                pass
            self.writer = None
