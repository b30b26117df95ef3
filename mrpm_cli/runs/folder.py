"""Creating and recognising run folders."""

from __future__ import annotations

import json
import math
import os
import shlex
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import yaml

from ..config import Config, ConfigError, to_yaml

RUNS_ENV = "MRPM_RUNS_DIR"


def runs_dir() -> Path:
    """The default parent of run folders: $MRPM_RUNS_DIR, else ./runs."""
    return Path(os.environ.get(RUNS_ENV, "runs"))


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


def write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def prepare_run_folder(path: Path, cfg: Config, kind: str) -> Path:
    """Create ``path`` with config.yaml, command.txt and meta.yaml (version, git SHA)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create run folder {path}: {exc.strerror}") from None
    write_text_atomic(path / "config.yaml", to_yaml(cfg))
    write_text_atomic(path / "command.txt", shown_command(sys.argv[1:]) + "\n")
    meta = {"kind": kind, "mrpm_version": package_version(), "git_sha": git_sha(),
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    write_text_atomic(path / "meta.yaml", yaml.safe_dump(meta, sort_keys=False))
    return path
