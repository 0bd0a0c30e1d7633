"""One generation's children in one pass: crossover, mutation and repair, fused.

:func:`breed_reference` chains the numpy operators of :mod:`.operators`;
:func:`breed_fused` computes the same children with a numba kernel that makes
each child in place, without the ``(n, M, N_k)`` temporaries of every step.
Both consume the same draws (:func:`draw_breeding`), so a run is the same
whichever is used, and the tests hold the two equal.  :func:`breed_generation`
is the same kernel doing a whole generation's breeding at once, into the rows
of the next population: besides the children, the branch extension of those
picked for it, each block's knot-wise elite and the start pose, which the
chain of :mod:`.offspring` does with numpy around :func:`breed_fused`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from cgaplan.cga import operators as op
from cgaplan.cga.config import OperatorsConfig
from cgaplan.objective.threads import run_chunks

AMPLITUDES = {"range": 0, "log-uniform": 1, "deviation": 2}
REPAIR_CODES = {"none": 0, "clip": 1, "rescale": 2}
EXTEND_GOOD_RATIO = 0.1  # :func:`extend_branch`: an anchor knot's error is below this share of the bad knot's


class BreedParams(NamedTuple):
    """The scalar parameters of crossover, mutation and repair, built once per run from the
    config (:func:`breed_params`); numba reads them as one typed tuple."""

    knotwise_radius: float
    p_mi: float
    p_mj: float
    sigma_min: float
    sigma_max: float
    sigma_log: bool
    amplitude: int  # AMPLITUDES
    min_amplitude: float
    weighted: bool  # bump centres drawn by the error per knot
    coupled: bool
    reach: float
    decade_lo: float
    decade_hi: float
    repair: int  # REPAIR_CODES


class BreedDraws(NamedTuple):
    """All the randomness of one generation's crossover and mutation (:func:`draw_breeding`)."""

    c_mu: np.ndarray
    c_sigma: np.ndarray
    crossed: np.ndarray
    knotwise: np.ndarray
    u_centre: np.ndarray
    jitter: np.ndarray
    u_sigma: np.ndarray
    u_mag: np.ndarray
    u_dir: np.ndarray
    u_child: np.ndarray
    u_joint: np.ndarray

    def mutation(self) -> dict:
        """The mutation draws, as :func:`.operators.mutation_steps` takes them."""
        return {k: getattr(self, k) for k in
                ("u_centre", "jitter", "u_sigma", "u_mag", "u_dir", "u_child", "u_joint")}


def breed_params(ops: OperatorsConfig, sigma_max: float, reach: float, repair: bool = True) -> BreedParams:
    """:class:`BreedParams` from the operators' config; ``repair=False`` leaves the limits to the caller."""
    return BreedParams(
        knotwise_radius=float(ops.knotwise_radius), p_mi=float(ops.p_mi), p_mj=float(ops.p_mj),
        sigma_min=float(ops.mutation_sigma_min), sigma_max=float(sigma_max),
        sigma_log=bool(ops.mutation_sigma_log), amplitude=AMPLITUDES[ops.mutation_amplitude],
        min_amplitude=float(ops.mutation_min_amplitude), weighted=ops.mutation_centre == "deviation",
        coupled=bool(ops.mutation_coupled), reach=float(reach),
        decade_lo=float(ops.mutation_decades[0]), decade_hi=float(ops.mutation_decades[1]),
        repair=REPAIR_CODES[ops.repair] if repair else 0)


def draw_breeding(rng: np.random.Generator, n_pairs: int, n_children: int, m: int, n_k: int,
                  ops: OperatorsConfig, sigma_max: float) -> BreedDraws:
    """All the randomness of one generation's crossover and mutation, drawn up front."""
    return split_draws(rng.random(breeding_draws(n_pairs, n_children, m, ops)), n_pairs, n_children, m, n_k,
                       ops, sigma_max)


def breeding_draws(n_pairs: int, n_children: int, m: int, ops: OperatorsConfig) -> int:
    """How many uniforms :func:`draw_breeding` takes from the generator.

    >>> breeding_draws(2, 3, 4, OperatorsConfig()), breeding_draws(2, 3, 4, OperatorsConfig(mutation_coupled=True))
    (103, 67)
    """
    k = 1 if ops.mutation_coupled else m
    return n_pairs * (3 * m + 2) + n_children * (4 * k + 2 * m + 1)


def split_draws(u: np.ndarray, n_pairs: int, n_children: int, m: int, n_k: int, ops: OperatorsConfig,
                sigma_max: float) -> BreedDraws:
    """:func:`draw_breeding`'s draws from ``u``, the uniforms it takes in one call: the generator
    fills an array in order, so one call gives what its calls one after the other gave
    (:func:`.operators.draw_crossover`, the knot-wise choice, :func:`.operators.draw_mutation`)."""
    k = 1 if ops.mutation_coupled else m
    sizes = [("c_mu", (n_pairs, m)), ("c_sigma", (n_pairs, m)), ("ci", (n_pairs,)), ("cj", (n_pairs, m)),
             ("knotwise", (n_pairs,)), ("u_centre", (n_children, k)), ("jitter", (n_children, k)),
             ("u_sigma", (n_children, k)), ("u_mag", (n_children, k)), ("u_dir", (n_children, m)),
             ("u_child", (n_children,)), ("u_joint", (n_children, m))]
    part, at = {}, 0
    for name, shape in sizes:
        size = math.prod(shape)
        part[name] = u[at:at + size].reshape(shape)
        at += size
    mu = part["c_mu"] * (n_k - 1)
    sigma = 1.0 + part["c_sigma"] * (max(1.0, sigma_max) - 1.0)
    crossed = (part["ci"] < ops.p_ci)[:, None] & (part["cj"] < ops.p_cj)
    knotwise = part["knotwise"] < ops.knotwise_rate
    return BreedDraws(mu, sigma, crossed, knotwise, part["u_centre"], part["jitter"], part["u_sigma"],
                      part["u_mag"], part["u_dir"], part["u_child"], part["u_joint"])


_AMPLITUDE_NAMES = {v: k for k, v in AMPLITUDES.items()}
_REPAIR_NAMES = {v: k for k, v in REPAIR_CODES.items()}


def breed_reference(pop, dev, err, pa, pb, take, draws: BreedDraws, params: BreedParams, limits):
    """Children of pairs ``(pa[j], pb[j])``; child ``t`` of ``take`` is pair ``t``'s first child
    (t >= 0) or pair ``-1 - t``'s second.  Plain numpy: the reference for :func:`breed_fused`.

    ``dev`` is E(i) per individual and knot (the knot-wise crossover compares it);
    ``err`` is what mutation aims at and scales its steps by."""
    c1, c2 = op.apply_crossover(pop[pa], pop[pb], draws.c_mu, draws.c_sigma, draws.crossed)
    kw = draws.knotwise
    if kw.any():
        k1, k2 = op.knotwise_crossover(pop[pa[kw]], pop[pb[kw]], dev[pa[kw]], dev[pb[kw]],
                                       params.knotwise_radius)
        c1[kw], c2[kw] = k1, k2
    kids = np.concatenate([c1, c2[::-1]])[take]
    kid_err = np.concatenate([err[pa], err[pb][::-1]])[take]  # each child's first parent's error
    widths = (params.sigma_min, params.sigma_max, params.sigma_log)
    mu, sigma, d = op.mutation_steps(kids, draws.mutation(), params.p_mi, params.p_mj, widths,
                                     _AMPLITUDE_NAMES[params.amplitude], params.min_amplitude,
                                     kid_err if params.weighted else None, params.coupled,
                                     kid_err, params.reach, (params.decade_lo, params.decade_hi))
    kids = kids + d[..., None] * op.gaussian_bumps(mu, sigma, pop.shape[2])
    return op.REPAIRS[_REPAIR_NAMES[params.repair]](kids, limits) if params.repair else kids


def breed_fused(pop, dev, err, pa, pb, take, draws: BreedDraws, params: BreedParams, limits):
    """The same children as :func:`breed_reference`, from one numba kernel."""
    take = take.astype(np.int64)
    n = len(take)
    out = np.empty((n, pop.shape[1], pop.shape[2]))
    slots, slot_ptr = pair_slots(take, len(pa))
    none = np.zeros(0, dtype=np.int64)
    run_chunks(_breed, len(pa), np.ascontiguousarray(pop), np.ascontiguousarray(dev), np.ascontiguousarray(err),
               np.zeros((0, pop.shape[2])), 0.0, pa.astype(np.int64), pb.astype(np.int64), take, slots, slot_ptr,
               np.arange(n, dtype=np.int64), draws, params, np.ascontiguousarray(limits[:, 0]),
               np.ascontiguousarray(limits[:, 1]), np.full(n, -1, dtype=np.int64), np.zeros(0), EXTEND_GOOD_RATIO,
               none, none, none, none, np.zeros(0), np.zeros(0), out)
    return out


def breed_generation(out, pop, dev, clear, safety: float, pa, pb, take, slots, slot_ptr, rows, draws: BreedDraws,
                     params: BreedParams, lo, hi, pick_of, u_ext, ranked, pool_lo, pool_hi, elite_row, start,
                     decay) -> None:
    """A whole generation's children into rows of ``out``, from one kernel call: crossed, mutated,
    repaired, extended, knot-wise elites and start pose (the kernel's docstring says how), for
    :meth:`cgaplan.cga.offspring.Breeder.next_blocks_fused`.  Every array is C-contiguous, the
    indices int64; ``clear`` is the knots' clearance, ``start`` and ``decay`` empty without a start."""
    run_chunks(_breed, len(pa) + len(elite_row), pop, dev, dev, clear, safety, pa, pb, take, slots, slot_ptr, rows,
               draws, params, lo, hi, pick_of, u_ext, EXTEND_GOOD_RATIO, ranked, pool_lo, pool_hi, elite_row,
               start, decay, out)


def repair_fused(pop: np.ndarray, limits: np.ndarray, repair: str) -> np.ndarray:
    """:data:`.operators.REPAIRS`' ``repair`` of every curve of ``pop`` ``(n, M, N_k)``, from the kernel's
    own repair (the same numbers to the bit); a new array, ``pop`` is left as it was."""
    out = np.array(pop, dtype=float, order="C")
    _repair_rows(out, REPAIR_CODES[repair], np.ascontiguousarray(limits[:, 0], dtype=float),
                 np.ascontiguousarray(limits[:, 1], dtype=float))
    return out


@njit(cache=True, nogil=True)
def _repair_rows(x, repair, lo, hi):
    for r in range(x.shape[0]):
        _repair(x, r, repair, lo, hi)


def pair_slots(take: np.ndarray, n_pairs: int) -> tuple[np.ndarray, np.ndarray]:
    """Each pair's child slots of ``take``, pair by pair (CSR): the kernel works pair by pair.

    >>> [a.tolist() for a in pair_slots(np.array([0, -1, 1, -3, 2]), 3)]
    [[0, 1, 2, 3, 4], [0, 2, 3, 5]]
    """
    pair = np.where(take >= 0, take, -1 - take)
    slots = np.argsort(pair, kind="stable").astype(np.int64)
    slot_ptr = np.searchsorted(pair[slots], np.arange(n_pairs + 1)).astype(np.int64)
    return slots, slot_ptr


def extend_branch(kids, err, picks, u, good_ratio: float = EXTEND_GOOD_RATIO):
    """Continuation: in each picked child, re-grow a badly tracked run of knots from the branch.

    A knot ``b`` is drawn with probability proportional to ``err`` (the first
    parent's error per knot); the nearest knot on either side whose error is below
    ``good_ratio * err[b]`` is the anchor, and the run of bad knots beyond it is
    replaced by a linear extrapolation of the curve at the anchor.  A solution
    branch is continuous, so this puts a tail or a segment that fell into another
    basin back near the branch in one step, which no small bump can.  Works in
    place on ``kids``; ``picks`` are child indices, ``u`` one uniform draw each.
    """
    _extend(kids, np.ascontiguousarray(err), picks.astype(np.int64), u, good_ratio)
    return kids


@njit(cache=True)
def _extend(kids, err, picks, u, good_ratio):
    for s in range(picks.shape[0]):
        c = picks[s]
        _extend_one(kids, c, err, c, u[s], good_ratio)


@njit(cache=True, nogil=True, inline="always")
def _extend_one(kids, c, e, k, u, good_ratio):
    """:func:`extend_branch` on child ``c`` of ``kids``, ``e[k]`` its first parent's error per knot."""
    n_k = kids.shape[2]
    m = kids.shape[1]
    acc = 0.0
    for i in range(n_k):
        acc += e[k, i] + 1e-300
    target = u * acc
    b = 0
    run = e[k, 0] + 1e-300
    while run < target and b < n_k - 1:
        b += 1
        run += e[k, b] + 1e-300
    thr = good_ratio * e[k, b]
    gl = b - 1
    while gl >= 1 and e[k, gl] > thr:
        gl -= 1
    gr = b + 1
    while gr <= n_k - 2 and e[k, gr] > thr:
        gr += 1
    left_ok = gl >= 1
    right_ok = gr <= n_k - 2
    if not left_ok and not right_ok:
        return
    use_left = left_ok and (not right_ok or b - gl <= gr - b)
    if use_left:
        g = gl
        i = g + 1
        while i < n_k and (i <= b or e[k, i] > thr):
            for h in range(m):
                kids[c, h, i] = kids[c, h, g] + (i - g) * (kids[c, h, g] - kids[c, h, g - 1])
            i += 1
    else:
        g = gr
        i = g - 1
        while i >= 0 and (i >= b or e[k, i] > thr):
            for h in range(m):
                kids[c, h, i] = kids[c, h, g] + (g - i) * (kids[c, h, g] - kids[c, h, g + 1])
            i -= 1


@njit(cache=True, inline="always")
def _blend(w, a, b, second):
    """Eq. 22 (child L) or eq. 23 (child L + 1) at one knot."""
    if second:
        return (1.0 - w) * a + w * b
    return w * a + (1.0 - w) * b


@njit(cache=True, inline="always")
def _extent(x, r, h):
    """(min, max) of joint ``h``'s curve in row ``r`` of ``x``, as a loop from its first knot on
    would find them (a later knot replaces the extreme only when strictly beyond it).

    Four running extremes, each from the first knot, over every fourth knot: four short
    dependency chains instead of one long one.  Their extreme is the loop's whatever the
    order, NaNs included (never beyond anything; a NaN first knot stays), but for which of
    -0.0 and 0.0 comes first: a zero extreme is found again by the plain loop.
    """
    n_k = x.shape[2]
    a0 = a1 = a2 = a3 = x[r, h, 0]
    b0 = b1 = b2 = b3 = a0
    i = 1
    while i + 4 <= n_k:
        v0 = x[r, h, i]
        v1 = x[r, h, i + 1]
        v2 = x[r, h, i + 2]
        v3 = x[r, h, i + 3]
        a0 = v0 if v0 < a0 else a0
        a1 = v1 if v1 < a1 else a1
        a2 = v2 if v2 < a2 else a2
        a3 = v3 if v3 < a3 else a3
        b0 = v0 if v0 > b0 else b0
        b1 = v1 if v1 > b1 else b1
        b2 = v2 if v2 > b2 else b2
        b3 = v3 if v3 > b3 else b3
        i += 4
    while i < n_k:
        v0 = x[r, h, i]
        a0 = v0 if v0 < a0 else a0
        b0 = v0 if v0 > b0 else b0
        i += 1
    lo = a0
    lo = a1 if a1 < lo else lo
    lo = a2 if a2 < lo else lo
    lo = a3 if a3 < lo else lo
    hi = b0
    hi = b1 if b1 > hi else hi
    hi = b2 if b2 > hi else hi
    hi = b3 if b3 > hi else hi
    if lo == 0.0 or hi == 0.0:
        lo = x[r, h, 0]
        hi = lo
        for i in range(1, n_k):
            v = x[r, h, i]
            if v < lo:
                lo = v
            if v > hi:
                hi = v
    return lo, hi


@njit(cache=True, inline="always")
def _relu(v):
    """``np.maximum(v, 0.0)``: NaN stays NaN."""
    return v if (v >= 0.0 or v != v) else 0.0


@njit(cache=True, inline="always")
def _hit(u_child, u_joint, c, p_mi, p_mj):
    """Does mutation move any joint of child ``c`` (eq. 25: the child with ``p_mi``, each joint with ``p_mj``)?"""
    if not u_child[c] < p_mi:
        return False
    for h in range(u_joint.shape[1]):
        if u_joint[c, h] < p_mj:
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")  # no zero-division checks: no divisor here can be 0
def _breed(j0, j1, pop, dev, err, clear, safety, pa, pb, take, slots, slot_ptr, rows, draws, params, lo, hi,
           pick_of, u_ext, good_ratio, ranked, pool_lo, pool_hi, elite_row, start, decay, out):
    """Work items ``j0 .. j1 - 1`` (one kernel thread's share,
    :func:`cgaplan.objective.threads.run_chunks`) of one generation's breeding.

    Item ``j`` below ``len(pa)`` is pair ``j``: its children are the slots
    ``slots[slot_ptr[j]:slot_ptr[j + 1]]``, child slot ``c`` going to row ``rows[c]`` of ``out``
    (none where ``rows[c] < 0``: a block's knot-wise elite takes that slot).  Each child is
    crossed, mutated (eq. 25-26) and repaired; where ``pick_of[c] >= 0`` its branch is then
    extended (:func:`extend_branch`) with the uniform ``u_ext[pick_of[c]]`` and repaired again;
    with a ``start`` pose its knot 0 is then restored (:func:`.operators.restore_start`,
    ``decay`` its weights).  Item ``len(pa) + b`` is breeding block ``b``'s knot-wise elite
    (:func:`.operators.knotwise_elite`) from the pool ``ranked[pool_lo[b]:pool_hi[b]]``, into
    row ``elite_row[b]``, its knot 0 restored too.

    The error mutation aims at is ``err``'s row of a child's first parent, or, where ``clear``
    has rows, ``dev + max(safety - clear, 0)`` of it.  A pair's crossover weights W (eq. 24, or
    the knot-wise ones) serve both its children, and a coupled mutation's bump all the joints
    it moves: each is computed once, with the same operations as :func:`breed_reference`, so
    the children are the same to the bit.

    The per-child steps are written out here, not called: numba counts a reference to each
    array an inlined function takes, two atomic operations per array and child, which the
    kernel threads, sharing the arrays, contend for.
    """
    kw, c_mu, c_sigma, crossed = draws.knotwise, draws.c_mu, draws.c_sigma, draws.crossed
    u_centre, jitter, u_sigma, u_mag = draws.u_centre, draws.jitter, draws.u_sigma, draws.u_mag
    u_dir, u_child, u_joint = draws.u_dir, draws.u_child, draws.u_joint
    radius = params.knotwise_radius
    p_mi, p_mj = params.p_mi, params.p_mj
    s_min, s_max, s_log = params.sigma_min, params.sigma_max, params.sigma_log
    amp_mode, min_amp, weighted, coupled = params.amplitude, params.min_amplitude, params.weighted, params.coupled
    reach, dec_lo, dec_hi, repair = params.reach, params.decade_lo, params.decade_hi, params.repair
    aims = weighted or amp_mode == 2  # mutation reads the error
    log_smin, log_smax, log_amp = math.log(s_min), math.log(s_max), math.log(min_amp)
    derived = clear.shape[0] > 0
    restore = start.shape[0] > 0
    n_pairs = pa.shape[0]
    m = pop.shape[1]
    n_k = pop.shape[2]
    k_n = 1 if coupled else m
    wts = np.empty((m, n_k))
    raw = np.empty(n_k)
    rng_h = np.empty(m)
    bump = np.empty(n_k)
    e2 = np.empty((2, n_k))  # the error per knot of a pair's two parents
    src_k = np.empty(n_k, dtype=np.int64)  # a knot-wise elite's source of each knot
    cdf2 = np.empty((2, n_k))  # and its running sum
    for j in range(j0, j1):
        if j >= n_pairs:
            b = j - n_pairs
            _knotwise_elite(pop, dev, clear, safety, ranked, pool_lo[b], pool_hi[b], radius, out, elite_row[b],
                            e2[0], src_k, cdf2[0])
            if restore:
                _restore_start(out, elite_row[b], start, decay, lo, hi)
            continue
        if slot_ptr[j] == slot_ptr[j + 1]:
            continue
        ia = pa[j]
        ib = pb[j]
        # --- crossover weights: eq. 24, or knot by knot on E(i) ---
        if kw[j]:
            # the parents' largest joint gap at each knot, joint by joint (a loop over the knots)
            for i in range(n_k):
                raw[i] = 0.0
            for h in range(m):
                for i in range(n_k):
                    dlt = abs(pop[ia, h, i] - pop[ib, h, i])
                    if dlt > raw[i]:
                        raw[i] = dlt
            for i in range(n_k):
                raw[i] = 1.0 if (dev[ia, i] <= dev[ib, i] or not raw[i] <= radius) else 0.0
            for i in range(n_k):
                left = raw[i - 1] if i > 0 else raw[0]
                right = raw[i + 1] if i < n_k - 1 else raw[n_k - 1]
                w = 0.25 * left + 0.5 * raw[i] + 0.25 * right
                for h in range(m):
                    wts[h, i] = w
        else:
            for h in range(m):
                if not crossed[j, h]:
                    for i in range(n_k):
                        wts[h, i] = 1.0
                    continue
                mu_c = c_mu[j, h]
                sig_c = c_sigma[j, h]
                for i in range(n_k):
                    z = (i - mu_c) / sig_c
                    # tanh is exactly +-1 in double precision beyond |z| = 19.1
                    if z > 20.0:
                        w = 1.0
                    elif z < -20.0:
                        w = 0.0
                    else:
                        w = 0.5 * (1.0 + math.tanh(z))
                    wts[h, i] = w
        # the error rows (and weighted, the cdf) of the pair's parents that its children need: the
        # first parent of a first child is ia, of a second ib; both cdfs in one loop, two chains
        need_e0 = need_e1 = need_c0 = need_c1 = False
        for s in range(slot_ptr[j], slot_ptr[j + 1]):
            c = slots[s]
            if rows[c] < 0:
                continue
            hit = _hit(u_child, u_joint, c, p_mi, p_mj)
            ne = pick_of[c] >= 0 or (aims and hit)
            nc = weighted and hit
            if take[c] < 0:
                need_e1 = need_e1 or ne
                need_c1 = need_c1 or nc
            else:
                need_e0 = need_e0 or ne
                need_c0 = need_c0 or nc
        for f in range(2):
            if need_e1 if f else need_e0:
                k = ib if f else ia
                if derived:  # what mutation aims at (as :meth:`.offspring.Breeder.children`)
                    for i in range(n_k):
                        e2[f, i] = dev[k, i] + _relu(safety - clear[k, i])
                else:
                    for i in range(n_k):
                        e2[f, i] = err[k, i]
        acc0 = acc1 = 0.0
        if need_c0 and need_c1:
            for i in range(n_k):
                acc0 += e2[0, i] + 1e-300
                acc1 += e2[1, i] + 1e-300
                cdf2[0, i] = acc0
                cdf2[1, i] = acc1
        elif need_c0:
            for i in range(n_k):
                acc0 += e2[0, i] + 1e-300
                cdf2[0, i] = acc0
        elif need_c1:
            for i in range(n_k):
                acc1 += e2[1, i] + 1e-300
                cdf2[1, i] = acc1
        for s in range(slot_ptr[j], slot_ptr[j + 1]):
            c = slots[s]
            r = rows[c]
            if r < 0:
                continue
            second = take[c] < 0
            f = 1 if second else 0  # which of e2, cdf2 is the first parent's
            acc = acc1 if second else acc0
            # eq. 22 (first child) or 23 (second)
            for h in range(m):
                for i in range(n_k):
                    out[r, h, i] = _blend(wts[h, i], pop[ia, h, i], pop[ib, h, i], second)
            q_ext = pick_of[c]
            # --- mutation: eq. 25-26 (nothing to compute for a child none of whose joints it moves) ---
            if _hit(u_child, u_joint, c, p_mi, p_mj):
                if amp_mode != 2:  # the step scales with each joint's range
                    for h in range(m):
                        lo_h, hi_h = _extent(out, r, h)
                        rng_h[h] = hi_h - lo_h
                    if coupled:
                        top = rng_h[0]  # a loop, not rng_h.max(): numba's max costs a second of compile
                        for h in range(1, m):
                            top = rng_h[h] if rng_h[h] > top else top
                        for h in range(m):
                            rng_h[h] = top
                for q in range(k_n):
                    if not coupled and not u_joint[c, q] < p_mj:
                        continue  # joint q's own bump, which would move nothing
                    hq = q  # the joint whose range sets the step (coupled: all share it)
                    if weighted:
                        # the knots whose normalised cdf[i] / acc is below the draw: the cdf never falls
                        # (errors are not negative) nor does a correctly rounded division by acc, so
                        # they are a prefix, found by bisection with the same divisions
                        uc = u_centre[c, q]
                        cnt = 0
                        top_i = n_k
                        while cnt < top_i:
                            mid = (cnt + top_i) // 2
                            if cdf2[f, mid] / acc < uc:
                                cnt = mid + 1
                            else:
                                top_i = mid
                        knot = min(cnt, n_k - 1)
                        mu = min(max(knot + (jitter[c, q] - 0.5), 0.0), n_k - 1.0)
                    else:
                        mu = u_centre[c, q] * (n_k - 1)
                    if s_log and s_max > s_min:
                        sigma = math.exp(log_smin + u_sigma[c, q] * (log_smax - log_smin))
                    else:
                        sigma = s_min + u_sigma[c, q] * (max(s_min, s_max) - s_min)
                    u = u_mag[c, q]
                    if amp_mode == 0:
                        mag = u * rng_h[hq]
                    elif amp_mode == 1:
                        tp = max(rng_h[hq], min_amp)
                        mag = math.exp(log_amp + u * (math.log(tp) - log_amp))
                    else:
                        e_mu = e2[f, int(np.rint(mu))]
                        mag = max(e_mu / reach, min_amp) * 10.0 ** (dec_lo + (dec_hi - dec_lo) * u)
                    # beyond 9 sigma the bump is below 3e-18 of d: leave those knots alone (unsigned
                    # knots: no index can be negative, so numba wraps none around)
                    i0 = np.uint64(max(0, int(math.floor(mu - 9.0 * sigma))))
                    i1 = np.uint64(min(n_k, int(math.ceil(mu + 9.0 * sigma)) + 1))
                    shaped = False  # the bump's shape, computed for the first joint it moves
                    for h in range(m):
                        if coupled:
                            if q != 0:
                                break
                        elif h != q:
                            continue
                        if not u_joint[c, h] < p_mj:
                            continue
                        if coupled:
                            d = mag * (2.0 * u_dir[c, h] - 1.0)
                        else:
                            d = -mag if u_dir[c, h] < 0.5 else mag
                        if not shaped:
                            for i in range(i0, i1):
                                bump[i] = math.exp(-((i - mu) ** 2) / (2.0 * sigma * sigma))
                            shaped = True
                        for i in range(i0, i1):
                            out[r, h, i] += d * bump[i]
            # --- keep the joints inside their limits ---
            if repair == 1:
                for h in range(m):
                    for i in range(n_k):
                        out[r, h, i] = min(max(out[r, h, i], lo[h]), hi[h])
            elif repair == 2:
                for h in range(m):
                    cmin, cmax = _extent(out, r, h)
                    if cmin < lo[h] or cmax > hi[h]:
                        new_lo = min(max(cmin, lo[h]), hi[h])
                        new_hi = max(min(cmax, hi[h]), lo[h])
                        span = cmax - cmin
                        scale = (new_hi - new_lo) / span if span > 0 else 0.0
                        for i in range(n_k):
                            v = new_lo + (out[r, h, i] - cmin) * scale
                            out[r, h, i] = min(max(v, lo[h]), hi[h])
            if q_ext >= 0:
                _extend_one(out, r, e2, f, u_ext[q_ext], good_ratio)
                _repair(out, r, repair, lo, hi)
            if restore:
                for h in range(m):
                    dlt = start[h] - out[r, h, 0]
                    for i in range(n_k):
                        out[r, h, i] = min(max(out[r, h, i] + dlt * decay[i], lo[h]), hi[h])
                    out[r, h, 0] = start[h]


@njit(cache=True, nogil=True, inline="always")
def _repair(x, r, repair, lo, hi):
    """Row ``r`` of ``x`` back inside the limits: :data:`REPAIR_CODES`' clip (1) or rescale (2),
    as :data:`.operators.REPAIRS` do; 0 leaves it."""
    m = x.shape[1]
    n_k = x.shape[2]
    if repair == 1:
        for h in range(m):
            for i in range(n_k):
                x[r, h, i] = min(max(x[r, h, i], lo[h]), hi[h])
    elif repair == 2:
        for h in range(m):
            cmin, cmax = _extent(x, r, h)
            if cmin < lo[h] or cmax > hi[h]:
                new_lo = min(max(cmin, lo[h]), hi[h])
                new_hi = max(min(cmax, hi[h]), lo[h])
                span = cmax - cmin
                scale = (new_hi - new_lo) / span if span > 0 else 0.0
                for i in range(n_k):
                    v = new_lo + (x[r, h, i] - cmin) * scale
                    x[r, h, i] = min(max(v, lo[h]), hi[h])


@njit(cache=True, nogil=True, inline="always")
def _restore_start(x, r, start, decay, lo, hi):
    """:func:`.operators.restore_start` on row ``r`` of ``x``, ``decay`` its :func:`.operators.start_decay`."""
    for h in range(x.shape[1]):
        d = start[h] - x[r, h, 0]
        for i in range(x.shape[2]):
            x[r, h, i] = min(max(x[r, h, i] + d * decay[i], lo[h]), hi[h])
        x[r, h, 0] = start[h]


@njit(cache=True, nogil=True, inline="always")
def _knotwise_elite(pop, dev, clear, eps, ranked, p0, p1, radius, out, r, best, src, ok):
    """:func:`.operators.knotwise_elite` of the pool ``ranked[p0:p1]`` (best first) into row ``r`` of ``out``;
    ``best``, ``src`` and ``ok`` are work rows of ``N_k``.

    Member by member, each knot's least score so far: np.argmin's choice, the first of the
    least (or the first NaN), as members come in pool order; a member's row is read along
    its knots, not a knot across the pool's rows.
    """
    m = pop.shape[1]
    n_k = pop.shape[2]
    k0 = ranked[p0]
    for p in range(p0, p1):
        k = ranked[p]
        for i in range(n_k):
            ok[i] = 1.0
        for h in range(m):  # within the radius of the pool's best at every joint
            for i in range(n_k):
                if not abs(pop[k, h, i] - pop[k0, h, i]) <= radius:
                    ok[i] = 0.0
        for i in range(n_k):
            score = dev[k, i] + 1e6 * _relu(eps - clear[k, i]) if ok[i] != 0.0 else np.inf
            if p == p0 or (best[i] == best[i] and (score != score or score < best[i])):
                src[i] = k
                best[i] = score
    for h in range(m):
        for i in range(n_k):
            out[r, h, i] = pop[src[i], h, i]
