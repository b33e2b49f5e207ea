"""Atomic outputs: build in a temporary sibling, rename into place on success."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

from t2r.errors import InputError

#: A folder holding this file was written by t2r and may be replaced by a new run.
MARKER = "report.json"


def check_output_dir(out: str | Path, marker: str = MARKER, what: str = "t2r output") -> Path:
    """Fail fast (InputError) unless ``out`` is absent, empty, or an earlier t2r output (holds ``marker``)."""
    out = Path(out).resolve()
    if out.exists():
        if not out.is_dir():
            raise InputError(f"{out}: output path exists and is not a folder; choose another --out")
        if any(out.iterdir()) and not (out / marker).exists():
            raise InputError(
                f"{out}: folder is not empty and not written by t2r (not a {what} folder); choose another --out"
            )
    return out


@contextlib.contextmanager
def atomic_dir(out: str | Path, marker: str = MARKER) -> Iterator[Path]:
    """Yield a temporary folder next to ``out``; on success it replaces ``out`` atomically.

    An existing ``out`` is replaced only when it is empty or was written by t2r (holds
    ``marker``); otherwise :class:`InputError` is raised so that no user data is lost.
    On any exception the temporary folder is removed and ``out`` is left untouched.
    """
    out = check_output_dir(out, marker)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temp sibling + rename (parents created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` through a temp sibling + rename (parents created)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """Write JSON to ``path`` through a temp file + rename."""
    return write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False, default=str))
