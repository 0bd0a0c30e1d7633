"""Output files are written whole or not at all: write to a temporary file, then rename."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp makes the file private (0600); give it the usual mode under the umask
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def finite_or_none(data):
    """JSON has no infinity: D_minAll with no obstacles (inf) is written as null."""
    if isinstance(data, float):
        return data if np.isfinite(data) else None
    if isinstance(data, dict):
        return {k: finite_or_none(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite_or_none(v) for v in data]
    return data


def to_json_text(data) -> str:
    return json.dumps(finite_or_none(data), indent=2, default=_default, allow_nan=False) + "\n"


def write_json(target: str, data) -> None:
    """Write JSON to a file (atomically) or to standard output for ``-``."""
    text = to_json_text(data)
    if target == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        atomic_write_text(target, text)


def trajectory_csv(joint_path_rad: np.ndarray, times: np.ndarray | None, names: list[str]) -> str:
    """Joint trajectory ``(N_k, M)`` as CSV: one row per knot, ``knot, t_s, <joint>_rad...``."""
    n_k = joint_path_rad.shape[0]
    t = times if times is not None else np.arange(n_k, dtype=float)
    head = ["knot", "t_s" if times is not None else "t_index"] + [f"{n}_rad" for n in names]
    lines = [",".join(head)]
    for i in range(n_k):
        lines.append(",".join([str(i + 1), repr(float(t[i]))] + [repr(float(v)) for v in joint_path_rad[i]]))
    return "\n".join(lines) + "\n"
