"""Every path a user gives goes through ``check_path``; every file is written through
``atomic_write``.

``check_path`` turns what the operating system would refuse later (a name longer than the
file system allows, a NUL byte, a file where a folder is needed, a folder it may not
enter) into one-line ``ConfigError`` messages before any work or any write. ``atomic_write``
writes to a temporary name beside the target and renames it over the target at the end, so
a reader never sees half a file; on failure the temporary file, and any parent folders it
made, are removed again, so a failing command leaves the disk as it found it.

``atomic_write`` is also the one place where a write that fails under way (ENOSPC, EFBIG
under ``ulimit -f``, EIO, EROFS, a claimed folder removed meanwhile) becomes a one-line
``WriteError`` (exit 1) naming the file, what it holds and the OS's reason, whichever
library wrote it (torch, h5py, matplotlib, PIL, plain text): the OSError is found in the
exception's chain, so a writer must write through Python's or the C library's files (a
torch stream loses the reason: ``save_torch`` gives torch a Python file).
"""

from __future__ import annotations

import errno
import itertools
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .errors import ConfigError, WriteError, echo

NAME_MAX = 255  # bytes in one file name (Linux, macOS); os.pathconf refines it
PATH_MAX = 4096
_counter = itertools.count()
_claimed: dict[str, list] = {}  # absolute path of a folder in use -> [its inode, depth]


def _name_max(path: Path) -> int:
    for folder in (path, *path.parents):
        try:
            if folder.is_dir():
                return os.pathconf(folder, "PC_NAME_MAX")
        except (OSError, ValueError):
            break
    return NAME_MAX


def check_path(path: str | os.PathLike, what: str = "path") -> Path:
    """``path`` as a Path, or ConfigError (one line) if the file system cannot take it.
    The path need not exist."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    text = os.fspath(path)
    if not text.strip():
        raise ConfigError(f"the {what} path is empty")
    if "\0" in text:
        raise ConfigError(f"the {what} path {echo(repr(text))} contains a NUL character")
    p = Path(text)
    try:
        encoded = os.fsencode(text)
    except UnicodeError:
        raise ConfigError(f"the {what} path {echo(repr(text))} cannot be encoded for the "
                          f"file system") from None
    if len(encoded) >= PATH_MAX:
        raise ConfigError(f"the {what} path {echo(p)} is too long ({len(encoded)} bytes, "
                          f"the file system takes {PATH_MAX - 1})")
    limit = _name_max(p)
    for part in p.parts:
        if len(os.fsencode(part)) > limit:
            raise ConfigError(f"the {what} path {echo(p)}: a name in it is too long "
                              f"({len(os.fsencode(part))} bytes, the file system takes {limit})")
    try:
        p.stat()
    except FileNotFoundError:
        pass
    except NotADirectoryError:
        raise ConfigError(f"the {what} path {echo(p)} goes through a file as if it were a "
                          f"folder") from None
    except OSError as exc:
        raise ConfigError(f"the {what} path {echo(p)}: {exc.strerror or exc}") from None
    return p


def check_writable(folder: Path, what: str = "folder") -> None:
    """ConfigError (bad input, before any work) unless files can be made in ``folder``, or
    where it is still to be made, in the nearest folder above it that exists."""
    for f in (Path(folder), *Path(folder).parents):
        if f.exists():
            if f.is_dir() and not os.access(f, os.W_OK | os.X_OK):
                raise ConfigError(f"cannot write into the {what} {echo(f)}: it is read-only "
                                  f"or not ours to write")
            return


def make_folders(folder: Path, what: str = "folder") -> list[Path]:
    """Create ``folder`` and its missing parents; returns the folders made, deepest last
    (for ``remove_folders``). ConfigError if they cannot be made."""
    folder = Path(folder)
    missing = []
    for f in (folder, *folder.parents):
        if f.exists() or f == f.parent:
            break
        missing.append(f)
    made = []
    try:
        for f in reversed(missing):
            try:
                f.mkdir()
                made.append(f)
            except FileExistsError:  # made by another process meanwhile: not ours
                pass
    except OSError as exc:
        remove_folders(made)
        raise ConfigError(f"cannot create the {what} {echo(folder)}: "
                          f"{exc.strerror or exc}") from None
    if not folder.is_dir():
        raise ConfigError(f"the {what} {echo(folder)} is a file, not a folder")
    return made


def remove_folders(made: list[Path]) -> None:
    """Remove folders that ``make_folders`` made, deepest first, each only if empty."""
    for f in reversed(made):
        try:
            f.rmdir()
        except OSError:
            break


def remove(path: Path) -> None:
    """Remove a file or a folder tree; what cannot be removed stays."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    except OSError:
        pass


def claimed(folder: Path) -> None:
    """``folder`` is in use by this process (a run folder it writes, a sweep): a write
    into it after it was removed or replaced is a WriteError, not a new folder made in
    its place."""
    key = os.path.abspath(folder)
    if key in _claimed:
        _claimed[key][1] += 1
    else:
        _claimed[key] = [os.stat(folder).st_ino, 1]


def released(folder: Path) -> None:
    key = os.path.abspath(folder)
    _claimed[key][1] -= 1
    if not _claimed[key][1]:
        del _claimed[key]


@contextmanager
def in_use(folder: Path) -> Iterator[Path]:
    """``claimed`` for the block."""
    claimed(folder)
    try:
        yield folder
    finally:
        released(folder)


def _check_claimed(path: Path, what: str) -> None:
    target = os.path.abspath(path)
    for folder, (inode, _) in _claimed.items():
        if target.startswith(folder + os.sep):
            try:
                same = os.stat(folder).st_ino == inode
            except OSError:
                same = False
            if not same:
                raise WriteError(f"cannot write {what} {echo(path)}: its folder {echo(folder)} "
                                 f"is gone (removed or moved while in use)")


def os_error(exc: BaseException) -> OSError | None:
    """The OSError with an errno behind ``exc`` (itself, or what it was raised from or
    while handling), or None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OSError) and exc.errno:
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def write_failure(path: Path, what: str, exc: OSError) -> WriteError:
    """The one-line WriteError for ``exc`` on ``path``."""
    name = errno.errorcode.get(exc.errno, str(exc.errno))
    return WriteError(f"cannot write {what} {echo(path)}: {os.strerror(exc.errno)} ({name})")


def temporary_name(path: Path) -> Path:
    """Where ``atomic_write`` writes ``path`` first: a hidden name beside it that says which
    process wrote it."""
    return path.with_name(f".{path.name[:100]}.{os.getpid()}-{next(_counter)}.tmp")


def remove_temporaries(folder: Path, pid: int) -> list[Path]:
    """Remove the temporary files that process ``pid`` left in ``folder`` and the folders
    in it when it was killed in the middle of a write (the caller knows it is gone)."""
    found = [p for p in Path(folder).rglob(f".*.{pid}-*.tmp") if p.is_file()]
    for p in found:
        remove(p)
    return found


@contextmanager
def atomic_write(path: str | os.PathLike, what: str = "the file") -> Iterator[Path]:
    """``with atomic_write(p, "the checkpoint") as tmp:`` write ``tmp``; at the end it is
    renamed to ``p``. If the block or the rename fails, the temporary file and any parent
    folders made for it are removed, and a failure of the file system (an OSError in the
    exception's chain) becomes a one-line WriteError naming ``what`` was written."""
    path = check_path(path, what.removeprefix("the "))
    if path.is_dir():
        raise ConfigError(f"cannot write {echo(path)}: it is a folder")
    _check_claimed(path, what)
    try:
        made = make_folders(path.parent)
    except ConfigError as exc:
        raise WriteError(str(exc)) from None
    tmp = temporary_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        remove(tmp)
        remove_folders(made)
        cause = os_error(exc) if isinstance(exc, Exception) else None
        if cause is not None:
            raise write_failure(path, what, cause) from None
        raise


def write_text_atomic(path: str | os.PathLike, text: str, what: str = "the file") -> Path:
    """Write ``text`` to ``path`` through ``atomic_write``."""
    with atomic_write(path, what) as tmp:
        tmp.write_text(text)
    return Path(path)


def save_torch(path: str | os.PathLike, obj: Any, what: str) -> Path:
    """``torch.save(obj)`` to ``path`` through ``atomic_write``, into a Python file so that
    a failing write keeps its OS reason (torch's own stream says only 'iostream error')."""
    import torch

    with atomic_write(path, what) as tmp, open(tmp, "wb") as f:
        torch.save(obj, f)
    return Path(path)
