"""Output files are written whole or not at all: write to a temporary file, then rename.

The checkers :func:`check_output_file` and :func:`check_output_dir` are called by
the commands before any planning, so a run is not lost to an output path that
cannot be written: each raises :class:`OutputPathError` with one line naming
the option.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np


class OutputPathError(ValueError):
    """An output path that cannot be written; the message is one line naming the option."""


def _nearest_existing(path: Path) -> Path:
    """``path`` itself or its closest ancestor that exists (``.`` for a relative path with none)."""
    for p in (path, *path.parents):
        if os.path.lexists(p):
            return p
    return Path(".")


def _probe_folder(option: str, folder: Path) -> None:
    """Create and remove a temporary file in ``folder``: the only test of writability that also
    holds for root, for read-only mounts and for ACLs (``os.access`` answers yes to root)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".cgaplan-probe-", suffix=".tmp")
    except OSError as exc:
        raise OutputPathError(f"{option}: cannot write in {str(folder)!r}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(tmp)


def _check_creatable(option: str, target: Path) -> None:
    """The folders above ``target`` exist or can be made, and the deepest existing one is writable."""
    anchor = _nearest_existing(target.parent)
    if not anchor.is_dir():
        raise OutputPathError(f"{option}: cannot write below {str(anchor)!r}: it is not a folder")
    _probe_folder(option, anchor)


def check_output_file(option: str, path: str | Path) -> None:
    """Raise :class:`OutputPathError` unless ``path`` can be written as a file by :func:`atomic_write_bytes`.

    An existing folder, device or pipe is refused (the rename would replace a device such as
    ``/dev/null`` with a regular file); missing folders above it are fine, they are made.

    >>> check_output_file("--json", "")
    Traceback (most recent call last):
    ...
    cgaplan.outputs.io.OutputPathError: --json: the path is empty
    """
    if str(path) == "":
        raise OutputPathError(f"{option}: the path is empty")
    target = Path(path)
    if target.is_dir():
        raise OutputPathError(f"{option}: {str(target)!r} is a folder, not a file")
    if target.exists() and not target.is_file():
        raise OutputPathError(f"{option}: {str(target)!r} is not a regular file")
    _check_creatable(option, target)


def check_output_dir(option: str, path: str | Path) -> None:
    """Raise :class:`OutputPathError` unless ``path`` is, or can be made, a writable folder.

    >>> check_output_dir("--plots", "")
    Traceback (most recent call last):
    ...
    cgaplan.outputs.io.OutputPathError: --plots: the path is empty
    """
    if str(path) == "":
        raise OutputPathError(f"{option}: the path is empty")
    target = Path(path)
    if target.is_dir():
        _probe_folder(option, target)
        return
    if os.path.lexists(target):
        raise OutputPathError(f"{option}: {str(target)!r} exists and is not a folder")
    _check_creatable(option, target)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all: a temporary file beside it, flushed to disk,
    then renamed over it (a crash or Ctrl-C leaves the old file or none, never half of one)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            # without it a power loss after the rename can leave an empty file under the new name
            os.fsync(fh.fileno())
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


def positions_csv(joint_path_rad: np.ndarray, names: list[str]) -> str:
    """An untimed joint path ``(N_k, M)`` as CSV: one row per path point, ``knot, <joint>_rad...``.

    ``knot`` is the 1-based path point, not a time: a path without a duration,
    tool speed or joint limits has none (a timed one is written by
    :func:`cgaplan.outputs.trajectory.trajectory_csv`).

    >>> print(positions_csv(np.array([[0.0, 0.5], [0.25, 1.0]]), ["q1", "q2"]), end="")
    knot,q1_rad,q2_rad
    1,0.0,0.5
    2,0.25,1.0
    """
    lines = [",".join(["knot"] + [f"{n}_rad" for n in names])]
    for i, q in enumerate(np.asarray(joint_path_rad, dtype=float), start=1):
        lines.append(",".join([str(i)] + [repr(float(v)) for v in q]))
    return "\n".join(lines) + "\n"
