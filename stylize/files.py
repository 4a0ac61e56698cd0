"""Atomic file writes: write beside the target, then rename, so a failure never leaves a
partial output where the user asked for one."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import StylizeError


def reserve_temporary(folder: Path, stem: str, suffix: str) -> Path:
    """Create an empty, uniquely named file in ``folder``, with the permissions a plain
    ``open`` would give (0666 less the umask; mkstemp's 0600 would survive the rename)."""
    for _ in range(100):
        # secrets.token_hex(4) without the secrets module, which loads hashlib and hmac
        name = Path(folder) / f".{stem}.{os.urandom(4).hex()}{suffix}"
        try:
            os.close(os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return name
        except FileExistsError:
            continue
        except OSError as exc:
            raise StylizeError(f"{Path(folder) / (stem + suffix)}: cannot write "
                               f"({exc.strerror or exc})") from None
    raise StylizeError(f"{Path(folder) / (stem + suffix)}: cannot create a temporary file")


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    path = Path(path)
    temp = reserve_temporary(path.parent if str(path.parent) else Path("."), path.stem,
                             path.suffix)
    try:
        temp.write_text(text, encoding="utf-8")
        os.replace(temp, path)
    except OSError as exc:
        raise StylizeError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        if temp.exists():
            temp.unlink()
    return path
