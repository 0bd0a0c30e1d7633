"""The CGA loop (§4 steps 1–7): a strategy steps the state until a stopping rule is done.

With ``niches = 1`` the strategy is the paper's generational CGA with elitism
and extinction/immigration (:mod:`.single`); with more, the population is
split into islands that each run that CGA and are recycled to find several
solution branches (:mod:`.islands`).  The stopping rules are in
:mod:`.termination`, what was found in :mod:`.archive`, the history in
:mod:`.recorder`.  Ctrl-C ends a run with the last state evaluated.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from cgaplan.cga.archive import Archive, Candidate, comparison_knots
from cgaplan.cga.config import PlannerConfig
from cgaplan.cga.continuation import make_continuation
from cgaplan.cga.islands import Islands, layout
from cgaplan.cga.offspring import make_breeder
from cgaplan.cga.recorder import History, Recorder, history_knots
from cgaplan.cga.single import SinglePopulation
from cgaplan.cga.state import SearchState, within_tolerance
from cgaplan.cga.termination import AnyOf, stopping_rules
from cgaplan.model.problem import Problem
from cgaplan.objective.objective import Objective
from cgaplan.objective.reference import Evaluation

__all__ = ["CGA", "Candidate", "History", "RunResult", "Strategy", "history_knots", "result", "within_tolerance"]


class Strategy(Protocol):
    def start(self) -> SearchState: ...

    def step(self, state: SearchState) -> SearchState: ...


@dataclass
class RunResult:
    termination: str
    generations: int
    wall_time_s: float
    candidates: list
    history: History
    population_best: Candidate


def result(state: SearchState, termination: str, history: History, wall_time_s: float) -> RunResult:
    """What a run returns from its last state: the solutions, the leaders of the islands
    alive at the end (but those whose solution is already there, as its latest copy),
    then the archived leaders of islands given up."""
    pop, gen = state.population, state.generation
    alive = [Candidate(pop[k].copy(), dict(v), gen, "island") for k, v in zip(state.leaders, state.leader_values)]
    best = max(alive, key=lambda c: c.values["fitness"])
    alive = [c for c, isl in zip(alive, state.islands) if isl.solution is None]
    return RunResult(termination=termination, generations=gen, wall_time_s=wall_time_s,
                     candidates=[*state.archive.solutions, *alive, *state.archive.retired],
                     history=history, population_best=best)


class CGA:
    """One run of the CGA on ``problem``: ``CGA(problem, config, rng).run()``.

    ``evaluate`` replaces the objective (a population to its :class:`Evaluation`);
    ``progress(generation, best_values)`` is called after each evaluation.
    """

    def __init__(self, problem: Problem, config: PlannerConfig, rng: np.random.Generator,
                 evaluate: Callable[[np.ndarray], Evaluation] | None = None,
                 progress: Callable[[int, dict], None] | None = None):
        evaluate = evaluate or Objective(problem, config.objective.jump_penalty, config.kernel)
        self.n_knots = problem.n_knots
        self.progress = progress
        breeder = make_breeder(problem, config)
        archive = Archive(config.islands.niche_radius, comparison_knots(problem.n_knots))
        tolerance, clearance = problem.tolerance, config.termination.stop_needs_clearance
        n_p = config.operators.population
        islands = layout(n_p, config.islands.niches)
        multi = len(islands) > 1
        seeding = make_continuation(problem, config.islands.continuation_share, config.kernel)
        self.strategy: Strategy
        if multi:
            self.strategy = Islands(breeder, rng, evaluate, n_p, islands, archive, config.islands.niche_patience,
                                    tolerance, clearance, seeding)
        else:
            self.strategy = SinglePopulation(breeder, rng, evaluate, n_p, archive, tolerance, clearance,
                                             config.operators.immigration_window,
                                             config.operators.immigration_threshold, seeding)
        self.termination: AnyOf = stopping_rules(
            config.termination, tolerance, config.islands.watch_factor * tolerance,
            explore_rounds=config.islands.explore_rounds * len(islands) if multi else 0, stall_needs_solution=multi,
            # the redundancy stage after the run needs seeds near the path, not the run's best of a continuum
            redundant=config.redundancy.applies_to(problem))

    def run(self) -> RunResult:
        t0 = time.perf_counter()
        recorder = Recorder(self.n_knots, self.progress)
        state = self.strategy.start()
        try:
            recorder.record(state)
            while (reason := self.termination.reason(state)) is None:
                state = self.strategy.step(state)
                recorder.record(state)
        except KeyboardInterrupt:
            reason = "interrupted"
        return result(state, reason, recorder.history, time.perf_counter() - t0)
