"""What a run leaves behind generation by generation: its history, and the progress callback."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from cgaplan.cga.state import SearchState


def history_knots(n_k: int) -> tuple[int, ...]:
    """0-based knots whose angles the history follows: the paper's path points 1, 50 and 100
    of 100 (figures 14, 21, 31, 40), i.e. the first, the middle and the last.

    >>> history_knots(100), history_knots(2)
    ((0, 49, 99), (0, 1))
    """
    return tuple(sorted({0, max(0, round(n_k / 2) - 1), n_k - 1}))


@dataclass
class History:
    """The population's best individual of each generation, generation 0 first."""

    best_fitness: list = field(default_factory=list)
    best_max_deviation: list = field(default_factory=list)
    best_dmin_all: list = field(default_factory=list)
    n_niches: list = field(default_factory=list)
    knot_angles: list = field(default_factory=list)  # (3 knots, M) per generation
    knots: tuple = ()


class Recorder:
    """Appends each evaluated state's best to a :class:`History` and reports it to ``progress``.

    The best of the live population is what elitism keeps, so for a single
    population its fitness never falls; solutions of islands since retired are
    in the run's candidates, not here.
    """

    def __init__(self, n_knots: int, progress: Callable[[int, dict], None] | None = None):
        self.history = History(knots=history_knots(n_knots))
        self.progress = progress

    def record(self, state: SearchState) -> None:
        h = self.history
        i = state.best_leader
        best, v = state.leaders[i], state.leader_values[i]
        h.best_fitness.append(v["fitness"])
        h.best_max_deviation.append(v["max_deviation"])
        h.best_dmin_all.append(v["dmin_all"])
        h.n_niches.append(len(state.islands))
        h.knot_angles.append(state.population[best][:, list(h.knots)].T.copy())
        if self.progress is not None:
            self.progress(state.generation, dict(v))
