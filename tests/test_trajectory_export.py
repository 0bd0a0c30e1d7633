"""Trajectory exports: the CSV layout and the ROS 2 JointTrajectory message layout."""

import json

import numpy as np
import pytest

from cgaplan.outputs.trajectory import duration_msg, joint_trajectory_msg, trajectory_csv
from cgaplan.planner.timing import time_parametrise

NAMES = ["shoulder", "elbow", "wrist"]


@pytest.fixture(scope="module")
def traj():
    u = np.linspace(0.0, 1.0, 12)
    q = np.column_stack([np.sin(2 * u), 0.5 * u**2, -u])
    # knot times with fractions of a second that are not exact in binary
    return time_parametrise(q, knot_times_s=np.linspace(0.0, 2.3, 12) + 1e-3 * u**2)


def test_csv_header_rows_and_full_precision(traj):
    text = trajectory_csv(traj, NAMES)
    lines = text.splitlines()
    assert lines[0] == ("t_s,shoulder_rad,elbow_rad,wrist_rad,shoulder_rad_s,elbow_rad_s,wrist_rad_s,"
                        "shoulder_rad_s2,elbow_rad_s2,wrist_rad_s2")
    assert len(lines) == 1 + len(traj.time_s) and text.endswith("\n")
    table = np.array([[float(c) for c in line.split(",")] for line in lines[1:]])
    # repr round-trips: every number comes back bit for bit
    assert np.array_equal(table[:, 0], traj.time_s)
    assert np.array_equal(table[:, 1:4], traj.positions_rad)
    assert np.array_equal(table[:, 4:7], traj.velocities_rad_s)
    assert np.array_equal(table[:, 7:10], traj.accelerations_rad_s2)


def test_joint_trajectory_msg_round_trips_through_json(traj):
    msg = joint_trajectory_msg(traj, NAMES)
    back = json.loads(json.dumps(msg, allow_nan=False))
    assert back == msg
    assert back["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert back["joint_names"] == NAMES
    assert len(back["points"]) == len(traj.time_s)
    for k, point in enumerate(back["points"]):
        assert set(point) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        assert len(point["positions"]) == len(point["velocities"]) == len(point["accelerations"]) == 3
        assert point["effort"] == []
        assert point["positions"] == traj.positions_rad[k].tolist()
        assert point["velocities"] == traj.velocities_rad_s[k].tolist()
        assert point["accelerations"] == traj.accelerations_rad_s2[k].tolist()
        stamp = point["time_from_start"]
        assert isinstance(stamp["sec"], int) and isinstance(stamp["nanosec"], int)
        assert 0 <= stamp["nanosec"] < 1_000_000_000
        assert abs(stamp["sec"] + stamp["nanosec"] * 1e-9 - traj.time_s[k]) <= 1e-9
    stamps = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"] for p in back["points"]]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_duration_msg_by_hand():
    # builtin_interfaces/Duration: 1.7 s is {sec: 1, nanosec: 7e8}; nanoseconds carry into seconds
    assert duration_msg(1.7) == {"sec": 1, "nanosec": 700_000_000}
    assert duration_msg(0.0) == {"sec": 0, "nanosec": 0}
    assert duration_msg(4.9999999996) == {"sec": 5, "nanosec": 0}
    assert duration_msg(123.000000001) == {"sec": 123, "nanosec": 1}


@pytest.mark.parametrize("names", [["a", "b"], ["a", "a", "b"], ["a", "", "b"], ["a", "b", "c", "d"]])
def test_bad_joint_names(traj, names):
    with pytest.raises(ValueError, match="joint_names"):
        trajectory_csv(traj, names)
    with pytest.raises(ValueError, match="joint_names"):
        joint_trajectory_msg(traj, names)
