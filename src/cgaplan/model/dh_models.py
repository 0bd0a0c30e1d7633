"""Robots from D-H models given as objects with ``links`` (roboticstoolbox's ``models.DH``).

The model is read by its attributes only (each link's ``alpha``, ``a``, ``d``, ``offset``,
``qlim``; the model's ``mdh``, ``name``, ``tool``), so roboticstoolbox is not imported
here: it stays a test and benchmark dependency.
"""

from __future__ import annotations

import numpy as np

from cgaplan.model.robot import DHRow, Robot


def robot_from_rtb(model, link_radius_m: float = 0.0, tool_m: tuple[float, float, float] | None = None) -> Robot:
    """A Robot with a roboticstoolbox D-H model's rows and limits (``(-pi, pi)`` where it gives none).

    The tracked point is ``tool_m`` in the last frame, or the translation of the model's own
    ``tool`` when it is None (roboticstoolbox's tool rotation does not move that point).

    >>> class Link:  # a planar 2R as roboticstoolbox would give it
    ...     alpha, d, offset, qlim = 0.0, 0.0, 0.0, None
    ...     def __init__(self, a): self.a = a
    >>> class Tool: t = np.zeros(3)
    >>> class Model: name, mdh, links, tool = "2r", False, [Link(1.0), Link(0.5)], Tool()
    >>> from cgaplan.model.kinematics import end_effector
    >>> end_effector(robot_from_rtb(Model()), np.array([[0.0, np.pi / 2]])).round(12).tolist()
    [[1.0, 0.5, 0.0]]
    """
    def limits(qlim) -> tuple[float, float]:
        return (-np.pi, np.pi) if qlim is None else (float(qlim[0]), float(qlim[1]))

    rows = tuple(DHRow(alpha=float(lk.alpha), a=float(lk.a), d=float(lk.d), offset=float(lk.offset),
                       limits=limits(lk.qlim)) for lk in model.links)
    tool = tuple(float(t) for t in (model.tool.t if tool_m is None else tool_m))
    return Robot(name=str(model.name), rows=rows, convention="modified" if model.mdh else "standard",
                 tool=(tool[0], tool[1], tool[2]), link_radius=(float(link_radius_m),))
