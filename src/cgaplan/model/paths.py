"""Desired Cartesian paths: the paper's paths 1 and 2, explicit points, CSV files; knot counts."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def knots_from_rate(duration_s: float, update_rate_hz: float) -> int:
    """N_k = T_t * P_ur, eq. 11 (rounded to the nearest whole knot).

    >>> knots_from_rate(3.0, 36.0)   # the paper's PUMA example
    108
    """
    return int(round(duration_s * update_rate_hz))


def seed_path_1(n_knots: int, z: float = 0.0) -> np.ndarray:
    """Path 1 (eq. 27, digest item 2): x from 0.1 to 0.1 + pi/8, y = 0.25 + 0.25 sin(8 (x - x0)).

    >>> seed_path_1(3)[:, :2].round(6).tolist()
    [[0.1, 0.25], [0.29635, 0.5], [0.492699, 0.25]]
    """
    x0 = 0.1
    x = x0 + (math.pi / 8) * np.arange(n_knots) / (n_knots - 1)
    y = 0.25 + 0.25 * np.sin(8 * (x - x0))
    return np.column_stack([x, y, np.full(n_knots, z)])


def seed_path_2(n_knots: int, z: float = 0.0) -> np.ndarray:
    """Path 2 (eq. 28): x from 0.2 to 0.4, y = x; z = 0 (2R) or 0.25 (PUMA).

    >>> seed_path_2(3, z=0.25).round(6).tolist()
    [[0.2, 0.2, 0.25], [0.3, 0.3, 0.25], [0.4, 0.4, 0.25]]
    """
    x = 0.2 + 0.2 * np.arange(n_knots) / (n_knots - 1)
    return np.column_stack([x, x, np.full(n_knots, z)])


SEED_PATHS = {"seed-path-1": seed_path_1, "seed-path-2": seed_path_2}


def resample(points: np.ndarray, n_knots: int) -> np.ndarray:
    """Sample a polyline uniformly by arc length at ``n_knots`` points, end points kept.

    >>> resample(np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1, 0]]), 5)[:, :2].tolist()
    [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.5], [1.0, 1.0]]
    """
    points = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0.0:
        return np.repeat(points[:1], n_knots, axis=0)
    target = np.linspace(0.0, s[-1], n_knots)
    return np.column_stack([np.interp(target, s, points[:, k]) for k in range(points.shape[1])])


ECHO_CHARS = 40  # at most this much of a bad CSV cell is quoted back


def short_echo(text: str, limit: int = ECHO_CHARS) -> str:
    r"""``text`` cut to ``limit`` characters, anything unprintable shown as ``?``: safe to quote in an error.

    An error that quoted a whole line would let a scenario print the first line of any file
    (``csv: /etc/shadow``); a short, printable echo still shows what was wrong.

    >>> short_echo("x\x1b[2J" + "y" * 50, limit=8)
    'x?[2Jyyy...'
    """
    clean = "".join(c if c.isprintable() else "?" for c in text[:limit])
    return clean + ("..." if len(text) > limit else "")


def read_csv_points(path: Path) -> np.ndarray:
    """Points from a CSV file: one point a row, 2 or 3 numbers; a header row is allowed.

    Errors name the file and the line; of the line itself only the first bad cell is
    quoted, shortened by :func:`short_echo`.
    """
    rows: list[list[float]] = []
    first_line = 0
    try:
        with open(path, encoding="utf-8") as fh:
            for n, line in enumerate(fh, start=1):
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                cells = [c.strip() for c in line.split(",")]
                if not all(_is_number(c) for c in cells):
                    if rows or n > 1:
                        bad = next(c for c in cells if not _is_number(c))
                        raise ValueError(f"{str(path)!r} line {n}: not a number: {short_echo(bad)!r}")
                    continue  # the header
                if rows and len(cells) != len(rows[0]):
                    raise ValueError(f"{str(path)!r} line {n}: {len(cells)} values, but line "
                                     f"{first_line} has {len(rows[0])}")
                first_line = first_line or n
                rows.append([float(c) for c in cells])
    except UnicodeDecodeError:
        raise ValueError(f"{str(path)!r} is not UTF-8 text") from None
    if not rows:
        raise ValueError(f"{str(path)!r}: no points")
    return np.array(rows, dtype=float)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True
