"""The tool's two error types and how a user's text is echoed in a message.

``ConfigError`` is bad input (a preset, an override, a case, a path, a folder): the
command line prints its message as one line on stderr and exits 2. ``WriteError`` is a
write that failed once work was under way (a full disk, a file-size limit, an I/O error,
a read-only or vanished folder): one line, exit 1. This module imports nothing of the
package, so that every other module may import it.
"""

from __future__ import annotations

ECHO_LIMIT = 200  # characters of a user's value echoed in a message


class ConfigError(ValueError):
    """A preset, override, case, path or folder that cannot be used; the message is one
    line for stderr."""


class WriteError(Exception):
    """A file could not be written (``paths.atomic_write`` raises it): the message is one
    line naming the file, what it holds and the OS's reason. The file it was to replace,
    and every other file, is as it was: the temporary file is removed."""


def _printable(text: str) -> str:
    """Control characters (newlines, but also the separators that str.splitlines breaks
    at, such as \\x1e or \\u2028) written as escapes, so that a message stays one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in text)


def echo(value: object, limit: int = ECHO_LIMIT) -> str:
    """``value`` as text for a message: on one line, and cut to ``limit`` characters (with
    the full length said) so that a 100 kB argument is not printed back in full."""
    text = _printable(str(value))
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def one_line(message: str, limit: int = 4 * ECHO_LIMIT) -> str:
    """A whole message on one line, each over-long word cut (the last resort when a
    message was built from a user's value without ``echo``)."""
    words = _printable(message).split(" ")
    text = " ".join(w if len(w) <= 2 * ECHO_LIMIT else echo(w) for w in words)
    return text if len(text) <= limit else echo(text, limit)
