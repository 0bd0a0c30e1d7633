"""The paper's CGA as printed (§4): one generational population with elitism, extinction and immigration."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cgaplan.cga.archive import Archive
from cgaplan.cga.continuation import Continuation
from cgaplan.cga.offspring import Breeder
from cgaplan.cga.state import Island, PopulationBuffers, SearchState, Trace, settle
from cgaplan.objective.reference import Evaluation


def stagnant(best_fitness: Trace, generation: int, window: int, threshold: float) -> bool:
    """The paper's extinction trigger: at every ``window``-th generation, the best fitness
    gained less than ``threshold`` over the last ``window`` generations.

    >>> stagnant(Trace.of([0.5, 0.504, 0.505]), 2, 2, 0.01)  # gained 0.005 in 2 generations
    True
    >>> stagnant(Trace.of([0.5, 0.6, 0.605]), 2, 2, 0.01)  # gained 0.105
    False
    >>> stagnant(Trace.of([0.5, 0.504, 0.505, 0.505]), 3, 2, 0.01)  # not a multiple of the window
    False
    """
    return generation >= window and generation % window == 0 and \
        best_fitness[-1] - best_fitness[-1 - window] < threshold


@dataclass(frozen=True, eq=False)
class SinglePopulation:
    """One population over all ``population`` individuals (one island)."""

    breeder: Breeder
    rng: np.random.Generator
    evaluate: Callable[[np.ndarray], Evaluation]
    population: int
    archive: Archive  # the empty archive the run starts with
    tolerance_m: float
    needs_clearance: bool
    immigration_window: int
    immigration_threshold: float
    continuation: Continuation | None = None  # seeds a share of the first population on the task
    buffers: PopulationBuffers = field(default_factory=PopulationBuffers, repr=False)  # to breed into

    def start(self) -> SearchState:
        """Step 1 and 2: a random population, evaluated."""
        pop = self.breeder.immigrants(self.rng, self.population)
        if self.continuation is not None:
            self.continuation.seed(pop, [(0, self.population)])
        return self._settle(0, pop, (Island(0, self.population, 0),), self.archive, None)

    def step(self, state: SearchState) -> SearchState:
        """Steps 3–7 once: elites and children; on stagnation, extinction and immigration."""
        pop = state.population
        new = self.buffers.like(pop)  # every row is written by next_blocks
        # bred even when extinction replaces them: the random draws stay in the order runs were recorded with
        self.breeder.next_blocks(self.rng, pop, state.evaluation, [(0, self.population)], new)
        if stagnant(state.best_fitness, state.generation, self.immigration_window, self.immigration_threshold):
            new = self.extinction(pop[state.leaders[0]], state.evaluation.point_deviation[state.leaders[0]])
        return self._settle(state.generation + 1, new, state.islands, state.archive, state)

    def extinction(self, best: np.ndarray, deviation: np.ndarray) -> np.ndarray:
        """The best kept, the rest half immigrants and half mutated copies of it (§4)."""
        n_new = self.population - 1
        n_imm = n_new // 2
        mutated = self.breeder.mutants(self.rng, best, deviation, n_new - n_imm)
        return np.concatenate([best[None], self.breeder.immigrants(self.rng, n_imm), mutated])

    def _settle(self, generation: int, pop: np.ndarray, islands: tuple[Island, ...], archive: Archive,
                before: SearchState | None) -> SearchState:
        return settle(generation, pop, self.evaluate(pop), islands, archive, before, 0, self.tolerance_m,
                      self.needs_clearance)
