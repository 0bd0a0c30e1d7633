"""The archive of a run: distinct solutions, the finder's copies, retired leaders."""

import numpy as np
import pytest

from cgaplan.cga.archive import Archive, comparison_knots, near
from cgaplan.cga.operators import curve_distance


def curve(*levels, n_k=5):
    """A joint path (M, N_k) with each joint constant at its level."""
    return np.repeat(np.array(levels, dtype=float)[:, None], n_k, axis=1)


def vals(fitness, dmin=0.1):
    return {"fitness": fitness, "dmin_all": dmin, "max_deviation": 0.0005, "n_col": 0, "jumps": 0}


@pytest.fixture
def empty():
    return Archive(radius_rad=0.25, knots=np.arange(5))


def test_comparison_knots_are_spread_and_keep_the_ends():
    k = comparison_knots(100)
    assert len(k) == 16 and k[0] == 0 and k[-1] == 99 and np.all(np.diff(k) >= 6)
    assert comparison_knots(7).tolist() == list(range(7))


def test_near_is_the_mean_joint_distance_strictly_below_the_radius():
    a = curve(0.0, 0.0)
    b = curve(0.5, 0.0)  # one joint of two 0.5 away everywhere: mean distance 0.25
    knots = np.arange(5)
    assert curve_distance(a[None], b[None])[0, 0] == 0.25
    assert not near(a, [b], 0.25, knots) and near(a, [b], 0.2500001, knots)
    assert near(a, [curve(3.0, 3.0), b], 0.3, knots) and not near(a, [], 10.0, knots)


def test_near_compares_only_the_given_knots():
    a = curve(0.0)
    b = a.copy()
    b[0, 2] = 5.0  # differs at knot 2 alone
    assert near(a, [b], 0.1, np.array([0, 4])) and not near(a, [b], 0.1, np.arange(5))


def test_a_distinct_solution_is_added_and_dated(empty):
    arch, idx = empty.offer(curve(0.0, 0.0), vals(0.9), 3, finder=None)
    assert idx == 0 and arch.last_new == 3 and len(empty.solutions) == 0  # the old archive is untouched
    arch, idx = arch.offer(curve(1.0, 1.0), vals(0.8), 5, finder=None)
    assert idx == 1 and arch.last_new == 5
    s = arch.solutions[1]
    assert (s.found_generation, s.origin, s.values["fitness"]) == (5, "solution", 0.8)


def test_a_copy_within_the_radius_of_a_known_solution_is_ignored(empty):
    arch, _ = empty.offer(curve(0.0, 0.0), vals(0.9), 3, finder=None)
    same, idx = arch.offer(curve(0.2, 0.0), vals(0.95), 4, finder=None)  # 0.1 away
    assert idx is None and same is arch


def test_the_finder_replaces_its_solution_keeping_when_it_was_found(empty):
    arch, _ = empty.offer(curve(0.0, 0.0), vals(0.9), 3, finder=None)
    arch, _ = arch.offer(curve(2.0, 2.0), vals(0.7), 4, finder=None)
    better, idx = arch.offer(curve(0.1, 0.0), vals(0.95), 8, finder=0)
    assert idx == 0 and better.last_new == 4  # not a new solution
    s = better.solutions[0]
    assert s.found_generation == 3 and s.values["fitness"] == 0.95 and s.joint_path[0, 0] == 0.1
    assert better.solutions[1] is arch.solutions[1]


def test_kept_paths_are_copies(empty):
    path = curve(0.0, 0.0)
    arch, _ = empty.offer(path, vals(0.9), 0, finder=None)
    arch = arch.retire(path, vals(0.4), 1)
    path[:] = 7.0  # the next generation may reuse the memory
    assert arch.solutions[0].joint_path[0, 0] == 0.0 and arch.retired[0].joint_path[0, 0] == 0.0


def test_retired_leaders_are_kept_apart_from_solutions(empty):
    arch, _ = empty.offer(curve(0.0, 0.0), vals(0.9, dmin=0.05), 0, finder=None)
    arch, _ = arch.offer(curve(2.0, 2.0), vals(0.8, dmin=0.2), 0, finder=None)
    arch = arch.retire(curve(-2.0, -2.0), vals(0.99), 6)
    r = arch.retired[0]
    assert (r.origin, r.found_generation) == ("archive", 6)
    assert [p[0, 0] for p in arch.paths()] == [0.0, 2.0, -2.0]
    assert [p[0, 0] for p in arch.solution_paths(excluding=0)] == [2.0]
    # a retired leader is no solution: neither its fitness nor its clearance counts
    assert arch.best_fitness() == 0.9 and arch.safest_clearance_m() == 0.2


def test_an_empty_archive(empty):
    assert empty.best_fitness() == 0.0 and empty.safest_clearance_m() == -np.inf
    assert empty.paths() == [] and empty.last_new is None


def test_a_finder_that_changed_branch_does_not_overwrite_its_solution(empty):
    arch, _ = empty.offer(curve(0.0, 0.0), vals(0.9), 3, finder=None)
    moved, idx = arch.offer(curve(2.0, 2.0), vals(0.95), 8, finder=0)  # its leader is now elsewhere
    assert idx == 1 and [s.joint_path[0, 0] for s in moved.solutions] == [0.0, 2.0] and moved.last_new == 8
    arch2, _ = arch.offer(curve(2.0, 2.0), vals(0.7), 4, finder=None)
    onto, idx = arch2.offer(curve(2.1, 2.0), vals(0.95), 9, finder=0)  # onto another's solution: not its own
    assert idx is None and onto is arch2


def test_add_distinct_is_offer_after_offer():
    """The batched test of :meth:`Archive.add_distinct` keeps what offering the paths one by one keeps."""
    rng = np.random.default_rng(5)
    rejected = 0
    for trial in range(30):
        base = Archive(0.3, np.arange(6))
        for k in range(trial % 4):  # some solutions already there
            base, _ = base.offer(rng.normal(size=(2, 6)) * 0.4, {"fitness": 0.5}, 1, None)
        paths = [rng.normal(size=(2, 6)) * 0.4 for _ in range(1 + trial % 7)]
        # and near copies of some of them and of the solutions: rejected, by an earlier one or the archive
        paths += [q + rng.normal(size=q.shape) * 0.1 for q in paths[:2] + [s.joint_path for s in base.solutions]]
        vals = [{"fitness": float(f)} for f in rng.random(len(paths))]
        one_by_one = base
        for p, v in zip(paths, vals):
            one_by_one, _ = one_by_one.offer(p, v, 7, None)
        batched = base.add_distinct(paths, vals, 7)
        assert [s.values for s in batched.solutions] == [s.values for s in one_by_one.solutions]
        assert all(np.array_equal(a.joint_path, b.joint_path) for a, b in zip(batched.solutions, one_by_one.solutions))
        assert batched.last_new == one_by_one.last_new
        rejected += len(base.solutions) + len(paths) - len(batched.solutions)
    assert rejected > 20  # the test saw both outcomes
    assert Archive(0.3, np.arange(6)).add_distinct([], [], 3).solutions == ()
