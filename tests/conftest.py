import numpy as np
import pytest

from cgaplan.scenario import load_scenario


@pytest.fixture(scope="session")
def seed_problems():
    """The paper's four cases as compiled problems."""
    out = {}
    for name in ("2r-path1", "2r-path2", "puma-path1", "puma-path2"):
        sc, base = load_scenario(name)
        out[name] = sc.compile(base)
    return out


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def _check_front(problem, res, clearance, abs_m):
    """What a redundant task's plan reports as its front (``PlanResult.front``): non-dominated among the
    valid solutions and complete, sorted by clearance (travel falling with it), the safest at its head and
    the least travel at its tail, with points of the stage's own below the selection's slack; every point
    valid by a fresh assessment, its D_minAll the one ``clearance(joint_path)`` works out independently
    (to ``abs_m``); the selection what the rule picks without those points; the JSON saying the same."""
    from cgaplan.planner.plan import assess, choose
    from cgaplan.planner.redundancy import clearance_slack, joint_travel
    from cgaplan.records import PlanResult

    sols, front = res.solutions, list(res.front)
    valid = [i for i, s in enumerate(sols) if s.criteria.valid]
    d = {i: sols[i].criteria.dmin_all_m for i in valid}
    t = {i: joint_travel(sols[i].joint_path_rad) for i in valid}
    assert front and set(front) <= set(valid)
    for i in front:
        assert not any(d[j] >= d[i] and t[j] <= t[i] and (d[j] > d[i] or t[j] < t[i]) for j in valid)
    for j in set(valid) - set(front):
        assert any(d[i] >= d[j] and t[i] <= t[j] for i in front)
    assert all(d[a] > d[b] and t[a] > t[b] for a, b in zip(front, front[1:]))
    assert d[front[0]] == max(d.values()) and t[front[-1]] == min(t.values())
    # the stage gave more than its two ends, each on the front and below the slack of the best
    extra = [s for s in sols if s.label in ("front", "lightest")]
    assert extra and all(any(s is sols[i] for i in front) for s in extra)
    rc = res.config.redundancy
    top = max(d.values())
    assert all(s.criteria.dmin_all_m < top - clearance_slack(top, rc.clearance_slack_m, rc.clearance_slack_fraction)
               for s in extra)
    for i in front:
        again = assess(problem, sols[i].joint_path_rad).criteria
        assert again.valid and again.dmin_all_m == d[i]
        assert d[i] == pytest.approx(clearance(sols[i].joint_path_rad), abs=abs_m)
    plain = [s for s in sols if s.criteria.valid and s.label not in ("front", "lightest")]
    assert choose(plain, rc) is res.selected and res.selected.label in ("safest", "smoothest")
    data = res.to_json()
    assert [(e["solution"] - 1, e["label"], e["dmin_all_m"], e["joint_travel_rad"]) for e in data["front"]] == [
        (i, sols[i].label, d[i], t[i]) for i in front]
    assert [s["joint_travel_rad"] for s in data["solutions"]] == [joint_travel(s.joint_path_rad) for s in sols]
    assert PlanResult.from_json(data) == res


@pytest.fixture
def check_front():
    return _check_front
