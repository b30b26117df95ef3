"""Every path a user gives goes through ``check_path``; every file is written through
``atomic_write``.

``check_path`` turns what the operating system would refuse later (a name longer than the
file system allows, a NUL byte, a file where a folder is needed, a folder it may not
enter) into one-line ``ConfigError`` messages before any work or any write. ``atomic_write``
writes to a temporary name beside the target and renames it over the target at the end, so
a reader never sees half a file; on failure the temporary file, and any parent folders it
made, are removed again, so a failing command leaves the disk as it found it.
"""

from __future__ import annotations

import itertools
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .errors import ConfigError, echo

NAME_MAX = 255  # bytes in one file name (Linux, macOS); os.pathconf refines it
PATH_MAX = 4096
_counter = itertools.count()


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


@contextmanager
def atomic_write(path: str | os.PathLike, what: str = "file") -> Iterator[Path]:
    """``with atomic_write(p) as tmp:`` write ``tmp``; at the end it is renamed to ``p``.
    If the block or the rename fails, the temporary file and any parent folders made for
    it are removed; an OSError becomes a one-line ConfigError."""
    path = check_path(path, what)
    if path.is_dir():
        raise ConfigError(f"cannot write {echo(path)}: it is a folder")
    made = make_folders(path.parent)
    tmp = path.with_name(f".{path.name[:100]}.{os.getpid()}-{next(_counter)}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        remove(tmp)
        remove_folders(made)
        if isinstance(exc, OSError):
            raise ConfigError(f"cannot write {echo(path)}: {exc.strerror or exc}") from None
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through ``atomic_write``."""
    with atomic_write(path) as tmp:
        tmp.write_text(text)
    return Path(path)
