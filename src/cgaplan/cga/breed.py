"""One generation's children in one pass: crossover, mutation and repair, fused.

:func:`breed_reference` chains the numpy operators of :mod:`.operators`;
:func:`breed_fused` computes the same children with a numba kernel that makes
each child in place, without the ``(n, M, N_k)`` temporaries of every step.
Both consume the same draws (:func:`draw_breeding`), and the tests hold the two
within 1e-12: the kernel is the chain to the bit but for eq. 24's weights and
eq. 26's bumps, which it takes by recurrences from knot to knot, a few ulp off
the tanh and the exp (:func:`_tanh_weights`, :func:`_gaussian_bump`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from cgaplan.cga import operators as op
from cgaplan.cga.config import OperatorsConfig
from cgaplan.model.threads import CLAIMED, DONE, fetch_add, run_shared

AMPLITUDES = {"range": 0, "log-uniform": 1, "deviation": 2}
BREED_CHUNK = 4  # pairs a kernel thread claims at a time (:func:`.threads.run_shared`): tens of µs of work
REPAIR_CODES = {"none": 0, "clip": 1, "rescale": 2}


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
    mu, sigma, crossed = op.draw_crossover(rng, n_pairs, m, n_k, ops.p_ci, ops.p_cj, sigma_max)
    knotwise = rng.random(n_pairs) < ops.knotwise_rate
    return BreedDraws(mu, sigma, crossed, knotwise, **op.draw_mutation(rng, n_children, m, ops.mutation_coupled))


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


def pair_slots(take: np.ndarray, n_pairs: int) -> tuple[np.ndarray, np.ndarray]:
    """Each pair's child slots of ``take``, pair by pair (CSR: ``slots[ptr[j]:ptr[j + 1]]``):
    the kernel works pair by pair.

    >>> [a.tolist() for a in pair_slots(np.array([0, -1, 1, -3]), 3)]
    [[0, 1, 2, 3], [0, 2, 3, 4]]
    """
    pair = np.where(take >= 0, take, -1 - take)
    slots = np.argsort(pair, kind="stable").astype(np.int64)
    return slots, np.searchsorted(pair[slots], np.arange(n_pairs + 1)).astype(np.int64)


def breed_fused(pop, dev, err, pa, pb, take, draws: BreedDraws, params: BreedParams, limits,
                out=None, rows=None, slots=None):
    """The children of :func:`breed_reference` (within a few ulp), from one numba kernel.

    With ``out``, child ``t`` is written into its row ``rows[t]`` and ``out`` returned
    (a generation's children go straight into the next population); ``slots`` is
    :func:`pair_slots` of ``take``, where the caller keeps it."""
    take = np.asarray(take, dtype=np.int64)
    if out is None:
        out = np.empty((len(take), pop.shape[1], pop.shape[2]))
        rows = np.arange(len(take), dtype=np.int64)
    slots, slot_ptr = pair_slots(take, len(pa)) if slots is None else slots
    run_shared(_breed, len(pa), BREED_CHUNK, np.ascontiguousarray(pop), np.ascontiguousarray(dev),
               np.ascontiguousarray(err), np.asarray(pa, dtype=np.int64), np.asarray(pb, dtype=np.int64), take,
               slots, slot_ptr, np.asarray(rows, dtype=np.int64), draws, params,
               np.ascontiguousarray(limits[:, 0]), np.ascontiguousarray(limits[:, 1]), out)
    return out


def knotwise_elites_fused(pop, dev, clearance, ranked, firsts, sizes, eps: float, radius: float, out, rows):
    """:func:`.operators.knotwise_elite` of each pool ``ranked[firsts[b]:firsts[b] + sizes[b]]``
    (best first) of ``pop``, into row ``rows[b]`` of ``out``: the same knots, to the bit, for
    finite curves and errors.

    The numpy operator costs a few calls per pool, each on a copy of it; four islands' pools
    took 0.7 ms a generation on a PUMA population of 500, about half an evaluation."""
    _knotwise_elites(np.ascontiguousarray(pop), np.ascontiguousarray(dev), np.ascontiguousarray(clearance),
                     np.asarray(ranked, dtype=np.int64), np.asarray(firsts, dtype=np.int64),
                     np.asarray(sizes, dtype=np.int64), float(eps), float(radius), out,
                     np.asarray(rows, dtype=np.int64), np.empty((2, pop.shape[2])),
                     np.empty(pop.shape[2], dtype=np.int64))  # scratch from here: an np.empty in the kernel compiles
    return out


@njit(cache=True, nogil=True)
def _knotwise_elites(pop, dev, clearance, ranked, firsts, sizes, eps, radius, out, rows, scratch, src):
    # member by member, knots innermost: the curves' memory order (knot by knot it was slower than numpy)
    m = pop.shape[1]
    n_k = pop.shape[2]
    gap = scratch[0]
    low = scratch[1]
    for b in range(firsts.shape[0]):
        best = ranked[firsts[b]]  # the pool's best: the branch every knot stays near
        for i in range(n_k):
            low[i] = np.inf
            src[i] = best  # numpy's argmin of all inf
        for r in range(sizes[b]):
            k = ranked[firsts[b] + r]
            for i in range(n_k):
                gap[i] = 0.0
            for h in range(m):
                for i in range(n_k):
                    g = abs(pop[k, h, i] - pop[best, h, i])
                    gap[i] = g if g > gap[i] else gap[i]
            for i in range(n_k):
                short = eps - clearance[k, i]
                score = dev[k, i] + 1e6 * (short if short > 0.0 else 0.0)
                if gap[i] <= radius and score < low[i]:  # argmin: the first least
                    low[i] = score
                    src[i] = k
        for h in range(m):
            for i in range(n_k):
                out[rows[b], h, i] = pop[src[i], h, i]


def extend_branch(kids, err, picks, u, good_ratio: float = 0.1, err_rows=None, limits=None, outside=None):
    """Continuation: in each picked child, re-grow a badly tracked run of knots from the branch.

    A knot ``b`` is drawn with probability proportional to ``err`` (the first
    parent's error per knot); the nearest knot on either side whose error is below
    ``good_ratio * err[b]`` is the anchor, and the run of bad knots beyond it is
    replaced by a linear extrapolation of the curve at the anchor.  A solution
    branch is continuous, so this puts a tail or a segment that fell into another
    basin back near the branch in one step, which no small bump can.  Works in
    place on ``kids``; ``picks`` are child indices, ``u`` one uniform draw each;
    pick ``s``'s error is row ``err_rows[s]`` of ``err`` (default: ``picks[s]``).

    With ``limits`` (M, 2) and ``outside`` (a boolean per pick), ``outside[s]`` is set to
    whether pick ``s`` then has an angle outside its joint's limits (or a NaN): the children
    a repair has to see.  The extension only moves knots it re-grows, so most need none.
    """
    picks = np.asarray(picks, dtype=np.int64)
    err_rows = picks if err_rows is None else np.asarray(err_rows, dtype=np.int64)
    bounds = np.full((kids.shape[1], 2), [-np.inf, np.inf]) if limits is None else np.asarray(limits, dtype=float)
    flags = np.zeros(len(picks), dtype=np.bool_) if outside is None else outside
    _extend(kids, np.ascontiguousarray(err), picks, err_rows, u, good_ratio,
            np.ascontiguousarray(bounds[:, 0]), np.ascontiguousarray(bounds[:, 1]), flags)
    return kids


@njit(cache=True)
def _extend(kids, err, picks, err_rows, u, good_ratio, lo, hi, outside):
    n_k = kids.shape[2]
    m = kids.shape[1]
    for s in range(picks.shape[0]):
        c = picks[s]
        e = err_rows[s]
        acc = 0.0
        for i in range(n_k):
            acc += err[e, i] + 1e-300
        target = u[s] * acc
        b = 0
        run = err[e, 0] + 1e-300
        while run < target and b < n_k - 1:
            b += 1
            run += err[e, b] + 1e-300
        thr = good_ratio * err[e, b]
        gl = b - 1
        while gl >= 1 and err[e, gl] > thr:
            gl -= 1
        gr = b + 1
        while gr <= n_k - 2 and err[e, gr] > thr:
            gr += 1
        left_ok = gl >= 1
        right_ok = gr <= n_k - 2
        if left_ok and (not right_ok or b - gl <= gr - b):
            g = gl
            i = g + 1
            while i < n_k and (i <= b or err[e, i] > thr):
                for h in range(m):
                    kids[c, h, i] = kids[c, h, g] + (i - g) * (kids[c, h, g] - kids[c, h, g - 1])
                i += 1
        elif right_ok:
            g = gr
            i = g - 1
            while i >= 0 and (i >= b or err[e, i] > thr):
                for h in range(m):
                    kids[c, h, i] = kids[c, h, g] + (g - i) * (kids[c, h, g] - kids[c, h, g + 1])
                i -= 1
        for h in range(m):
            for i in range(n_k):
                if not (lo[h] <= kids[c, h, i] <= hi[h]):  # a NaN too, as the repairs treat it
                    outside[s] = True


@njit(cache=True, nogil=True)
def _blend(w, a, b, second):
    """Eq. 22 (child L) or eq. 23 (child L + 1) at one knot."""
    if second:
        return (1.0 - w) * a + w * b
    return w * a + (1.0 - w) * b


@njit(cache=True, nogil=True)
def _extent(curve):
    """(min, max) of one joint curve."""
    lo = curve[0]
    hi = curve[0]
    for v in curve[1:]:
        if v < lo:
            lo = v
        if v > hi:
            hi = v
    return lo, hi


# knots between exact exponentials in the recurrences of :func:`_tanh_weights` and
# :func:`_gaussian_bump`: their error grows from knot to knot, so it stays small
REANCHOR_KNOTS = 8


@njit(cache=True, nogil=True)
def _tanh_weights(mu, sigma, w, h):
    """Eq. 24 into row ``h`` of ``w``: 0.5 (1 + tanh(z)) = 1 / (1 + exp(-2 z)), z = (i - mu) / sigma.

    exp(-2 z) goes from knot to knot by one product with exp(-2 / sigma), an exact
    exponential every :data:`REANCHOR_KNOTS` knots: one exp where there were a tanh
    per knot, within a few ulp of :func:`.operators.tanh_weights`.
    """
    step = math.exp(-2.0 / sigma)
    e = 0.0
    left = 0  # knots before the next exact exp
    for i in range(w.shape[1]):
        z = (i - mu) / sigma
        # tanh is exactly +-1 in double precision beyond |z| = 19.1
        if z > 20.0:
            w[h, i] = 1.0
            left = 0
        elif z < -20.0:
            w[h, i] = 0.0
            left = 0
        else:
            if left == 0:
                e = math.exp(-2.0 * z)
                left = REANCHOR_KNOTS
            else:
                e *= step
            left -= 1
            w[h, i] = 1.0 / (1.0 + e)


@njit(cache=True, nogil=True)
def _gaussian_bump(mu, sigma, i0, i1, bump):
    """Eq. 26 on knots ``i0 .. i1 - 1`` into ``bump``: M(i) = exp(-(i - mu)^2 / 2 sigma^2).

    From knot to knot M is multiplied by r(i) = M(i + 1) / M(i) = exp(-(2 (i - mu) + 1) / 2 sigma^2),
    and r by exp(-1 / sigma^2); both are exact exponentials every :data:`REANCHOR_KNOTS` knots:
    two exp per that many knots where there was one per knot, within 6e-14 of
    :func:`.operators.gaussian_bumps` (600 random centres and widths of 0.2 to 200 knots,
    N_k 100 and 1000: at most 5.9e-14).
    """
    two_var = 2.0 * sigma * sigma
    step = math.exp(-2.0 / two_var)
    g = 0.0
    r = 0.0
    left = 0
    for i in range(i0, i1):
        if left == 0:
            g = math.exp(-((i - mu) ** 2) / two_var)
            r = math.exp(-(2.0 * (i - mu) + 1.0) / two_var)
            left = REANCHOR_KNOTS
        else:
            g *= r
            r *= step
        left -= 1
        bump[i] = g


@njit(cache=True, nogil=True)
def _breed(state, n_pairs, chunk, pop, dev, err, pa, pb, take, slots, slot_ptr, rows, draws, params, lo, hi, out):
    """The children of every pair, ``chunk`` pairs at a time as this kernel thread claims them
    (:func:`cgaplan.model.threads.run_shared`; returns the count it saw done on leaving):
    pair ``j``'s children are the slots ``slots[slot_ptr[j]:slot_ptr[j + 1]]``, child ``c``
    row ``rows[c]`` of ``out``.

    A pair's crossover weights W (eq. 24, or the knot-wise ones) serve both its children,
    and a coupled mutation's bump all the joints it moves: each is computed once.  All but
    eq. 24's weights and eq. 26's bump (:func:`_tanh_weights`, :func:`_gaussian_bump`, a few
    ulp off) are computed with the same operations as :func:`breed_reference`, to the bit.
    """
    kw, c_mu, c_sigma, crossed = draws.knotwise, draws.c_mu, draws.c_sigma, draws.crossed
    radius = params.knotwise_radius
    m = pop.shape[1]
    n_k = pop.shape[2]
    wts = np.empty((m, n_k))
    raw = np.empty(n_k)
    rng_h = np.empty(m)
    cdf = np.empty(n_k)
    bump = np.empty(n_k)
    while True:
        j0 = fetch_add(state, CLAIMED, chunk)  # the next pairs no thread has claimed
        if j0 >= n_pairs:
            break
        j1 = min(j0 + chunk, n_pairs)
        for j in range(j0, j1):
            if slot_ptr[j] == slot_ptr[j + 1]:
                continue
            ia = pa[j]
            ib = pb[j]
            # --- crossover weights: eq. 24, or knot by knot on E(i) ---
            if kw[j]:
                for i in range(n_k):
                    gap = 0.0
                    for h in range(m):
                        dlt = pop[ia, h, i] - pop[ib, h, i]
                        if abs(dlt) > gap:
                            gap = abs(dlt)
                    raw[i] = 1.0 if (dev[ia, i] <= dev[ib, i] or not gap <= radius) else 0.0
                for i in range(n_k):
                    left = raw[i - 1] if i > 0 else raw[0]
                    right = raw[i + 1] if i < n_k - 1 else raw[n_k - 1]
                    w = 0.25 * left + 0.5 * raw[i] + 0.25 * right
                    for h in range(m):
                        wts[h, i] = w
            else:
                for h in range(m):
                    if crossed[j, h]:
                        _tanh_weights(c_mu[j, h], c_sigma[j, h], wts, h)
                    else:
                        for i in range(n_k):
                            wts[h, i] = 1.0
            for s in range(slot_ptr[j], slot_ptr[j + 1]):
                c = slots[s]
                second = take[c] < 0
                x = out[rows[c]]
                # eq. 22 (first child) or 23 (second)
                for h in range(m):
                    for i in range(n_k):
                        x[h, i] = _blend(wts[h, i], pop[ia, h, i], pop[ib, h, i], second)
                _mutate_repair(x, c, ib if second else ia, err, draws, params, lo, hi, rng_h, cdf, bump)
        fetch_add(state, DONE, j1 - j0)
    return fetch_add(state, DONE, 0)


@njit(cache=True, nogil=True)
def _mutate_repair(x, c, first, err, draws, params, lo, hi, rng_h, cdf, bump):
    """Eq. 25-26 on child ``c`` (``x``, in place; ``first`` its first parent), then the repair."""
    u_centre, jitter, u_sigma, u_mag = draws.u_centre, draws.jitter, draws.u_sigma, draws.u_mag
    u_dir, u_child, u_joint = draws.u_dir, draws.u_child, draws.u_joint
    p_mi, p_mj = params.p_mi, params.p_mj
    s_min, s_max, s_log = params.sigma_min, params.sigma_max, params.sigma_log
    amp_mode, min_amp, weighted, coupled = params.amplitude, params.min_amplitude, params.weighted, params.coupled
    reach, dec_lo, dec_hi, repair = params.reach, params.decade_lo, params.decade_hi, params.repair
    m = x.shape[0]
    n_k = x.shape[1]
    # --- mutation: eq. 25-26 ---
    k_n = 1 if coupled else m
    if amp_mode != 2:  # the step scales with the joints' range (the deviation rule's does not)
        for h in range(m):
            lo_h, hi_h = _extent(x[h])
            rng_h[h] = hi_h - lo_h
        if coupled:
            top = rng_h[0]  # a loop, not rng_h.max(): numba's max costs a second of compile
            for h in range(1, m):
                top = rng_h[h] if rng_h[h] > top else top
            for h in range(m):
                rng_h[h] = top
    if weighted:
        acc = 0.0
        for i in range(n_k):
            acc += err[first, i] + 1e-300
            cdf[i] = acc
        for i in range(n_k):
            cdf[i] /= acc
    for q in range(k_n):
        hq = q  # the joint whose range sets the step (coupled: all share it)
        if weighted:
            cnt = 0
            for i in range(n_k):
                if cdf[i] < u_centre[c, q]:
                    cnt += 1
            knot = min(cnt, n_k - 1)
            mu = min(max(knot + (jitter[c, q] - 0.5), 0.0), n_k - 1.0)
        else:
            mu = u_centre[c, q] * (n_k - 1)
        if s_log and s_max > s_min:
            sigma = math.exp(math.log(s_min) + u_sigma[c, q] * (math.log(s_max) - math.log(s_min)))
        else:
            sigma = s_min + u_sigma[c, q] * (max(s_min, s_max) - s_min)
        u = u_mag[c, q]
        if amp_mode == 0:
            mag = u * rng_h[hq]
        elif amp_mode == 1:
            tp = max(rng_h[hq], min_amp)
            mag = math.exp(math.log(min_amp) + u * (math.log(tp) - math.log(min_amp)))
        else:
            e_mu = err[first, int(np.rint(mu))]
            mag = max(e_mu / reach, min_amp) * 10.0 ** (dec_lo + (dec_hi - dec_lo) * u)
        # beyond 9 sigma the bump is below 3e-18 of d: leave those knots alone
        i0 = max(0, int(math.floor(mu - 9.0 * sigma)))
        i1 = min(n_k, int(math.ceil(mu + 9.0 * sigma)) + 1)
        shaped = False  # the bump's shape, computed for the first joint it moves
        for h in range(m):
            if coupled:
                if q != 0:
                    break
            elif h != q:
                continue
            if not (u_child[c] < p_mi and u_joint[c, h] < p_mj):
                continue
            if coupled:
                d = mag * (2.0 * u_dir[c, h] - 1.0)
            else:
                d = -mag if u_dir[c, h] < 0.5 else mag
            if not shaped:
                _gaussian_bump(mu, sigma, i0, i1, bump)
                shaped = True
            for i in range(i0, i1):
                x[h, i] += d * bump[i]
    # --- keep the joints inside their limits ---
    if repair == 1:
        for h in range(m):
            for i in range(n_k):
                x[h, i] = min(max(x[h, i], lo[h]), hi[h])
    elif repair == 2:
        for h in range(m):
            cmin, cmax = _extent(x[h])
            if cmin < lo[h] or cmax > hi[h]:
                new_lo = min(max(cmin, lo[h]), hi[h])
                new_hi = max(min(cmax, hi[h]), lo[h])
                span = cmax - cmin
                scale = (new_hi - new_lo) / span if span > 0 else 0.0
                for i in range(n_k):
                    v = new_lo + (x[h, i] - cmin) * scale
                    x[h, i] = min(max(v, lo[h]), hi[h])
