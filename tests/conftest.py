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
