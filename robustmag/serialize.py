"""JSON conversion and atomic file writing, shared by every layer (one converter)."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_folder", "atomic_write_bytes", "atomic_write_text", "jsonable"]


def jsonable(obj: Any, *, nonfinite: str = "null") -> Any:
    """A JSON-serialisable copy of ``obj`` (dicts, sequences, numpy arrays and scalars).

    Complex arrays become ``{"re": [...], "im": [...]}``. Non-finite floats become ``None``
    (``nonfinite="null"``, strict JSON) or stay floats (``nonfinite="keep"``; Python's json then
    writes ``Infinity``/``NaN``).
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v, nonfinite=nonfinite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, nonfinite=nonfinite) for v in obj]
    if isinstance(obj, np.ndarray):
        if np.iscomplexobj(obj):
            return {"re": jsonable(obj.real, nonfinite=nonfinite),
                    "im": jsonable(obj.imag, nonfinite=nonfinite)}
        return jsonable(obj.tolist(), nonfinite=nonfinite)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) or nonfinite == "keep" else None
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": float(obj.real), "im": float(obj.imag)}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def read_json_file(path: str | Path, what: str, field: str) -> Any:
    """The JSON document of the file ``path``; InputError naming ``what`` (e.g. "design file")
    and ``field`` if it does not exist or is not valid JSON."""
    import json

    from .errors import InputError
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{what} {str(p)!r} does not exist", field)
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} {p}: invalid JSON ({exc})", field) from None


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: a reader sees the old file or the new one, never half.

    The file gets the permissions the process umask gives a new file (not mkstemp's 0600).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:   # name the folder and the reason, not the temporary file
        raise _folder_error(exc, path.parent) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _folder_error(exc: OSError, folder: Path) -> OSError:
    """The same OSError type, saying which folder cannot be written and why (one line)."""
    return type(exc)(exc.errno, f"cannot write into folder {str(folder)!r}: {exc.strerror or exc}")


#: Files whose presence marks a folder as a report folder that :func:`atomic_folder` may replace.
REPORT_MARKERS = ("results.json", "report.md")


@contextlib.contextmanager
def atomic_folder(path: str | Path, *, markers=REPORT_MARKERS) -> Iterator[Path]:
    """Write a whole folder atomically: yield a temporary sibling folder, then swap it in.

    On normal exit the old ``path`` (if any) is renamed away, the new folder renamed to ``path``
    and the old one removed, so ``path`` is always either the complete old folder or the complete
    new one, and no stale file of an earlier run survives. On an exception (KeyboardInterrupt
    too) the temporary folder is removed and ``path`` is left as it was (also when the exception
    comes between the two renames). The new folder gets the umask's permissions (not mkdtemp's
    0700).

    An existing ``path`` is replaced only if it is empty or holds one of ``markers`` (a report
    folder): any other folder raises :class:`FileExistsError`, so that ``-o .`` or ``-o ~`` can
    never replace a folder of the user's files.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FileExistsError(17, f"output folder {str(path)!r} exists and is not a folder")
    if path.is_dir():
        resolved = path.resolve()
        cwd = Path.cwd().resolve()
        if resolved == cwd or resolved in cwd.parents:
            raise FileExistsError(17, f"output folder {str(path)!r} is (or contains) the current "
                                      "folder; choose a new folder")
        if any(path.iterdir()) and not any((path / m).is_file() for m in markers):
            raise FileExistsError(17, f"output folder {str(path)!r} exists and is not a report "
                                      f"folder (no {' or '.join(markers)}); choose a new or empty "
                                      "folder")
    parent = path.parent
    parent.mkdir(parents=True, exist_ok=True)
    try:
        tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp"))
    except OSError as exc:
        raise _folder_error(exc, parent) from None
    old = tmp.with_name(tmp.name[:-len(".tmp")] + ".old")
    moved = False
    try:
        os.chmod(tmp, 0o777 & ~_umask())      # mkdtemp makes it 0700
        yield tmp
        if path.is_dir():
            os.replace(path, old)
            moved = True
        os.replace(tmp, path)
    except BaseException:
        if moved and not path.exists():       # interrupted between the two renames: restore
            os.replace(old, path)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if moved:
        shutil.rmtree(old, ignore_errors=True)
