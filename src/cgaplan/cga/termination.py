"""The stopping rules of §5, as small objects read on the state just evaluated.

Each rule has a ``name`` (what a run reports as its termination) and
``done(state)``; :class:`AnyOf` stops at the first rule, in order, that is done.
:func:`stopping_rules` composes the configured ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from cgaplan.cga.config import TerminationConfig
from cgaplan.cga.state import SearchState, within_tolerance


class StoppingRule(Protocol):
    @property
    def name(self) -> str: ...

    def done(self, state: SearchState) -> bool: ...


@dataclass(frozen=True)
class MaxGenerations:
    """Stop once ``limit`` generations have been bred."""

    limit: int
    name: str = field(default="max-generations", init=False)

    def done(self, state: SearchState) -> bool:
        return state.generation >= self.limit


@dataclass(frozen=True)
class TargetFitness:
    """Stop when the population's best fitness reaches ``target``."""

    target: float
    name: str = field(default="target-fitness", init=False)

    def done(self, state: SearchState) -> bool:
        return state.best_fitness[-1] >= self.target


@dataclass(frozen=True)
class Stall:
    """Stop when the best so far gained less than ``threshold`` in the last ``window`` generations.

    The best so far includes the solutions of retired islands.  With
    ``needs_solution`` (islands) a run that has none yet goes on searching.
    """

    window: int
    threshold: float
    needs_solution: bool
    name: str = field(default="stall", init=False)

    def done(self, state: SearchState) -> bool:
        if state.generation < self.window or (self.needs_solution and not state.archive.solutions):
            return False
        trace = state.best_so_far
        return trace[-1] - trace[-1 - self.window] < self.threshold


def safer_pending(state: SearchState, tolerance_m: float, watch_m: float, needs_clearance: bool) -> bool:
    """Is a leader within ``watch_m`` of the path, not yet a solution, but clearer of the
    obstacles (D_minAll) than the safest solution?  Then it may yet become a safer one."""
    safest = state.archive.safest_clearance_m()
    return any(v["max_deviation"] <= watch_m and v["dmin_all"] > safest
               and not within_tolerance(v, tolerance_m, needs_clearance) for v in state.leader_values)


@dataclass(frozen=True)
class ToleranceExplored:
    """Stop when there is a solution, the search has explored, and no safer one is pending.

    Explored: ``explore_rounds`` islands born after the newest solution have retired
    (a full round of fresh islands found nothing new; 0 for a single population).
    """

    tolerance_m: float
    watch_m: float
    needs_clearance: bool
    explore_rounds: int
    name: str = field(default="tolerance", init=False)

    def done(self, state: SearchState) -> bool:
        return bool(state.archive.solutions) and state.fresh_retired >= self.explore_rounds and \
            not safer_pending(state, self.tolerance_m, self.watch_m, self.needs_clearance)


@dataclass(frozen=True)
class SeedsSettled:
    """On a redundant task: stop when there is a solution and the best so far gained less than
    ``threshold`` in the last ``window`` generations (a short window).

    The solutions of a redundant task are a continuum, so "nothing new" (:class:`ToleranceExplored`)
    never holds there: fresh islands keep finding distinct points of it.  Nor need the run
    search it: the planner's redundancy stage (:mod:`cgaplan.planner.redundancy`) takes the
    leaders near the path only as seeds, projects them onto the task and searches the
    self-motion for clearance itself.  Once a leader is a solution and the best has settled,
    more generations only polish what the stage redoes.  (Waiting for every leader to come
    near the path as well kept runs to the generation cap: a recycled island far from it
    keeps making slow progress, and never a seed the stage needs.)
    """

    window: int
    threshold: float
    name: str = field(default="seeds-settled", init=False)

    def done(self, state: SearchState) -> bool:
        if state.generation < self.window or not state.archive.solutions:
            return False
        trace = state.best_so_far
        return trace[-1] - trace[-1 - self.window] < self.threshold


@dataclass(frozen=True)
class AnyOf:
    """Stop when any of ``rules`` is done; the first of them in order names the termination."""

    rules: tuple[StoppingRule, ...]

    def done(self, state: SearchState) -> bool:
        return self.reason(state) is not None

    def reason(self, state: SearchState) -> str | None:
        return next((r.name for r in self.rules if r.done(state)), None)


def stopping_rules(cfg: TerminationConfig, tolerance_m: float, watch_m: float, explore_rounds: int,
                   stall_needs_solution: bool, redundant: bool = False) -> AnyOf:
    """The rules of a run, in the order they are checked: with ``early_stop``, tolerance,
    target fitness, maximum generations and stall, then on a ``redundant`` task (one whose
    spare joints the planner spends, :func:`cgaplan.model.problem.is_redundant`) the settled
    seeds; without ``early_stop``, the maximum generations alone."""
    limit = MaxGenerations(cfg.max_generations)
    if not cfg.early_stop:
        return AnyOf((limit,))
    rules: tuple[StoppingRule, ...] = (
        ToleranceExplored(tolerance_m, watch_m, cfg.stop_needs_clearance, explore_rounds),
        TargetFitness(cfg.target_fitness),
        limit,
        Stall(cfg.stall_window, cfg.stall_threshold, stall_needs_solution),
    )
    if redundant:
        rules += (SeedsSettled(cfg.seeds_settled_window, cfg.stall_threshold),)
    return AnyOf(rules)
