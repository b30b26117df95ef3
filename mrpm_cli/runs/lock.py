"""One writer per folder: an OS file lock that the kernel lets go of when its holder dies.

``with hold(folder):`` takes an exclusive ``flock`` on ``folder/.mrpm-lock`` for the
block and writes who holds it (pid, host, start, command) into that file. A second
writer gets ``FolderBusy`` (a ConfigError: one line, exit 2) naming the holder; with
``wait=True`` it waits for the holder to end instead. The kernel releases the lock when
the holding process ends in any way (SIGKILL, a segfault, the OOM killer), so there is
never a stale claim to clear by hand. Within one process ``hold`` nests: a block that
holds a folder may call code that holds it again.

Readers (evaluate, plot, replay, diagnose) take no lock and never wait: every file is
written to a temporary name and renamed over the old one (``paths.atomic_write``), so a
reader sees the last complete file of each, that is the last complete generation.
"""

from __future__ import annotations

import fcntl
import functools
import json
import os
import socket
import sys
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterator

from ..errors import ConfigError, echo
from ..paths import in_use, make_folders, remove_folders, remove_temporaries

LOCK = ".mrpm-lock"
_held: dict[str, list] = {}  # real path of a held folder -> [descriptor, depth]


class FolderBusy(ConfigError):
    """Another process writes into the folder (the message names it)."""


@contextmanager
def hold(folder: str | os.PathLike, wait: bool = False, what: str = "run folder"
         ) -> Iterator[Path]:
    """Hold ``folder`` (made if missing, and removed again if it is still empty at the
    end) for the block; ``FolderBusy`` if another process holds it and not ``wait``."""
    folder = Path(folder)
    key = os.path.realpath(folder)
    if key in _held:
        _held[key][1] += 1
        try:
            yield folder
        finally:
            _held[key][1] -= 1
        return
    made = make_folders(folder, what)
    try:
        fd, previous = _acquire(folder, wait, what)
    except BaseException:
        remove_folders(made)
        raise
    if previous is not None:  # its holder died (one that lets go removes the file) ...
        remove_temporaries(folder, previous["pid"])  # ... maybe in the middle of a write
    _held[key] = [fd, 1]
    try:
        with in_use(folder):
            yield folder
    finally:
        del _held[key]
        try:
            os.unlink(folder / LOCK)  # while still held: see _acquire
        except OSError:
            pass
        os.close(fd)
        remove_folders(made)


def holds_run_folder(function):
    """``@holds_run_folder`` on ``f(cfg, run_dir, ...)``: every call holds ``run_dir``."""
    @functools.wraps(function)
    def held(cfg, run_dir, *args, **kwargs):
        with hold(run_dir):
            return function(cfg, run_dir, *args, **kwargs)
    return held


def _acquire(folder: Path, wait: bool, what: str) -> tuple[int, dict | None]:
    """The locked descriptor of ``folder/LOCK`` and what a dead holder wrote in it."""
    path = folder / LOCK
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except FileNotFoundError:  # a holder we waited for removed the folder it had made
            make_folders(folder, what)
            continue
        except OSError as exc:
            raise ConfigError(f"cannot write into the {what} {echo(folder)}: "
                              f"{exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise FolderBusy(f"the {what} {echo(folder)} is in use: {holder} writes into "
                             f"it; wait for it to end or stop it") from None
        except BaseException:
            os.close(fd)
            raise
        # A holder removes the file as it lets go: if it did so while we waited, our lock
        # is on a removed file, and the one to lock is the file there now.
        try:
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    previous = _read(fd)
    _describe(fd)
    return fd, previous


def _describe(fd: int) -> None:
    """Write who holds the lock into the lock file (best effort: the lock holds anyway)."""
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
          "command": " ".join(["mrpm", *sys.argv[1:]])[:300]}
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
    except OSError:
        pass


def _read(fd: int) -> dict | None:
    """What a holder wrote into the lock file, or None."""
    try:
        me = json.loads(os.pread(fd, 4096, 0))
        return me if isinstance(me, dict) and isinstance(me.get("pid"), int) else None
    except (OSError, ValueError):
        return None


def _holder(fd: int) -> str:
    """Who holds the lock, as a message says it."""
    me = _read(fd)
    if me is None:
        return "another process"
    return (f"{echo(me.get('command'))} (pid {me['pid']} on host "
            f"{echo(me.get('host'), 80)}, started {me.get('started')})")

