"""Creating and recognising run folders: the one place that claims a folder.

Every command that writes into a folder claims it first with ``claim_folder``, which says
what the folder holds (``folder_kind``: a training run, an evaluation, a sweep, nothing, or
something else) and refuses a folder of another kind, or one that is not mrpm's, before
anything is written, and holds the folder's lock (``lock.hold``: a second writer is
refused, naming the first). A command that then fails (bad input found late, an error,
Ctrl-C) takes back what it added, unless the folder already holds something worth keeping
(a training run's checkpoint), so the disk is left as it was found.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import subprocess
import sys
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterator

import yaml

from ..config import Config, ConfigError, to_yaml
from ..errors import echo
from ..paths import check_path, in_use, make_folders, remove, remove_folders, write_text_atomic
from .lock import LOCK, hold

__all__ = ["claim_folder", "folder_kind", "json_text", "runs_dir", "write_records",
           "write_text_atomic"]

RUNS_ENV = "MRPM_RUNS_DIR"
META = "meta.yaml"
SWEEP = "sweep.yaml"
TUNE = "tune.yaml"
# What each kind of folder is called in messages; the kinds of one class may replace each
# other's files (an evaluation of a run or of a baseline), no other kind may.
KINDS = {"train": "a training run", "evaluate-baseline": "an evaluation",
         "evaluate-run": "an evaluation", "sweep": "a sweep", "tune": "a tuning study"}
_NOUN = {"train": "a run", "evaluate-baseline": "an evaluation", "evaluate-run": "an evaluation",
         "sweep": "a sweep", "tune": "a tuning study"}
FOLDER = {"train": "run folder", "evaluate-baseline": "evaluation folder",
          "evaluate-run": "evaluation folder", "sweep": "sweep folder", "tune": "study folder"}


def runs_dir() -> Path:
    """The default parent of run folders: $MRPM_RUNS_DIR, else ./runs."""
    return check_path(os.environ.get(RUNS_ENV) or "runs", f"${RUNS_ENV}")


def folder_kind(path: Path) -> str | None:
    """What ``path`` holds: None (nothing there), "file", "empty", a run folder's kind from
    its meta.yaml ("train", "evaluate-baseline", "evaluate-run"), "sweep", "tune", or "foreign"
    (a folder with other files in it). Folders written before meta.yaml recorded the kind
    are recognised by their files."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return None
    if not path.is_dir():
        return "file"
    try:
        names = set(os.listdir(path)) - {LOCK}
    except OSError as exc:
        raise ConfigError(f"cannot read the folder {echo(path)}: {exc.strerror}") from None
    if not names:
        return "empty"
    if SWEEP in names:
        return "sweep"
    if TUNE in names:
        return "tune"
    if META in names:
        try:
            kind = yaml.safe_load((path / META).read_text()).get("kind")
        except Exception:  # unreadable: not a folder of ours
            kind = None
        if kind in KINDS:
            return kind
    if names & {"metrics.h5", "checkpoints", "best_team.pt"}:
        return "train"
    if "eval.h5" in names and "config.yaml" in names:
        return "evaluate-baseline"
    return "foreign"


def check_claim(path: Path, kind: str, what: str = "--out") -> str | None:
    """ConfigError unless a command writing ``kind`` may write into ``path``; returns what
    the folder holds now (see ``folder_kind``)."""
    path = check_path(path, f"{what} folder")
    found = folder_kind(path)
    if found == "file":
        raise ConfigError(f"{echo(path)} is a file, not a folder: choose another {what}")
    if found == "foreign":
        marker = {"sweep": "no sweep.yaml", "tune": "no tune.yaml"}.get(kind, "no meta.yaml")
        raise ConfigError(f"{echo(path)} holds other files and is not {_NOUN[kind]} folder "
                          f"({marker}): choose another {what}")
    if found in KINDS and KINDS[found] != KINDS[kind]:
        raise ConfigError(f"{echo(path)} holds {KINDS[found]}, and this command writes "
                          f"{KINDS[kind]}: choose another {what}")
    return found


@contextmanager
def claim_folder(path: Path, kind: str, keep: Callable[[], bool] | None = None,
                 what: str = "--out", lock: bool = True) -> Iterator[Path]:
    """``with claim_folder(p, "train"):`` write into ``p``, holding its lock (unless not
    ``lock``: a sweep's folder, which its shards share; each job locks its own). Refuses
    (ConfigError, before anything is written) a file, a foreign folder, a folder of another
    kind, or one another process holds. If the block fails, whatever it added to ``p``
    (``p`` itself, and parent folders, when they were made here) is removed again, unless
    ``keep()`` says it holds something to keep."""
    path = check_path(path, f"{what} folder")
    check_claim(path, kind, what)
    made = make_folders(path, f"{what} folder")
    try:
        with hold(path, what=FOLDER[kind]) if lock else in_use(path):
            before = set() if path in made else set(os.listdir(path)) - {LOCK}
            try:
                yield path
            except BaseException:
                if not (keep is not None and _safe(keep)):
                    for name in set(_names(path)) - before - {LOCK}:
                        remove(path / name)
                raise
    except BaseException:
        remove_folders(made)  # each only if empty: a kept run stays
        raise


def _names(path: Path) -> list[str]:
    try:
        return os.listdir(path)
    except OSError:  # gone (removed or moved while in use): nothing to take back
        return []


def _safe(keep: Callable[[], bool]) -> bool:
    try:
        return bool(keep())
    except Exception:
        return True  # when in doubt, keep


def shown_path(path: str | Path) -> str:
    """How a path is recorded in the files a command writes (and in its --json): relative
    to the working directory where it lies inside it, else as given. Run from the
    repository root, committed results then name their folders relative to that root,
    never by a machine's absolute path."""
    p = Path(path)
    if p.is_absolute():
        try:
            return str(p.relative_to(Path.cwd()))
        except ValueError:
            return str(p)
    return str(p)


def shown_command(argv: list[str]) -> str:
    """``mrpm ARGS`` as typed, with every absolute path inside the working directory
    written relative to it (shown_path); ``--out=/abs/dir`` forms too."""
    def one(arg: str) -> str:
        key, eq, value = arg.partition("=") if arg.startswith("--") else ("", "", arg)
        return key + eq + shown_path(value) if value.startswith(os.sep) else arg

    return shlex.join(["mrpm", *(one(a) for a in argv)])


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mrpm")
    except PackageNotFoundError:
        return "unknown"


def git_sha() -> str:
    """The source tree's commit (with -dirty if it has changes), or 'unknown'."""
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (sha + ("-dirty" if dirty.strip() else "")) if sha else "unknown"


def json_text(obj, indent: int | None = None) -> str:
    """Strict JSON of ``obj``: NaN and infinities (e.g. a test SR before the first test)
    become null."""
    return json.dumps(_finite(obj), indent=indent, allow_nan=False)


def _finite(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def write_records(path: Path, cfg: Config, kind: str) -> Path:
    """Write a claimed folder's records: config.yaml, command.txt and meta.yaml (kind,
    version, git SHA)."""
    write_text_atomic(path / "config.yaml", to_yaml(cfg), "the config")
    write_text_atomic(path / "command.txt", shown_command(sys.argv[1:]) + "\n", "the command")
    meta = {"kind": kind, "mrpm_version": package_version(), "git_sha": git_sha(),
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    write_text_atomic(path / META, yaml.safe_dump(meta, sort_keys=False), "the run's record")
    return path
