"""What a run has found: its distinct solutions and the leaders of the islands it gave up.

Two joint paths are the same solution when they are closer than ``radius_rad``
(mean joint-angle difference, :func:`cgaplan.cga.operators.curve_distance`)
on a subsample of knots (:func:`comparison_knots`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from cgaplan.cga import operators as op


@dataclass(frozen=True, eq=False)
class Candidate:
    """One distinct solution: a joint path with its objective values."""

    joint_path: np.ndarray  # (M, N_k)
    values: dict
    found_generation: int
    origin: str  # "island" (alive at the end), "solution" or "archive"


def comparison_knots(n_knots: int, at_most: int = 16) -> np.ndarray:
    """The knots on which curves are compared: ``at_most`` spread evenly, ends included.

    Two branches differ everywhere, so a few knots tell them apart as well as all do.

    >>> comparison_knots(100).tolist()[:4], comparison_knots(100).tolist()[-1]
    ([0, 7, 13, 20], 99)
    >>> comparison_knots(5).tolist()
    [0, 1, 2, 3, 4]
    """
    return np.unique(np.linspace(0, n_knots - 1, min(n_knots, at_most)).round().astype(int))


def near(curve: np.ndarray, others: Sequence[np.ndarray], radius_rad: float, knots: np.ndarray) -> bool:
    """Is ``curve`` ``(M, N_k)`` within ``radius_rad`` of any of ``others``, on ``knots``?

    >>> a = np.zeros((2, 3))
    >>> near(a, [a + 0.2, a + 0.5], 0.3, np.arange(3)), near(a, [a + 0.5], 0.3, np.arange(3))
    (True, False)
    """
    if not others:
        return False
    d = op.curve_distance(curve[None][:, :, knots], np.stack(others)[:, :, knots])
    return bool((d < radius_rad).any())


@dataclass(frozen=True, eq=False)
class Archive:
    """The distinct solutions of a run and the archived leaders of retired islands."""

    radius_rad: float
    knots: np.ndarray  # from :func:`comparison_knots`
    solutions: tuple[Candidate, ...] = ()
    retired: tuple[Candidate, ...] = ()
    last_new: int | None = None  # the generation that found the newest distinct solution

    def offer(self, joint_path: np.ndarray, values: dict, generation: int,
              finder: int | None) -> tuple["Archive", int | None]:
        """A solution from an island; returns the archive and the island's solution index.

        ``finder`` is the index of the solution this island found before, if any:
        the new copy replaces it (keeping when it was found), because elitism makes
        an island's leader only ever better, but only while the copy is within
        ``radius_rad`` of it: a leader that changed branch (an island seeded onto
        several, whose fittest changed) would otherwise overwrite a branch found.
        Otherwise the copy is added if it is farther than ``radius_rad`` from every
        solution, and ignored if not.
        """
        path = joint_path.copy()
        if finder is not None and near(joint_path, [self.solutions[finder].joint_path], self.radius_rad, self.knots):
            kept = self.solutions[finder]
            solutions = list(self.solutions)
            solutions[finder] = Candidate(path, dict(values), kept.found_generation, "solution")
            return replace(self, solutions=tuple(solutions)), finder
        if near(joint_path, self.solution_paths(), self.radius_rad, self.knots):
            return self, None
        added = Candidate(path, dict(values), generation, "solution")
        return replace(self, solutions=self.solutions + (added,), last_new=generation), len(self.solutions)

    def add_distinct(self, joint_paths: Sequence[np.ndarray], values: Sequence[dict], generation: int) -> "Archive":
        """The archive with each of ``joint_paths`` (solutions no island owns) added, in order,
        where it is farther than ``radius_rad`` from every solution so far.

        >>> a = Archive(0.3, np.arange(3)).add_distinct([np.zeros((2, 3)), np.full((2, 3), 0.1), np.ones((2, 3))],
        ...                                           [{"fitness": 0.9}] * 3, 4)
        >>> len(a.solutions), a.last_new, float(a.solutions[1].joint_path[0, 0])
        (2, 4, 1.0)
        """
        if not len(joint_paths):
            return self
        # what :meth:`offer` tests path by path, from two distance tables: to the solutions so far,
        # and among the new paths (one added before a path counts as a solution for it)
        new = np.stack(joint_paths)[:, :, self.knots]
        hits: np.ndarray = (op.curve_distance(new, np.stack(self.solution_paths())[:, :, self.knots]) < self.radius_rad
                            if self.solutions else np.zeros((len(new), 0), dtype=bool))
        before = [bool(row.any()) for row in hits]
        among: list[list[bool]] = (op.curve_distance(new, new) < self.radius_rad).tolist()
        added: list[int] = []
        for p in range(len(new)):
            if before[p] or any(among[p][q] for q in added):
                continue
            added.append(p)
        if not added:
            return self
        fresh = tuple(Candidate(joint_paths[p].copy(), dict(values[p]), generation, "solution") for p in added)
        return replace(self, solutions=self.solutions + fresh, last_new=generation)

    def retire(self, joint_path: np.ndarray, values: dict, generation: int) -> "Archive":
        """The archive with the leader of an island given up without a solution."""
        gave_up = Candidate(joint_path.copy(), dict(values), generation, "archive")
        return replace(self, retired=self.retired + (gave_up,))

    def solution_paths(self, excluding: int | None = None) -> list[np.ndarray]:
        """The solutions' joint paths, but for the one at index ``excluding``."""
        return [s.joint_path for j, s in enumerate(self.solutions) if j != excluding]

    def paths(self) -> list[np.ndarray]:
        """Every joint path kept: the solutions, then the retired leaders."""
        return self.solution_paths() + [c.joint_path for c in self.retired]

    def best_fitness(self) -> float:
        """The best fitness among the solutions (0 with none)."""
        return max((s.values["fitness"] for s in self.solutions), default=0.0)

    def safest_clearance_m(self) -> float:
        """The largest D_minAll among the solutions (-inf with none)."""
        return max((s.values["dmin_all"] for s in self.solutions), default=-np.inf)
