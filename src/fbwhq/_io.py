"""Bounded reading and atomic writing of files (layer 1: imports only :mod:`fbwhq.errors`).

Every loader of fbwhq reads its input through :func:`read_text_bounded` (regular files only, a
size limit, clear messages for a FIFO, a device, a folder, a symlink loop) and parses TOML with
:func:`parse_toml` (no ``RecursionError`` or ``OverflowError`` escapes); every writer writes with
:func:`atomic_write` (temporary file in the same folder, then ``os.replace``, normal umask
permissions). :func:`check_write_path` validates an output path *before* any work starts.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import stat
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from .errors import FbwhqError

__all__ = ["MAX_INPUT_BYTES", "MAX_TOML_DEPTH", "read_text_bounded", "read_bytes_bounded", "parse_toml",
           "atomic_write", "check_write_path", "check_out_dir", "short", "short_name", "os_error_message",
           "progress_bar", "elapsed_notice"]

#: Largest input file fbwhq reads [bytes] (16 MiB: the biggest bundled file is under 100 KiB).
MAX_INPUT_BYTES = 16 * 2**20
#: Deepest nesting of tables/arrays a TOML input may have (model files need 3).
MAX_TOML_DEPTH = 32
#: Longest value quoted in a message [characters]; longer ones are cut with "...".
MAX_QUOTE = 80


def short(value, limit: int = MAX_QUOTE) -> str:
    """``repr(value)`` cut to ``limit`` characters (messages never echo a 200 KB name)."""
    r = repr(value)
    if len(r) <= limit:
        return r
    tail = f"...({len(r)} chars)"
    return r[: max(limit - len(tail), 1)] + tail


def short_name(name, limit: int = 60) -> str:
    """A name (a key, an input) for a message: as it is, or cut to ``limit`` characters."""
    s = str(name)
    return s if len(s) <= limit else s[: max(limit - 20, 1)] + f"...({len(s)} chars)"


def os_error_message(err: OSError, path=None) -> str:
    """One line for an OSError: the path and the system's reason (no errno numbers)."""
    where = path if path is not None else (err.filename if err.filename is not None else "")
    reason = err.strerror or str(err)
    if err.errno == errno.ENOSPC:
        reason = "no space left on the device"
    elif err.errno in (errno.EACCES, errno.EPERM):
        reason = "permission denied"
    elif err.errno == errno.ENAMETOOLONG:
        reason = "file name too long"
    elif err.errno == errno.ELOOP:
        reason = "too many levels of symbolic links (a symlink loop)"
    return f"{where}: {reason}" if where != "" else reason


def _error(cls, msg):
    return (cls or FbwhqError)(msg)


def read_bytes_bounded(path, max_bytes: int = MAX_INPUT_BYTES, *, error=FbwhqError, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` bytes.

    Refuses (raising ``error``, an :class:`FbwhqError` subclass) a missing path, a folder, a FIFO,
    a device such as ``/dev/zero``, a socket, a symlink loop, a file larger than ``max_bytes`` and
    unreadable files, each with a message naming the path and what is expected. Never blocks on
    a FIFO (it is opened only after ``stat`` says it is a regular file, and with ``O_NONBLOCK``).
    """
    p = os.fspath(path)
    if p == "":
        raise _error(error, f"empty path: expected the path of a {what}")
    try:
        st = os.stat(p)
    except OSError as err:
        if err.errno == errno.ENOENT:
            raise _error(error, f"{p}: no such file") from None
        raise _error(error, os_error_message(err, p)) from None
    except ValueError as err:  # embedded NUL
        raise _error(error, f"{short(p)}: not a usable path ({err})") from None
    kind = _kind(st.st_mode)
    if kind != "regular file":
        raise _error(error, f"{p}: is a {kind}, expected a regular {what}")
    if st.st_size > max_bytes:
        raise _error(error, f"{p}: {st.st_size} bytes, larger than the limit of {max_bytes} bytes for a {what}")
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise _error(error, os_error_message(err, p)) from None
    try:
        if _kind(os.fstat(fd).st_mode) != "regular file":  # swapped between stat and open
            raise _error(error, f"{p}: is not a regular {what}")
        chunks, total = [], 0
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            total += len(b)
            if total > max_bytes:
                raise _error(error, f"{p}: larger than the limit of {max_bytes} bytes for a {what}")
            chunks.append(b)
    except OSError as err:
        raise _error(error, os_error_message(err, p)) from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def read_text_bounded(path, max_bytes: int = MAX_INPUT_BYTES, *, error=FbwhqError, what: str = "file",
                      errors: str = "strict") -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` bytes (see :func:`read_bytes_bounded`)."""
    data = read_bytes_bounded(path, max_bytes, error=error, what=what)
    try:
        return data.decode("utf-8", errors=errors)
    except UnicodeDecodeError as err:
        raise _error(error, f"{os.fspath(path)}: not UTF-8 text (byte {err.start}); expected a {what}") from None


def _kind(mode: int) -> str:
    if stat.S_ISREG(mode):
        return "regular file"
    if stat.S_ISDIR(mode):
        return "directory"
    if stat.S_ISFIFO(mode):
        return "FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    if stat.S_ISSOCK(mode):
        return "socket"
    return "special file"


def _depth(text: str) -> int:
    """Upper bound of the bracket nesting of a TOML text (brackets inside strings count too, so
    this can only over-estimate; the limit is far above what any fbwhq file needs)."""
    depth = best = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            if depth > best:
                best = depth
        elif ch in "]}":
            depth = max(depth - 1, 0)
    return best


def parse_toml(text: str, where: str, *, error=FbwhqError) -> dict:
    """``tomllib.loads`` with bounds: nesting at most :data:`MAX_TOML_DEPTH`, integers that fit a
    float, floats finite; every failure an ``error`` naming ``where``."""
    if _depth(text) > MAX_TOML_DEPTH:
        # dotted keys can also nest; the bracket count is what makes tomllib recurse
        raise _error(error, f"{where}: nesting deeper than {MAX_TOML_DEPTH} levels; expected a flat TOML file")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise _error(error, f"{where}: malformed TOML: {err}") from None
    except (RecursionError, MemoryError):
        raise _error(error, f"{where}: nesting too deep; expected a flat TOML file") from None
    except ValueError as err:  # e.g. an integer past Python's digit limit
        raise _error(error, f"{where}: malformed TOML: {str(err)[:200]}") from None
    bad = _first_bad_number(doc, ())
    if bad is not None:
        path, v = bad
        raise _error(error, f"{where}: {'.'.join(map(str, path)) or 'value'} = {short(v, 40)}: "
                            "expected a finite number of float size (|x| < 1e308)")
    return doc


def _first_bad_number(x, path):
    if isinstance(x, dict):
        for k, v in x.items():
            r = _first_bad_number(v, path + (k,))
            if r is not None:
                return r
    elif isinstance(x, list):
        for i, v in enumerate(x):
            r = _first_bad_number(v, path + (i,))
            if r is not None:
                return r
    elif isinstance(x, bool):
        return None
    elif isinstance(x, int):
        if abs(x) >= 2**1023:
            return path, x
    elif isinstance(x, float) and not math.isfinite(x):
        return path, x
    return None


# --------------------------------------------------------------------------- writing

def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def _usable_path(path, what: str, error) -> Path:
    """``path`` as a Path, refusing an empty or blank one and one with a NUL character."""
    s = os.fspath(path)
    if s == "" or s.strip() == "":
        raise _error(error, f"empty path: expected the path of the {what}")
    if "\0" in s:
        raise _error(error, f"{short(s)}: not a usable path (NUL character)")
    return Path(s)


def check_write_path(path, *, what: str = "output file", error=FbwhqError) -> Path:
    """Validate a file path for writing *before* the work starts; returns it as a Path.

    Refused: ``""``, a path whose folder does not exist or is not a folder, an existing folder,
    an existing non-regular file (``/dev/null``, a FIFO, a device), a name longer than the file
    system allows, a folder or an existing file that cannot be written.
    """
    p = _usable_path(path, what, error)
    parent = p.parent if str(p.parent) != "" else Path(".")
    _check_name(p, what, error)
    if not parent.exists():
        raise _error(error, f"{p}: folder {parent} does not exist; create it first or give another {what}")
    if not parent.is_dir():
        raise _error(error, f"{p}: {parent} is not a folder")
    if os.path.lexists(p):
        if p.is_symlink() and not p.exists():
            raise _error(error, f"{p}: a dangling symbolic link; expected a regular file or a new name")
        try:
            st = os.stat(p)
        except OSError as err:
            raise _error(error, os_error_message(err, p)) from None
        kind = _kind(st.st_mode)
        if kind != "regular file":
            raise _error(error, f"{p}: is a {kind}, expected a regular file (or a new name) for the {what}")
        if not os.access(p, os.W_OK):
            raise _error(error, f"{p}: permission denied (the {what} exists and is not writable)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _error(error, f"{p}: permission denied (cannot write in folder {parent})")
    return p


def check_out_dir(path, *, what: str = "output folder", error=FbwhqError) -> Path:
    """Validate a folder path for writing before the work starts; returns it (a symlink to a folder
    is resolved, so the link is kept and its target written)."""
    p = _usable_path(path, what, error)
    if p.is_symlink():
        if not p.exists():
            raise _error(error, f"{p}: a dangling symbolic link; expected a folder or a new name")
        p = p.resolve()
    p = Path(os.path.abspath(p))
    if p.parent == p:
        raise _error(error, f"{p}: the root folder cannot be the {what}")
    _check_name(p, what, error)
    if p.exists() and not p.is_dir():
        raise _error(error, f"{p}: exists and is not a folder; expected a folder (the {what})")
    parent = p.parent
    if not parent.exists():
        raise _error(error, f"{p}: folder {parent} does not exist; create it first or give another {what}")
    if not parent.is_dir():
        raise _error(error, f"{p}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _error(error, f"{p}: permission denied (cannot write in folder {parent})")
    return p


def _check_name(p: Path, what, error) -> None:
    name = p.name
    try:
        limit = os.pathconf(p.parent if str(p.parent) else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    # the temporary file beside it is ".NAME.tmp-XXXXXXXX": keep room for it
    if len(os.fsencode(name)) + 16 > limit:
        raise _error(error, f"{short(str(p))}: file name of {len(os.fsencode(name))} bytes is too long "
                            f"(at most {limit - 16} bytes)")


def atomic_write(path, text: str | bytes, *, error=FbwhqError) -> Path:
    """Write ``text`` to ``path`` so that a reader never sees a half-written file.

    The text goes to a temporary file ``.NAME.tmp-XXXXXXXX`` in the same folder, is flushed and
    renamed over ``path`` with ``os.replace``. The file gets the permissions a plain ``open``
    would give it (``0666 & ~umask``), or keeps the mode of the file it replaces. On any failure
    (ENOSPC, permission, Ctrl-C) the temporary file is removed and ``path`` is as it was; OS
    errors become ``error`` with one line naming the path.
    """
    path = Path(os.fspath(path))
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode) if path.is_file() else 0o666 & ~_umask()
    except OSError:
        mode = 0o666 & ~_umask()
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.tmp-")
    except OSError as err:
        raise _error(error, os_error_message(err, path)) from None
    try:
        try:
            os.fchmod(fd, mode)
            view = memoryview(data)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as err:
        _unlink(tmp)
        raise _error(error, os_error_message(err, path)) from None
    except BaseException:
        _unlink(tmp)
        raise
    return path


def _unlink(p) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


def progress_bar(label: str, quiet: bool = False, stream=None):
    """``show(k, n)``: a one-line ``label [####....] k/n`` progress bar on ``stream`` (default stderr),
    ended by a newline at ``k >= n``; None when ``quiet`` (the progress callbacks of fbwhq.schedule
    accept None). The one bar of the CLI and the examples."""
    if quiet:
        return None
    import sys

    def show(k, n):
        out = stream or sys.stderr
        w = 30
        f = int(w * k / max(n, 1))
        out.write(f"\r{label} [{'#' * f}{'.' * (w - f)}] {k}/{n}")
        if k >= n:
            out.write("\n")
        out.flush()
    return show


@contextlib.contextmanager
def elapsed_notice(label: str, *, after: float = 1.0, stream=None, show=None):
    """While the block runs, from ``after`` seconds on, ``label ... 3 s`` on stderr, updated every second
    and cleared at the end; only on a terminal (``show`` None) or when asked (``show=True``)."""
    import threading  # noqa: PLC0415

    stream = sys.stderr if stream is None else stream
    if show is None:
        try:
            show = bool(stream.isatty())
        except (AttributeError, ValueError):
            show = False
    if not show:
        yield
        return
    stop = threading.Event()
    t0 = time.monotonic()
    drawn = []

    def run():
        if stop.wait(after):
            return
        while True:
            line = f"\r{label} ... {time.monotonic() - t0:.0f} s"
            stream.write(line)
            stream.flush()
            drawn.append(len(line))
            if stop.wait(1.0):
                return

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join()
        if drawn:
            stream.write("\r" + " " * max(drawn) + "\r")
            stream.flush()
