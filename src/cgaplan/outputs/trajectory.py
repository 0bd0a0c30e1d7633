"""A timed trajectory as text a controller or a ROS 2 stack can load (no file I/O here).

Write the results with :func:`cgaplan.outputs.io.atomic_write_text` (CSV) or
:func:`cgaplan.outputs.io.write_json` (the message dict).
"""

from __future__ import annotations

from typing import Any

from cgaplan.planner.timing import Trajectory


def _checked_names(traj: Trajectory, joint_names: list[str]) -> list[str]:
    names = [str(n) for n in joint_names]
    m = traj.positions_rad.shape[1]
    if len(names) != m or len(set(names)) != m or any(not n for n in names):
        raise ValueError(f"joint_names: give {m} distinct non-empty names, one per joint, not {joint_names!r}")
    return names


def trajectory_csv(traj: Trajectory, joint_names: list[str]) -> str:
    """One row per knot: ``t_s``, then each joint's position, velocity and acceleration.

    Header ``t_s,<j>_rad...,<j>_rad_s...,<j>_rad_s2...`` over the joint names
    ``<j>`` in order: the unit suffix says which quantity a column is, as the
    knot CSV's ``<j>_rad`` columns do.  Numbers are written with ``repr`` (full
    float precision, read back exactly).
    """
    names = _checked_names(traj, joint_names)
    head = (["t_s"] + [f"{n}_rad" for n in names] + [f"{n}_rad_s" for n in names]
            + [f"{n}_rad_s2" for n in names])
    lines = [",".join(head)]
    for t, q, qd, qdd in zip(traj.time_s, traj.positions_rad, traj.velocities_rad_s, traj.accelerations_rad_s2):
        lines.append(",".join(repr(float(v)) for v in [t, *q, *qd, *qdd]))
    return "\n".join(lines) + "\n"


def duration_msg(time_s: float) -> dict[str, int]:
    """A ``builtin_interfaces/msg/Duration``: whole seconds and nanoseconds in [0, 1e9), to the nearest ns.

    >>> duration_msg(1.7), duration_msg(2.9999999999)
    ({'sec': 1, 'nanosec': 700000000}, {'sec': 3, 'nanosec': 0})
    """
    sec, nanosec = divmod(int(round(time_s * 1e9)), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def joint_trajectory_msg(traj: Trajectory, joint_names: list[str]) -> dict[str, Any]:
    """The trajectory laid out as a ROS 2 ``trajectory_msgs/msg/JointTrajectory``.

    Fields as in the message definitions: ``header`` (``std_msgs/Header``: a zero
    ``stamp``, meaning "start on receipt", and an empty ``frame_id``),
    ``joint_names``, and one ``JointTrajectoryPoint`` per knot with
    ``positions``/``velocities``/``accelerations`` (rad, rad/s, rad/s^2), an empty
    ``effort`` (not commanded) and ``time_from_start`` as a
    ``builtin_interfaces/Duration`` (``sec``, ``nanosec``).  Only plain
    ints, floats, strings, lists and dicts: it goes through ``json`` as is.
    """
    names = _checked_names(traj, joint_names)
    points = [
        {"positions": [float(v) for v in q], "velocities": [float(v) for v in qd],
         "accelerations": [float(v) for v in qdd], "effort": [], "time_from_start": duration_msg(float(t))}
        for t, q, qd, qdd in zip(traj.time_s, traj.positions_rad, traj.velocities_rad_s, traj.accelerations_rad_s2)
    ]
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": names, "points": points}
