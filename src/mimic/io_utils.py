"""Atomic file output: write to a temporary file beside the target, then rename.

A crash or error never leaves a half-written output, and readers never see a partial file.
Temporary names say who made them (``.NAME.~HOST~PID~random``): the next write of the same
target removes those whose process on this host is gone (a run killed with SIGKILL cleans
nothing up itself). A folder replaces its old self by one atomic exchange of the two names
(``renameat2(RENAME_EXCHANGE)`` on Linux), so no kill leaves the target missing.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from mimic.errors import MimicError, OutputError


def _host() -> str:
    return socket.gethostname().replace("~", "_").replace("/", "_") or "host"


def temp_prefix(target: str | os.PathLike[str]) -> str:
    """Prefix of a temporary name beside ``target``: ``.NAME.~HOST~PID~``."""
    return f".{Path(target).name}.~{_host()}~{os.getpid()}~"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def clean_stale_temps(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files and folders beside ``target`` that a process of this host
    left when it was killed (its PID is gone); return them. Others' are left alone: a live
    process, another host (a shared file system), a name of another form."""
    target = Path(target)
    head = f".{target.name}.~{_host()}~"
    removed: list[Path] = []
    try:
        siblings = list(target.parent.iterdir())
    except OSError:
        return removed
    for p in siblings:
        if not p.name.startswith(head):
            continue
        pid_text = p.name[len(head) :].split("~", 1)[0]
        if not pid_text.isdigit() or _alive(int(pid_text)):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                p.unlink()
        removed.append(p)
    old = target.with_name(f".{target.name}.old")  # the older scheme's moved-aside folder
    if old.is_dir():
        if target.exists():
            shutil.rmtree(old, ignore_errors=True)
        else:  # killed between its two renames: the old output comes back
            with contextlib.suppress(OSError):
                os.replace(old, target)
        removed.append(old)
    return removed


def temp_dir_beside(target: str | os.PathLike[str], tag: str = "") -> Path:
    """A new temporary folder beside ``target`` for parts of it made before it is written
    (a dataset's figures), named as :func:`temp_prefix` names them (``.NAME.~HOST~PID~TAG``), so
    a run killed meanwhile leaves one that the next write of ``target`` removes; the stale ones
    of dead processes go first. Permissions follow the umask."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(target)
    path = Path(tempfile.mkdtemp(prefix=temp_prefix(target) + tag, dir=target.parent))
    apply_umask(path, 0o777)
    return path


#: A full disk, a quota, a file-size limit, a read-only or failing file system.
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


def disk_error(exc: BaseException) -> str | None:
    """The reason when ``exc`` is the file system refusing a write (full, quota, size limit,
    read-only, I/O error; SQLite's "database or disk is full" too), else None."""
    if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
        return exc.strerror or os.strerror(exc.errno or 0)
    if type(exc).__name__ == "OperationalError" and "full" in str(exc):  # sqlite3
        return str(exc)
    return None


@contextlib.contextmanager
def disk_errors_name(target: str | os.PathLike[str]) -> Iterator[None]:
    """Turn a full disk (``disk_error``) inside the block into one OutputError naming
    ``target``."""
    try:
        yield
    except Exception as exc:
        reason = exc.reason if isinstance(exc, DiskFullError) else disk_error(exc)
        if reason is None:
            raise
        raise DiskFullError(target, reason) from None  # the outermost output names itself


class DiskFullError(OutputError):
    """The file system refused to write an output (see ``disk_error``); names the output."""

    def __init__(self, target: str | os.PathLike[str], reason: str) -> None:
        self.target, self.reason = Path(target), reason
        super().__init__(f"{target}: cannot write the output: {reason}; nothing was put in place")


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def exchange(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Swap the names ``a`` and ``b`` in one atomic step (Linux ``renameat2``); False where
    the system or file system cannot (the caller falls back to two renames)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``target`` on success.

    The temporary file keeps the target's suffix (or ``suffix``) so libraries that pick a format
    from the extension still work. On error the temporary file is removed and the target untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(target)
    fd, tmp = tempfile.mkstemp(
        prefix=temp_prefix(target), suffix=suffix or target.suffix, dir=target.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    tmp_path.unlink()  # let the writer create it (some writers refuse an existing file)
    try:
        with disk_errors_name(target):
            yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            if tmp_path.is_dir():
                shutil.rmtree(tmp_path, ignore_errors=True)
            else:
                tmp_path.unlink()


def write_text_atomic(target: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)


def json_text(data: Any) -> str:
    """``data`` as indented JSON text (NaN/inf written as null), as ``write_json_atomic`` writes."""
    return json.dumps(_finite(data), indent=2) + "\n"


def write_json_atomic(target: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as indented JSON to ``target`` atomically (NaN/inf written as null)."""
    write_text_atomic(target, json_text(data))


def _finite(obj: Any) -> Any:
    """Replace non-finite floats by None so the JSON is standard (no NaN/Infinity tokens)."""
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


@contextlib.contextmanager
def atomic_dir(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``target``; on success it replaces ``target``.

    An existing ``target`` is exchanged with the new folder in one step (the old one then
    removed under the temporary name), so a reader, or a kill at any moment, sees either the
    old folder or the complete new one, never none. On error the temporary folder is removed
    and ``target`` is untouched. The caller decides beforehand whether replacing an existing
    folder is allowed.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(target)
    tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(target), dir=target.parent))
    apply_umask(tmp, 0o777)  # mkdtemp makes it 0700: the output respects the umask
    try:
        with disk_errors_name(target):
            yield tmp
        if target.is_dir() and not target.is_symlink() and exchange(tmp, target):
            pass  # tmp now holds the old folder: removed below
        elif target.exists():
            old = target.with_name(f".{target.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def apply_umask(path: Path, mode: int) -> None:
    """Give ``path`` ``mode`` less the umask (mkstemp/mkdtemp create 0600/0700)."""
    with contextlib.suppress(OSError):
        os.chmod(path, mode & ~_umask())


def _check_parent(path: Path, error: type[MimicError] = OutputError) -> None:
    """OutputError unless ``path``'s folder exists or can be made, and is writable."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise error(f"{path}: cannot be written ({parent} is a file, not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise error(f"{path}: cannot be written ({parent} is not writable)")


def starts_as_mimic_json(path: str | os.PathLike[str], fmt: str) -> bool:
    """True when ``path`` begins as mimic's JSON writer begins a file of format ``fmt``
    (``{"format": "mimic-dataset", ...``), even when the rest is missing or damaged: an output
    of mimic's own cut short (by an older version on a full disk, or by hand) is still its own,
    so ``--overwrite`` may replace it."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return (
        re.match(rb'\s*\{\s*"format"\s*:\s*"' + re.escape(fmt.encode()) + rb'"', head) is not None
    )


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """Check before any work that ``path`` can be written as a file: not a folder, its folder
    writable (or creatable). An existing file is replaced atomically when the output is done."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file name for this output")
    _check_parent(path)
    return path


#: The longest name from a spec or config that becomes a file or folder name.
MAX_NAME_CHARS = 100


def path_component_problem(name: str, max_chars: int = MAX_NAME_CHARS) -> str | None:
    """Why ``name`` (from a spec or config) cannot be one file or folder name inside an output
    folder, or None: it must be non-empty, at most :data:`MAX_NAME_CHARS` characters, printable,
    without ``/`` or ``\\``, and not start with ``.`` (``..``, hidden and temporary names) or
    ``-``. So ``OUT / name`` always stays in ``OUT`` (an absolute ``name`` would replace it)."""
    if not name or not name.strip():
        return "is empty"
    if len(name) > max_chars:
        return f"is {len(name)} characters long (at most {max_chars})"
    if "/" in name or "\\" in name:
        return "holds a path separator (it must be one file or folder name, not a path)"
    if not name.isprintable():
        return "holds control characters"
    if name[0] in ".-":
        return f"starts with {name[0]!r} (it must be a plain file or folder name)"
    return None


def check_output_dir(
    path: str | os.PathLike[str],
    *,
    own: Callable[[Path], bool],
    kind: str,
    overwrite: bool | None = None,
    flag: str = "--overwrite",
    inputs: Iterable[str | os.PathLike[str]] = (),
    error: type[MimicError] = OutputError,
) -> Path:
    """Check before any work that the output folder ``path`` may be written.

    An existing ``path`` is only ever replaced when it is this command's own output
    (``own(path)``, e.g. a folder with a mimic dataset.json; an empty folder counts too) and
    never when it is, or holds, one of ``inputs``. ``overwrite``: False refuses an existing
    output of the command until ``flag`` is given; None replaces it without asking (a run
    folder). ``kind`` names the output in the message ("a mimic dataset"); ``error`` is the
    exception raised.
    """
    path = Path(path)
    resolved = path.resolve()
    for inp in inputs:
        src = Path(inp).resolve()
        if resolved == src:
            raise error(f"{path}: is the input {inp}; refusing to replace it")
        if resolved in src.parents:
            raise error(f"{path}: holds the input {inp}; refusing to replace it")
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise error(f"{path}: exists and is not {kind} (a file); refusing to replace it")
        empty = not any(path.iterdir())
        if not empty and not own(path):
            raise error(f"{path}: exists and is not {kind}; refusing to replace it")
        if not empty and overwrite is False:
            raise error(f"{path}: already exists (use {flag} to replace it)")
    _check_parent(path, error)
    return path
