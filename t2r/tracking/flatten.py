"""Configs and tags made fit for MLflow: flattened, secrets left out, cut to MLflow's limits.

MLflow params are write-once strings (≤ 6000 characters, keys ≤ 250), and one ``log_batch``
call takes at most 100 params, 100 tags and 1000 metrics. A field whose name contains ``key``,
``token``, ``secret``, ``password`` or ``credential`` (anywhere in its dotted path) is never
logged, whatever its value.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Iterable, Iterator, Sequence, TypeVar

T = TypeVar("T")

SECRET_WORDS = ("key", "token", "secret", "password", "passwd", "credential")
MAX_PARAM_VALUE = 6000
MAX_TAG_VALUE = 8000
MAX_KEY = 250
MAX_PARAMS_PER_BATCH = 100
MAX_TAGS_PER_BATCH = 100
MAX_METRICS_PER_BATCH = 1000
_BAD_KEY_CHARS = re.compile(r"[^A-Za-z0-9_\-. /]")


def is_secret(path: str) -> bool:
    """Whether a dotted field path names something that may hold a secret (never logged)."""
    return any(word in part.lower() for part in str(path).split(".") for word in SECRET_WORDS)


def redact(obj: Any) -> Any:
    """``obj`` without the dict entries whose name :func:`is_secret` (recursively)."""
    if isinstance(obj, dict):
        return {k: redact(v) for k, v in obj.items() if not is_secret(str(k))}
    if isinstance(obj, (list, tuple)):
        return [redact(v) for v in obj]
    return obj


def clean_key(key: str) -> str:
    """A valid MLflow param/metric/tag key: unsupported characters → ``_``, at most 250 characters."""
    return _BAD_KEY_CHARS.sub("_", str(key))[:MAX_KEY]


def param_value(value: Any) -> str:
    """A param's string: JSON for lists/dicts, ``str`` otherwise, cut to MLflow's 6000 characters."""
    if isinstance(value, (list, tuple, dict)):
        text = json.dumps(value, sort_keys=True, default=str)
    else:
        text = str(value)
    return text[:MAX_PARAM_VALUE]


def flatten(config: dict[str, Any], prefix: str = "") -> dict[str, str]:
    """Dotted ``section.field`` → string value of every leaf of ``config`` (secrets left out).

    Nested dicts are walked; lists are leaves (their JSON). Empty dicts are leaves (``{}``).
    """
    out: dict[str, str] = {}
    for k, v in config.items():
        path = f"{prefix}{k}"
        if is_secret(path):
            continue
        if isinstance(v, dict) and v:
            out.update(flatten(v, path + "."))
        else:
            out[clean_key(path)] = param_value(redact(v))
    return out


def tag_value(value: Any) -> str:
    """A tag's string, cut to MLflow's 8000 characters."""
    return (value if isinstance(value, str) else param_value(value))[:MAX_TAG_VALUE]


def safe_tags(tags: dict[str, Any]) -> dict[str, str]:
    """Tags with clean keys and values, secrets and ``None`` values left out."""
    return {clean_key(k): tag_value(v) for k, v in tags.items() if v is not None and not is_secret(str(k))}


def finite(value: Any) -> float | None:
    """``value`` as a finite float (bools as 0/1), else None."""
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value)
    return None


def numeric_leaves(obj: Any, prefix: str) -> dict[str, float]:
    """Dotted path → finite number of every numeric leaf of nested dicts (lists and strings skipped)."""
    out: dict[str, float] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not is_secret(str(k)):
                out.update(numeric_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
    else:
        x = finite(obj)
        if x is not None and prefix:
            out[clean_key(prefix)] = x
    return out


def chunks(items: Sequence[T] | Iterable[T], size: int) -> Iterator[list[T]]:
    """Consecutive lists of at most ``size`` items."""
    batch: list[T] = []
    for item in items:
        batch.append(item)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch
