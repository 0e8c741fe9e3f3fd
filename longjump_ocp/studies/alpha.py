"""alpha_opt: the angle of attack of the longest jump, between grid angles, on the batch engine.

Two searches share one fitted vertex (:func:`fit_vertex`): along a grid's alpha0 axis, per value of
its second axis (:func:`grid_ridge`, the ridge of Fig. 5), and per jump of a design or of the global
sensitivity analysis (:func:`best_alpha`, from an ALPHA_GRID-angle grid across a bracket [lo, hi]).
Every jump of a search runs on the checked batch engine, all searches of a call in one batch.
"""

from __future__ import annotations

import numpy as np

from ..batch import run_checked
from ..config import KEY_BOUNDS, PARAM_KEYS, Batch, Config, ConfigError, key_value, short

ALPHA = "touchdown.angle_of_attack"
#: alpha_opt between grid angles (the grid's ridge along alpha0, and alpha_opt per jump of a design,
#: :func:`best_alpha`): SCAN_POINTS angles across the best grid angle's neighbours (where they are
#: more than SCAN_WIDTH apart), then the maximum
#: of a least-squares polynomial of degree VERTEX_DEGREE through VERTEX_POINTS angles within
#: +-VERTEX_HALF_WIDTH [deg] of the best of them (:func:`fit_vertex`), then the jump at that maximum:
#: two or three kernel calls, every search in each. Why a fit and not a search by comparisons: the fixed-step
#: kernel's distance carries a sawtooth of 0.03-0.1 mm from one alpha0 to the next (the last partial
#: step), on a maximum as flat as ~5 mm/deg^2 (9 m/s), where comparisons wander by ~0.1 deg. Why this
#: window and degree (measured on 0.005-deg scans of the kernel at 7, 9 and 11 m/s, docs/studies.md):
#: a parabola is biased by the distance's skew about its maximum (by 0.01-0.03 deg over +-0.75 deg),
#: a cubic by the quartic term where the window is off-centre; the quartic over +-1.25 deg is on
#: average within 0.001 deg of the kernel's own maximum and moves by at most 0.007 deg as the window's
#: centre moves within +-0.25 deg of it.
SCAN_POINTS = 9
#: [deg] a bracket (the best grid angle's neighbours) at most this wide is not scanned: the window
#: is centred on the best grid angle, within half a grid step (0.5 deg) of the maximum.
SCAN_WIDTH = 1.0
VERTEX_POINTS = 11
VERTEX_HALF_WIDTH = 1.25
VERTEX_DEGREE = 4
#: The window's jumps run at batch.step / VERTEX_STEP_DIVISOR: the kernel's own maximum at 1 ms lies
#: 0.01-0.03 deg above the exact one (IDAS), at 0.5 ms 0.003-0.011 deg, and its sawtooth is a third
#: (11 jumps at half the step cost what 21 cost at the step, and give a smaller error).
VERTEX_STEP_DIVISOR = 2
#: The fit stands where its maximum lies in the inner half of the window and within the bracket, and
#: the jump there is at most VERTEX_TOL [m] shorter than the longest sampled one (the kernel's
#: sawtooth is far smaller); elsewhere (an optimum at a kink between two endings, at a bound, or a
#: window that leaves the take-offs) the longest sampled angle stands, without a standard error.
VERTEX_TOL = 1e-3
#: alpha_opt per jump of a design (``study.alpha_opt: [lo, hi]``, and the global sensitivity
#: analysis): the distance on ALPHA_GRID angles across [lo, hi], then the search above between the
#: best one's neighbours: ALPHA_JUMPS more batch jumps per jump.
ALPHA_GRID = 11
ALPHA_JUMPS = ALPHA_GRID + SCAN_POINTS + VERTEX_STEP_DIVISOR * VERTEX_POINTS + 1  #: step-1 jumps' worth
ALPHA_RANGE = (50.0, 75.0)  #: default bracket of alpha_opt [deg]
EDGE_TOL = 0.01  #: alpha_opt this close to an end of its bracket [deg] is "at the edge"
#: The per-jump variables a design with ``alpha_opt`` adds, and their units.
ALPHA_OUTPUTS = {"alpha_opt": "deg", "distance_opt": "m", "alpha_opt_at_edge": "1"}


def read_alpha_range(where: str, value, allow_true: bool = False) -> tuple[float, float]:
    """``[lo, hi]``: a bracket of angles of attack [deg] within the key's allowed range, lo < hi
    (``true``, where allowed: :data:`ALPHA_RANGE`)."""
    if allow_true and value is True:
        return ALPHA_RANGE
    hint = " (or true for the default)" if allow_true else ""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ConfigError(f"{where} = {short(value)}: must be [LO, HI], angles of attack [deg]{hint}")
    lo, hi = (key_value(where, ALPHA, v) for v in value)
    if not lo < hi:
        raise ConfigError(f"{where} = {short(list(value))}: must be [LO, HI] with LO < HI [deg]")
    return lo, hi



def _run(cfg: Config, P: np.ndarray, progress=None) -> dict:
    """The jumps of ``P`` with every number under error control (:func:`~longjump_ocp.batch.run_checked`)."""
    return run_checked(cfg, P, progress)


def _distances(cfg: Config, base_cols: np.ndarray):
    """The distance function of the alpha_opt searches, one per column of ``base_cols``: distances
    [m] at angles (searches,) or (blocks, searches), every angle of the call in one batch (a jump's
    numbers do not depend on the batch it runs in; one call of many jumps costs less than many calls
    of few); -inf where a jump does not take off."""
    ia = PARAM_KEYS.index(ALPHA)

    def dist(alpha: np.ndarray) -> np.ndarray:
        alpha = np.asarray(alpha, dtype=float)
        blocks = alpha.size // base_cols.shape[1]
        P = np.tile(base_cols, (1, blocks))
        P[ia] = alpha.ravel()
        d = _run(cfg, P)["distance"]
        return np.where(np.isnan(d), -np.inf, d).reshape(alpha.shape)

    return dist


def _alpha_search(cfg: Config, base_cols: np.ndarray, angles: np.ndarray, dists: np.ndarray) -> tuple:
    """alpha_opt per column of ``base_cols`` between the best grid angle's neighbours, from the grid's
    three angles (neighbour, best, neighbour; (3, searches)) and their distances [m] (see
    :data:`SCAN_POINTS` and :data:`VERTEX_TOL`): where the neighbours are more than SCAN_WIDTH apart,
    SCAN_POINTS jumps across them first; the window is centred on the vertex of the parabola through
    the longest jump and its neighbours (so it moves smoothly with the jump's parameters); its fit's
    maximum (at the step :data:`VERTEX_STEP_DIVISOR` times finer) where the fit stands, else the
    longest jump. Returns (alpha [deg], distance there at ``cfg``'s step [m], standard error of alpha
    [deg]: NaN where the fit does not stand)."""
    lo, hi = angles[0], angles[-1]
    angles, dists = np.array(angles, dtype=float), np.array(dists, dtype=float)
    dists = np.where(np.isnan(dists), -np.inf, dists)
    wide = np.nonzero(hi - lo > SCAN_WIDTH)[0]
    centre, longest, best = _centre(angles, dists)
    if wide.size:
        scan = np.linspace(lo[wide], hi[wide], SCAN_POINTS)  # (points, searches)
        centre[wide], longest[wide], best[wide] = _centre(scan, _distances(cfg, base_cols[:, wide])(scan))
    # the window inside the angle's allowed range: shifted, not cut (a cut window is lopsided)
    bounds = KEY_BOUNDS[ALPHA]
    centre = np.clip(centre, bounds.lo + VERTEX_HALF_WIDTH, bounds.hi - VERTEX_HALF_WIDTH)
    offsets = np.linspace(-VERTEX_HALF_WIDTH, VERTEX_HALF_WIDTH, VERTEX_POINTS)
    vertex, se = fit_vertex(offsets, _distances(_vertex_config(cfg), base_cols)(centre + offsets[:, None]))
    alpha = centre + vertex
    fits = (np.abs(vertex) <= VERTEX_HALF_WIDTH / 2) & (alpha >= lo) & (alpha <= hi)
    at = _distances(cfg, base_cols)(np.where(fits, alpha, longest))
    fits &= at >= best - VERTEX_TOL
    return np.where(fits, alpha, longest), np.where(fits, at, best), np.where(fits, se, np.nan)


def _centre(angles: np.ndarray, dists: np.ndarray) -> tuple:
    """Per column of sampled ``angles`` (increasing, (points, searches)) and their ``dists``: the
    vertex of the parabola through the longest and its two neighbours (within half a step of the
    longest; the longest itself at an end or where the three do not curve down), the longest angle
    and its distance."""
    cols = np.arange(angles.shape[1])
    k = np.argmax(dists, axis=0)
    left, right = np.maximum(k - 1, 0), np.minimum(k + 1, len(angles) - 1)
    a, b, c = angles[left, cols], angles[k, cols], angles[right, cols]
    fa, fb, fc = dists[left, cols], dists[k, cols], dists[right, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        num = (b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)
        den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
        vertex = b - 0.5 * num / den
    ok = (a < b) & (b < c) & np.isfinite(vertex) & (fb >= fa) & (fb >= fc) & np.isfinite(fa + fc)
    vertex = np.clip(np.where(ok, vertex, b), (a + b) / 2, (b + c) / 2)
    return vertex, b, fb


def _vertex_config(cfg: Config) -> Config:
    """``cfg`` at the step of the vertex window: VERTEX_STEP_DIVISOR times finer (within the key's
    allowed range)."""
    step = max(cfg.batch.step / VERTEX_STEP_DIVISOR, KEY_BOUNDS["batch.step"].lo)
    return cfg.with_settings(batch=Batch(step=step))  # (the same jumps: their model parameters as they are)


def fit_vertex(offsets, values, degree: int = VERTEX_DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """The maximum of the least-squares polynomial of ``degree`` through ``values`` at ``offsets``,
    and its standard error from the fit's residuals (first-order propagation of the coefficients'
    covariance): one fit per column of ``values`` ((points,) or (points, searches)), at the same
    offsets. The maximum is the highest point of the polynomial inside the offsets' range where its
    slope is zero and it curves down; NaN (maximum and error) where there is none, or where a value
    is not finite. Returns arrays of the shape of one row of ``values``."""
    x = np.asarray(offsets, dtype=float)
    F = np.asarray(values, dtype=float)
    shape = F.shape[1:]
    F = F.reshape(len(x), -1)
    if len(x) < degree + 2:
        raise ValueError(f"fit_vertex: {len(x)} points for degree {degree}: at least degree + 2 needed")
    scale = float(np.max(np.abs(x)))
    u = x / scale  # in [-1, 1]: a well-conditioned fit whatever the offsets' units
    ok = np.all(np.isfinite(F), axis=0)
    F = np.where(ok, F, 0.0)
    V = u[:, None] ** np.arange(degree + 1)
    coef, *_ = np.linalg.lstsq(V, F - F.mean(axis=0), rcond=None)  # (degree + 1, searches)
    poly = np.polynomial.polynomial
    d1, d2 = poly.polyder(coef, 1, axis=0), poly.polyder(coef, 2, axis=0)
    # the highest point on a fine grid, polished by Newton's method on the slope
    grid = np.linspace(u.min(), u.max(), 20 * len(u) + 1)
    top = grid[np.argmax(poly.polyval(grid, coef, tensor=True), axis=-1)]
    with np.errstate(divide="ignore", invalid="ignore"):  # no curvature: not a maximum, below
        for _ in range(4):
            top = top - _diag(d1, top) / _diag(d2, top)
    slope, curve = _diag(d1, top), _diag(d2, top)
    found = ok & (curve < 0) & (top > u.min()) & (top < u.max()) & (np.abs(slope) <= 1e-8 * np.abs(curve))
    # d top / d c_k = -k top^(k-1) / p''(top): the vertex's sensitivity to each coefficient
    k = np.arange(degree + 1)[:, None]
    grad = -k * np.where(k > 0, top, 1.0) ** np.maximum(k - 1, 0) / np.where(found, curve, 1.0)
    resid = F - F.mean(axis=0) - V @ coef
    s2 = np.sum(resid**2, axis=0) / (len(u) - degree - 1)
    cov = np.linalg.inv(V.T @ V)
    var = s2 * np.einsum("is,ij,js->s", grad, cov, grad)
    nan = np.full(top.shape, np.nan)
    return (np.where(found, top * scale, nan).reshape(shape),
            np.where(found, np.sqrt(var) * scale, nan).reshape(shape))


def _diag(coef: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Polynomial ``coef[:, s]`` (increasing powers) at ``at[s]``, for every column s."""
    return np.sum(coef * at ** np.arange(coef.shape[0])[:, None], axis=0)


def best_alpha(cfg: Config, P: np.ndarray, lo: float, hi: float, with_error: bool = False) -> tuple:
    """Per column of ``P``: the angle of attack in [lo, hi] (deg) of the longest jump and its distance
    [m] (NaN, NaN if none of the :data:`ALPHA_GRID` angles takes off), refined between the best grid
    angle's neighbours by the search of :data:`SCAN_POINTS` (a fitted maximum), all columns together
    on the batch engine; and whether alpha_opt is an end of [lo, hi] (within :data:`EDGE_TOL`: the
    optimum may lie beyond it). With ``with_error``, also the standard error of alpha_opt [deg] (NaN
    where the longest sampled angle stands instead of a fit). Column ``j``'s result depends on column
    ``j`` only: any subset of columns (a chunk of a design) gives the same numbers."""
    n, ia = P.shape[1], PARAM_KEYS.index(ALPHA)
    grid = np.linspace(lo, hi, ALPHA_GRID)
    PP = np.repeat(P, ALPHA_GRID, axis=1)
    PP[ia] = np.tile(grid, n)
    D = _run(cfg, PP)["distance"].reshape(n, ALPHA_GRID)
    alpha, dist, se = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    edge = np.zeros(n, dtype=bool)
    rows = np.nonzero(~np.all(np.isnan(D), axis=1))[0]
    if rows.size:
        best = np.nanargmax(D[rows], axis=1)
        three = np.array([np.maximum(best - 1, 0), best, np.minimum(best + 1, ALPHA_GRID - 1)])
        alpha[rows], dist[rows], se[rows] = _alpha_search(cfg, P[:, rows], grid[three],
                                                          D[rows][np.arange(rows.size), three])
        # at an end: the search ran into lo or hi (the best grid angle alone is an end also when
        # the optimum lies inside the last cell)
        edge[rows] = (np.abs(alpha[rows] - lo) < EDGE_TOL) | (np.abs(alpha[rows] - hi) < EDGE_TOL)
    return (alpha, dist, edge, se) if with_error else (alpha, dist, edge)



def grid_ridge(cfg: Config, P: np.ndarray, xs, ys, dist: np.ndarray) -> list:
    """Best alpha0 per value of a grid's second axis: the best grid cell, refined between its
    neighbours by the search of :data:`SCAN_POINTS` (a fitted maximum, with its standard error).
    ``P``: the grid's parameter columns (the x values varying fastest), ``xs`` the angles of its x
    axis, ``ys`` the values of its y axis (``(None,)`` without one), ``dist`` the distances (ny, nx)
    the ridge runs through (NaN where a cell cannot be the optimum). Returns one entry per y value:
    ``{y, alpha_opt, distance, grid_alpha, at_grid_edge, alpha_opt_se}``."""
    xs = np.asarray(xs)
    D = np.atleast_2d(dist)
    ny, nx = D.shape
    rows, three, cols = [], [], []
    for j in range(ny):
        if np.all(np.isnan(D[j])):
            rows.append(None)
            continue
        i = int(np.nanargmax(D[j]))
        rows.append(i)
        three.append((j, [max(i - 1, 0), i, min(i + 1, nx - 1)]))
        cols.append(P[:, j * nx + i])
    out = []
    if cols:
        angles = np.array([xs[t] for _, t in three]).T
        alpha, best, se = _alpha_search(cfg, np.array(cols).T, angles,
                                        np.array([D[j, t] for j, t in three]).T)
    k = 0
    for j, i in enumerate(rows):
        entry = {"y": ys[j]}
        if i is None:
            entry.update(alpha_opt=float("nan"), distance=float("nan"), grid_alpha=float("nan"),
                         alpha_opt_se=float("nan"))
        else:
            # the refinement stands unless the grid's best cell is clearly better (the kernel's
            # distance is noisy by up to 0.1 mm from one angle to the next: see VERTEX_TOL)
            refined = float(best[k]) >= float(D[j, i]) - VERTEX_TOL
            entry.update(alpha_opt=float(alpha[k]) if refined else float(xs[i]),
                         distance=float(best[k]) if refined else float(D[j, i]),
                         grid_alpha=float(xs[i]), at_grid_edge=i in (0, nx - 1),
                         alpha_opt_se=float(se[k]) if refined else float("nan"))
            k += 1
        out.append(entry)
    return out
