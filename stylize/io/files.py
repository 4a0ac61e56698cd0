"""Files a run reads and writes: atomic writes (write beside the target, then rename, so a
failure never leaves a partial output where the user asked for one), the hidden temporary
files those writes leave while they last (removed on a signal too), the check that no
output replaces an input it should not, and output folders.

Example:

>>> from stylize.io.files import FileUse, check_file_uses, write_text_atomic
>>> photo = write_text_atomic("photo.png", "pixels")  # written beside it, then renamed
>>> check_file_uses([FileUse(photo, "the photo")], [FileUse(photo, "-o")])
Traceback (most recent call last):
...
stylize.base.errors.StylizeError: photo.png: -o would overwrite the photo; name another ...
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ..base.errors import StylizeError

_live_temporaries: set[str] = set()
_live_lock = threading.Lock()


def reserve_temporary(folder: Path, stem: str, suffix: str) -> Path:
    """Create an empty, uniquely named file in ``folder``, with the permissions a plain
    ``open`` would give (0666 less the umask; mkstemp's 0600 would survive the rename).

    The name is recorded before the file exists, so :func:`remove_temporaries` finds it
    whenever a signal stops the run, even before the caller's ``finally`` is reached."""
    _forget_finished()
    for _ in range(100):
        # secrets.token_hex(4) without the secrets module, which loads hashlib and hmac
        name = Path(folder) / f".{stem}.{os.urandom(4).hex()}{suffix}"
        with _live_lock:
            _live_temporaries.add(os.fspath(name))
        try:
            os.close(os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return name
        except FileExistsError:
            with _live_lock:
                _live_temporaries.discard(os.fspath(name))  # someone else's file
            continue
        except OSError as exc:
            with _live_lock:
                _live_temporaries.discard(os.fspath(name))
            raise StylizeError(f"{Path(folder) / (stem + suffix)}: cannot write "
                               f"({exc.strerror or exc})") from None
    raise StylizeError(f"{Path(folder) / (stem + suffix)}: cannot create a temporary file")


def _forget_finished() -> None:
    """Drop the names of temporaries already renamed or removed by their writers (who need
    not say so), so a long-running process keeps only the live ones."""
    with _live_lock:
        done = {name for name in _live_temporaries if not os.path.lexists(name)}
        _live_temporaries.difference_update(done)


def remove_temporaries() -> None:
    """Delete every temporary file this process made and has not yet renamed into place:
    for a run stopped by a signal, which must leave no hidden file beside its outputs."""
    with _live_lock:
        names = list(_live_temporaries)
        _live_temporaries.clear()
    for name in names:
        try:
            os.unlink(name)
        except OSError:
            pass  # renamed into place, or removed by its writer meanwhile


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    temp = reserve_temporary(path.parent if str(path.parent) else Path("."), path.stem,
                             path.suffix)
    try:
        temp.write_bytes(data)
        os.replace(temp, path)
    except OSError as exc:
        raise StylizeError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        if temp.exists():
            temp.unlink()
    return path


def make_folder(path: str | os.PathLike) -> Path:
    """``path`` as a writable folder, made (with its parents) if missing; the error names
    it and says why (a file in the way, no permission)."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise StylizeError(f"{path}: is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StylizeError(f"{path}: cannot make the folder ({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK):
        raise StylizeError(f"{path}: the folder is not writable")
    return folder


# -- outputs against inputs ------------------------------------------------------------------
@dataclass(frozen=True)
class FileUse:
    """A file a run reads or writes: ``role`` is how the message names it (``"-o"``, ``"the
    --control image"``), ``step`` when it happens: a batch reads and writes job by job, and
    within a step every read comes before any write."""

    path: Path
    role: str
    step: int = 0


def file_identity(path: str | os.PathLike) -> tuple:
    """What makes two names the same file: device and inode where it exists (symbolic and
    hard links, ``./a`` and ``a``), else the absolute path with links in it resolved."""
    try:
        info = os.stat(path)
    except OSError:
        return ("path", os.path.realpath(path))
    return ("inode", info.st_dev, info.st_ino)


def check_file_uses(reads: Iterable[FileUse], writes: Iterable[FileUse], *,
                    overwrite: bool = False) -> None:
    """Refuse, before any work, a run that would write one file twice or replace one of its
    own inputs. ``overwrite`` allows replacing an input that has been read by then (a
    read at the same or an earlier step); an input still to be read is never replaced.

    Names are compared as files, not as text (:func:`file_identity`). A rename replaces
    a link rather than the file behind it, but the user named one file twice all the same.
    """
    reads, writes = list(reads), list(writes)
    written: dict[tuple, FileUse] = {}
    for use in writes:
        key = file_identity(use.path)
        if key in written:
            first = written[key]
            names = (f"{first.path} and {use.path}"
                     if os.fspath(first.path) != os.fspath(use.path) else f"{use.path}")
            raise StylizeError(f"{names}: {first.role} and {use.role} both write one file; "
                               f"give each output its own name")
        written[key] = use
    for read in reads:
        write = written.get(file_identity(read.path))
        if write is None:
            continue
        alias = f" ({read.path})" if os.fspath(read.path) != os.fspath(write.path) else ""
        if read.step > write.step:
            raise StylizeError(f"{write.path}: {write.role} would overwrite {read.role}"
                               f"{alias} before it is read; name another output")
        if not overwrite:
            raise StylizeError(f"{write.path}: {write.role} would overwrite {read.role}"
                               f"{alias}; name another output, or pass --overwrite to "
                               f"replace it")
