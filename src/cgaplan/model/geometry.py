"""Cylisphere–sphere distance, eq. 1–10 of the paper (after Perry and Tesar)."""

from __future__ import annotations

import numpy as np


def closest_parameter(p1, p2, p3) -> np.ndarray:
    """Clamped parameter ``t`` of the point P4 on segment P1P2 closest to P3 (eq. 5–6).

    A degenerate segment (P1 == P2) gives ``t = 0``.

    >>> float(closest_parameter([0, 0, 0], [2, 0, 0], [0.5, 1, 0]))
    0.25
    >>> float(closest_parameter([0, 0, 0], [2, 0, 0], [-1, 1, 0]))
    0.0
    """
    p1, p2, p3 = (np.asarray(p, dtype=float) for p in (p1, p2, p3))
    u = p2 - p1
    den = np.sum(u * u, axis=-1)
    num = -np.sum(u * (p1 - p3), axis=-1)  # -(X_t + Y_t + Z_t), eq. 5.2
    t1 = np.divide(num, den, out=np.zeros(np.broadcast(num, den).shape), where=den > 0)
    return np.clip(t1, 0.0, 1.0)


def centre_distance(p1, p2, p3) -> np.ndarray:
    """Zero-radius distance ``D_m`` from segment P1P2 to point P3 (eq. 7 and 9).

    >>> float(centre_distance([0, 0, 0], [2, 0, 0], [0.5, 1, 0]))
    1.0
    >>> float(centre_distance([0, 0, 0], [2, 0, 0], [3, 0, 4]))
    4.123105625617661
    """
    p1, p2, p3 = (np.asarray(p, dtype=float) for p in (p1, p2, p3))
    t = closest_parameter(p1, p2, p3)[..., None]
    p4 = p1 + (p2 - p1) * t
    return np.sqrt(np.sum((p4 - p3) ** 2, axis=-1))


def cylisphere_sphere_distance(p1, p2, link_radius, centre, obstacle_radius) -> np.ndarray:
    """True minimum distance ``D_min = D_m - (R_L + R_O)`` (eq. 10); negative when they overlap.

    >>> float(cylisphere_sphere_distance([0, 0, 0], [2, 0, 0], 0.1, [0.5, 1, 0], 0.2))
    0.7
    """
    return centre_distance(p1, p2, centre) - (np.asarray(link_radius) + np.asarray(obstacle_radius))
