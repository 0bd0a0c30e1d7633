"""CGA operators of §4 as pure, vectorised functions.

Every function takes whole arrays (a population is ``(N_p, M, N_k)``: N_p
individuals, M joint curves, N_k knots) and, where it is random, an explicit
``numpy.random.Generator``.  Knots are 0-based here: the paper's ``i`` is
``i + 1``.
"""

from __future__ import annotations

import numpy as np


# --- initialisation (step 1) -------------------------------------------------
def tanh_curves(theta_initial, theta_final, mu, sigma, n_knots: int) -> np.ndarray:
    """Eq. 21: ``theta_i + (theta_f - theta_i) * 0.5 * (1 + tanh((i - mu) / sigma))``.

    Arguments broadcast to ``(..., M)``; the result is ``(..., M, N_k)``.

    >>> tanh_curves(0.0, 2.0, 1.0, 1.0, 3).round(6).tolist()
    [0.238406, 1.0, 1.761594]
    """
    i = np.arange(n_knots)
    th0, th1, mu, sigma = (np.asarray(v, dtype=float)[..., None] for v in
                           (theta_initial, theta_final, mu, sigma))
    return th0 + (th1 - th0) * 0.5 * (1.0 + np.tanh((i - mu) / sigma))


def gaussian_curves(theta_initial, theta_final, amplitude, mu, sigma, n_knots: int) -> np.ndarray:
    """Eq. 20: a straight line from ``theta_i`` to ``theta_f`` plus ``A exp(-(i - mu)^2 / 2 sigma^2)``.

    >>> gaussian_curves(0.0, 2.0, 1.0, 1.0, 1.0, 3).round(6).tolist()
    [0.606531, 2.0, 2.606531]
    """
    i = np.arange(n_knots)
    th0, th1, amp, mu, sigma = (np.asarray(v, dtype=float)[..., None] for v in
                                (theta_initial, theta_final, amplitude, mu, sigma))
    return th0 + (th1 - th0) / (n_knots - 1) * i + amp * np.exp(-((i - mu) ** 2) / (2 * sigma**2))


def random_curves(rng: np.random.Generator, n: int, limits: np.ndarray, n_knots: int,
                  kind: str = "tanh", sigma_max: float | None = None,
                  theta_initial: np.ndarray | None = None) -> np.ndarray:
    """``n`` random smooth individuals with free end points drawn uniformly within the limits.

    Free end points (digest item 8) let one population sample several branches.
    ``kind`` is ``tanh`` (eq. 21), ``gaussian`` (eq. 20) or ``mixed`` (half each).
    ``theta_initial`` ``(M,)`` gives every individual that theta_i instead of a
    draw (the robot's start pose); the curves' knot 0 is then near it, not at it
    (eq. 20 and 21 only reach theta_i far before mu): see :func:`restore_start`.
    """
    m = limits.shape[0]
    lo, hi = limits[:, 0], limits[:, 1]
    sigma_max = max(1.0, n_knots / 6) if sigma_max is None else sigma_max
    if theta_initial is None:
        th0 = rng.uniform(lo, hi, size=(n, m))
    else:
        th0 = np.broadcast_to(np.asarray(theta_initial, dtype=float), (n, m))
    th1 = rng.uniform(lo, hi, size=(n, m))
    mu = rng.uniform(0, n_knots - 1, size=(n, m))
    sigma = rng.uniform(1.0, sigma_max, size=(n, m))
    if kind == "tanh":
        return tanh_curves(th0, th1, mu, sigma, n_knots)
    amp = rng.uniform(-3, 3, size=(n, m)) * np.abs(th1 - th0)  # A in [-3R(h), 3R(h)]
    gauss = gaussian_curves(th0, th1, amp, mu, sigma, n_knots)
    if kind == "gaussian":
        return gauss
    if kind == "mixed":
        use_tanh = rng.random(n) < 0.5
        tanh = tanh_curves(th0, th1, mu, sigma, n_knots)
        return np.where(use_tanh[:, None, None], tanh, gauss)
    raise ValueError(f"init: unknown initialisation {kind!r}")


# --- selection (step 3) ------------------------------------------------------
def rank_based_pool(order: np.ndarray, ratio: float) -> np.ndarray:
    """Rank-based selection (§5): the best ``ratio`` share of ``order`` (indices, best first).

    >>> rank_based_pool(np.array([4, 2, 0, 1, 3]), 0.5).tolist()
    [4, 2, 0]
    """
    k = max(1, int(np.ceil(ratio * len(order))))
    return order[:k]


def sample_widths(rng: np.random.Generator, shape, sigma_min: float, sigma_max: float,
                  log: bool = False) -> np.ndarray:
    """Dispersion sigma of a bump: uniform in [sigma_min, sigma_max] as printed, or
    log-uniform, which makes narrow bumps (fine, local corrections) common."""
    return widths_from_draws(rng.random(shape), sigma_min, sigma_max, log)


# --- crossover (step 4) ------------------------------------------------------
def tanh_weights(mu, sigma, n_knots: int) -> np.ndarray:
    """Crossover weighting curve W(h, i) = 0.5 (1 + tanh((i - mu) / sigma)), eq. 24."""
    i = np.arange(n_knots)
    return 0.5 * (1.0 + np.tanh((i - np.asarray(mu)[..., None]) / np.asarray(sigma)[..., None]))


def draw_crossover(rng: np.random.Generator, n: int, m: int, n_knots: int, p_ci: float,
                   p_cj: float, sigma_max: float):
    """Random parts of eq. 22–24 for ``n`` pairs: (mu, sigma, crossed), each ``(n, M)``.

    A pair is crossed with probability ``p_ci``; within it, each joint with ``p_cj``.
    """
    mu = rng.random((n, m)) * (n_knots - 1)
    sigma = 1.0 + rng.random((n, m)) * (max(1.0, sigma_max) - 1.0)
    crossed = (rng.random(n) < p_ci)[:, None] & (rng.random((n, m)) < p_cj)
    return mu, sigma, crossed


def apply_crossover(pa: np.ndarray, pb: np.ndarray, mu, sigma, crossed):
    """Eq. 22–23 with W of eq. 24; uncrossed curves are copied."""
    w = np.where(crossed[..., None], tanh_weights(mu, sigma, pa.shape[2]), 1.0)
    return w * pa + (1.0 - w) * pb, (1.0 - w) * pa + w * pb


def crossover(rng: np.random.Generator, pa: np.ndarray, pb: np.ndarray, p_ci: float, p_cj: float,
              sigma_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 22–23 for pairs of parents ``pa[j]``, ``pb[j]`` (each ``(n, M, N_k)``)."""
    n, m, n_k = pa.shape
    return apply_crossover(pa, pb, *draw_crossover(rng, n, m, n_k, p_ci, p_cj, sigma_max))


def knot_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest joint-angle difference at each knot, ``(..., N_k)`` from ``(..., M, N_k)``.

    Commanded angles, not wrapped ones: theta and theta + 2 pi are the same pose
    but not the same motion (see :mod:`cgaplan.objective.continuity`).
    """
    gap = np.subtract(a, b)
    np.abs(gap, out=gap)  # in place: a second temporary of the curves' size costs more than the maths
    return gap.max(axis=-2)


def knotwise_weights(dev_a: np.ndarray, dev_b: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Weights W(i) that take each knot from the parent with the lower deviation E(i).

    Only knots where the parents are ``near`` (boolean, ``(n, N_k)``) are swapped,
    so that a child never jumps between solution branches.  FK at knot i depends
    only on that knot's angles, so with a hard choice the child's E(i) is exactly
    ``min(E_a(i), E_b(i))``; a three-knot moving average softens each switch, and
    for nearby parents a blend misses the path by about the blend of the misses.

    >>> near = np.ones((1, 4), dtype=bool)
    >>> knotwise_weights(np.array([[1.0, 1, 0, 0]]), np.array([[0.0, 0, 1, 1]]), near).tolist()
    [[0.0, 0.25, 0.75, 1.0]]
    """
    w = ((dev_a <= dev_b) | ~near).astype(float)
    padded = np.concatenate([w[..., :1], w, w[..., -1:]], axis=-1)
    return 0.25 * padded[..., :-2] + 0.5 * padded[..., 1:-1] + 0.25 * padded[..., 2:]


def knotwise_crossover(pa: np.ndarray, pb: np.ndarray, dev_a: np.ndarray, dev_b: np.ndarray,
                       radius: float):
    """Eq. 22–23 with the weights of :func:`knotwise_weights` (all joints share W)."""
    w = knotwise_weights(dev_a, dev_b, knot_gap(pa, pb) <= radius)[:, None, :]
    return w * pa + (1.0 - w) * pb, (1.0 - w) * pa + w * pb


def knotwise_elite(pool: np.ndarray, dev: np.ndarray, clearance: np.ndarray,
                   eps: float, radius: float) -> np.ndarray:
    """One individual built knot by knot from a niche's pool ``(n, M, N_k)``, best first.

    At each knot it takes, among the members within ``radius`` (largest joint
    angle difference) of the niche's best there, the one with the least deviation
    E(i) of those at least ``eps`` clear of every obstacle (or the clearest, if
    none is).  The radius keeps it on the best member's branch.
    E is a sum over knots and FK at a knot depends on that knot alone, so this
    individual gathers every improvement the niche has found, wherever it was
    found: in effect one selection per knot rather than one per individual.

    >>> pool = np.array([[[0.0, 0.0]], [[1.0, 1.0]]])
    >>> dev = np.array([[1.0, 0.0], [0.0, 1.0]])
    >>> knotwise_elite(pool, dev, np.ones((2, 2)), 0.01, 2.0).tolist()
    [[1.0, 0.0]]
    >>> knotwise_elite(pool, dev, np.ones((2, 2)), 0.01, 0.5).tolist()
    [[0.0, 0.0]]
    """
    score = dev + 1e6 * np.maximum(eps - clearance, 0.0)
    score = np.where(knot_gap(pool, pool[:1]) <= radius, score, np.inf)
    src = np.argmin(score, axis=0)
    return pool[src, :, np.arange(pool.shape[2])].T


# --- mutation (step 5) -------------------------------------------------------
def gaussian_bumps(mu, sigma, n_knots: int) -> np.ndarray:
    """Mutation function M(h, i) = exp(-(i - mu)^2 / 2 sigma^2), eq. 26."""
    i = np.arange(n_knots)
    mu = np.asarray(mu)[..., None]
    sigma = np.asarray(sigma)[..., None]
    return np.exp(-((i - mu) ** 2) / (2.0 * sigma**2))


def centres_from_draws(u, jitter, n_knots: int, weights=None) -> np.ndarray:
    """Bump centres mu from uniform draws: uniform on [0, N_k - 1], or at knots drawn with
    ``weights`` ``(n, N_k)`` (e.g. each child's deviation E(i)), so bumps land where the
    path is missed most.  ``u`` and ``jitter`` are ``(n, k)`` draws in [0, 1)."""
    if weights is None:
        return u * (n_knots - 1)
    cdf = np.cumsum(np.asarray(weights, dtype=float) + 1e-300, axis=1)
    cdf /= cdf[:, -1:]
    knots = np.empty(u.shape)
    for c in range(u.shape[1]):
        knots[:, c] = np.minimum((cdf < u[:, c:c + 1]).sum(axis=1), n_knots - 1)
    return np.clip(knots + (jitter - 0.5), 0, n_knots - 1)


def widths_from_draws(u, sigma_min: float, sigma_max: float, log: bool) -> np.ndarray:
    """Bump widths from uniform draws ``u`` in [0, 1): see :func:`sample_widths`."""
    if log and sigma_max > sigma_min:
        return np.exp(np.log(sigma_min) + u * (np.log(sigma_max) - np.log(sigma_min)))
    return sigma_min + u * (max(sigma_min, sigma_max) - sigma_min)


def sample_centres(rng: np.random.Generator, shape, n_knots: int, weights=None) -> np.ndarray:
    n = shape if isinstance(shape, int) else shape[0]
    k = 1 if isinstance(shape, int) or len(shape) == 1 else shape[1]
    mu = centres_from_draws(rng.random((n, k)), rng.random((n, k)), n_knots, weights)
    return mu.reshape(shape)


def draw_mutation(rng: np.random.Generator, n: int, m: int, coupled: bool) -> dict:
    """Uniform draws for :func:`apply_mutation` (one set per child, or per joint)."""
    k = 1 if coupled else m
    return {
        "u_centre": rng.random((n, k)), "jitter": rng.random((n, k)), "u_sigma": rng.random((n, k)),
        "u_mag": rng.random((n, k)), "u_dir": rng.random((n, m)),
        "u_child": rng.random(n), "u_joint": rng.random((n, m)),
    }


def mutation_steps(children: np.ndarray, draws: dict, p_mi: float, p_mj: float,
                   widths: tuple[float, float, bool], amplitude: str, min_amplitude: float,
                   centre_weights, coupled: bool, deviation, reach: float,
                   decades: tuple[float, float] = (-1.0, 0.5)):
    """Centres, widths and signed steps ``d`` (``(n, M)``, zero where not mutated) of eq. 25."""
    n, m, n_k = children.shape
    mu = centres_from_draws(draws["u_centre"], draws["jitter"], n_k, centre_weights)
    sigma = widths_from_draws(draws["u_sigma"], *widths)
    rng_h = children.max(axis=2) - children.min(axis=2)
    if coupled:
        rng_h = rng_h.max(axis=1, keepdims=True)
    u = draws["u_mag"]
    if amplitude == "range":
        mag = u * rng_h
    elif amplitude == "log-uniform":
        top = np.maximum(rng_h, min_amplitude)
        mag = np.exp(np.log(min_amplitude) + u * (np.log(top) - np.log(min_amplitude)))
    elif amplitude == "deviation":
        if deviation is None:
            raise ValueError("mutation_amplitude: 'deviation' needs the deviation per knot")
        e_mu = np.take_along_axis(np.asarray(deviation), np.rint(mu).astype(int), axis=1)
        mag = np.maximum(e_mu / reach, min_amplitude) * 10.0 ** (decades[0] + (decades[1] - decades[0]) * u)
    else:
        raise ValueError(f"mutation_amplitude: unknown rule {amplitude!r}")
    if coupled:
        d = mag * (2.0 * draws["u_dir"] - 1.0)
    else:
        d = np.where(draws["u_dir"] < 0.5, -mag, mag)
    hit = (draws["u_child"] < p_mi)[:, None] & (draws["u_joint"] < p_mj)
    return mu, sigma, np.where(hit, d, 0.0)


def mutate(rng: np.random.Generator, children: np.ndarray, p_mi: float, p_mj: float,
           widths: tuple[float, float, bool], amplitude: str = "range", min_amplitude: float = 1e-7,
           centre_weights=None, coupled: bool = False, deviation=None,
           reach: float = 1.0, decades: tuple[float, float] = (-1.0, 0.5)) -> np.ndarray:
    """Eq. 25: ``C^m(h, i) = C(h, i) + d M(h, i)``, per child with ``p_mi``, per joint with ``p_mj``.

    ``widths`` is ``(sigma_min, sigma_max, log)``: sigma uniform in that range as
    printed, or log-uniform, which makes narrow bumps (local corrections) common.

    ``amplitude`` picks how ``d`` is drawn:

    - ``'range'`` (as printed): uniform in ``[-range(h), range(h)]``;
    - ``'log-uniform'``: ``|d|`` log-uniform between ``min_amplitude`` and ``range(h)``,
      so one population tries coarse and fine steps at once;
    - ``'deviation'``: ``|d|`` log-uniform between ``10**decades[0]`` and
      ``10**decades[1]`` times ``E(mu) / reach`` radians, where ``E`` is ``deviation``
      (the parent's deviation per knot, metres, ``(n, N_k)``) and ``reach`` the arm's
      length, so steps shrink as the child closes on the path.  Near a singularity a
      Cartesian error needs a joint step far above ``E / reach``: hence the upper decades.

    ``coupled=True`` gives all mutated joints of a child one bump (same ``mu``,
    ``sigma`` and step size) with a random direction in joint space.  Independent
    bumps are nearly coordinate moves, and coordinate moves stall on the ridges of
    the L1 deviation (eq. 13) a few millimetres from the path.
    """
    n, m, n_k = children.shape
    draws = draw_mutation(rng, n, m, coupled)
    mu, sigma, d = mutation_steps(children, draws, p_mi, p_mj, widths, amplitude, min_amplitude,
                                  centre_weights, coupled, deviation, reach, decades)
    return children + d[..., None] * gaussian_bumps(mu, sigma, n_k)


def differential_bump(rng: np.random.Generator, children: np.ndarray, donors_a: np.ndarray,
                      donors_b: np.ndarray, rate: float, widths: tuple[float, float, bool],
                      centre_weights=None) -> np.ndarray:
    """A coupled mutation: ``C + F (P_a - P_b) M(i)`` with one bump M for all joints.

    The difference of two individuals of the same niche is a smooth curve whose
    size shrinks as the niche converges and whose direction across joints follows
    the niche's spread, so it keeps proposing steps of the right size and the
    right joint ratio (differential evolution's self-scaling, in curve form).
    Applied to each child with probability ``rate``.
    """
    n, m, n_k = children.shape
    hit = rng.random((n,)) < rate
    f = rng.uniform(0.0, 1.0, size=(n,)) * hit
    mu = sample_centres(rng, (n,), n_k, centre_weights)
    sigma = sample_widths(rng, n, *widths)
    bump = gaussian_bumps(mu, sigma, n_k)[:, None, :]
    return children + f[:, None, None] * (donors_a - donors_b) * bump


# --- keeping joints inside their limits -----------------------------------------
def clip_to_limits(pop: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Clip every angle into its joint's limits (cheap, but can put a kink in a curve)."""
    return np.clip(pop, limits[None, :, 0, None], limits[None, :, 1, None])


def rescale_to_limits(pop: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Map each offending curve's [min, max] affinely onto its part inside the limits.

    A curve that stays inside is untouched; one that leaves is squeezed, not cut,
    so it stays as smooth as it was.

    >>> rescale_to_limits(np.array([[[0.0, 1.0, 3.0]]]), np.array([[0.0, 2.0]])).tolist()
    [[[0.0, 0.6666666666666666, 2.0]]]
    """
    cmin = pop.min(axis=2)
    cmax = pop.max(axis=2)
    bad = (cmin < limits[:, 0]) | (cmax > limits[:, 1])
    if not bad.any():
        return pop
    # only the offending curves change (and are clipped, as a curve with a NaN is): the others are inside
    who, joint = np.nonzero(bad | np.isnan(cmin))
    lo, hi = limits[joint, :1], limits[joint, 1:]
    rows = pop[who, joint]
    cmin, cmax = cmin[who, joint, None], cmax[who, joint, None]
    new_lo = np.minimum(np.maximum(cmin, lo), hi)
    new_hi = np.maximum(np.minimum(cmax, hi), lo)
    span = cmax - cmin
    scale = np.divide(new_hi - new_lo, span, out=np.zeros_like(span), where=span > 0)
    squeezed = new_lo + (rows - cmin) * scale
    out = pop.copy()
    out[who, joint] = np.clip(np.where(bad[who, joint, None], squeezed, rows), lo, hi)
    return out


REPAIRS = {"clip": clip_to_limits, "rescale": rescale_to_limits}


# --- a fixed start pose ---------------------------------------------------------
def start_decay(width_knots: float, n_knots: int) -> np.ndarray:
    """Weights ``exp(-i^2 / 2 w^2)`` over the knots: 1 at knot 0, fading over about ``2 w`` knots.

    >>> start_decay(1.0, 4).round(6).tolist()
    [1.0, 0.606531, 0.135335, 0.011109]
    """
    i = np.arange(n_knots)
    return np.exp(-(i**2) / (2.0 * width_knots**2))


def restore_start(pop: np.ndarray, start: np.ndarray, limits: np.ndarray, width_knots: float) -> np.ndarray:
    """Each curve moved back to ``start`` (``(M,)`` radians) at knot 0, smoothly.

    The operators and repairs move knot 0 of a curve ``C`` by some ``d = C(0) - start``;
    ``C(i) - d exp(-i^2 / 2 w^2)`` (:func:`start_decay`) takes that back at knot 0
    and less and less after it, so the curve keeps its shape away from the start
    and gains no kink near it.  Knot 0 is then set to ``start`` exactly (the sum
    leaves it an ulp off), and the knots after it are clipped into the limits,
    which the shift can push a curve near a limit past; knot 0 is not clipped,
    so a start outside the limits stays where the robot is (and the path invalid).

    >>> pop = np.array([[[0.5, 0.5, 1.0]]])
    >>> restore_start(pop, np.array([0.0]), np.array([[-2.0, 2.0]]), 1.0).round(6).tolist()
    [[[0.0, 0.196735, 0.932332]]]
    """
    start = np.asarray(start, dtype=float)
    shift = (start[None, :] - pop[:, :, 0])[..., None] * start_decay(width_knots, pop.shape[2])
    out = np.clip(pop + shift, limits[None, :, 0, None], limits[None, :, 1, None])
    out[:, :, 0] = start
    return out


# --- distances between individuals (for niching) --------------------------------
def curve_distance(pop: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Mean absolute joint-angle difference between each individual and each reference.

    ``pop`` is ``(n, M, K)``, ``ref`` is ``(r, M, K)``; the result is ``(n, r)`` radians.
    """
    return np.abs(pop[:, None] - ref[None]).mean(axis=(2, 3))


def distinct(curves, radius: float) -> list[int]:
    """Indices of the curves (a sequence of equal-shaped arrays) kept in order when each must be
    ``radius`` away (:func:`curve_distance`) from those kept before it.

    >>> distinct(np.array([[[0.0]], [[0.1]], [[1.0]]]), 0.3)
    [0, 2]
    """
    kept: list[int] = []
    for i, c in enumerate(curves):
        if kept and (curve_distance(c[None], np.stack([curves[k] for k in kept]))[0] < radius).any():
            continue
        kept.append(i)
    return kept
