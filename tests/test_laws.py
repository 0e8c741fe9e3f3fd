"""Tests of longjump_ocp.laws against MODEL.md, "Muscle-tendon complex".

The reference formulas (A1, A2, A4 and the force-length factor) are written out again here, from
MODEL.md, independently of the package (its ``*_piecewise`` helpers are only cross-checked). Vectorised
evaluation goes through ``ca.Function``s over an SX scalar, which is how the model uses the laws.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from longjump_ocp import laws

# MODEL.md defaults.
C2, C3 = 1.75, 1.5e9  # exponent [-], modulus [Pa]
EPS_C_TENDON, EPS_C_PE = 0.035, 0.1  # critical strains [-]
G, N_ECC = 5.0, 1.8
L_F = 0.08  # fibre length [m]
L_OPT, FL_WIDTH = 1.4 * L_F, 0.4  # optimal fibre length [m], width w of f_L [l_opt]
WIDTHS = (1e-3, 1e-4, 1e-5)  # smoothing widths of the convergence and smoothness checks

# (c2, c3, eps_C): the two elements of MODEL.md and two other exponents.
ELASTIC_PARAMS = [(C2, C3, EPS_C_TENDON), (C2, C3, EPS_C_PE), (1.5, 2.0e9, 0.02), (3.0, 1.0e9, 0.05)]
# (G, N): the default and the paper's N_ECC variations, and another G.
FV_PARAMS = [(G, N_ECC), (G, 1.4), (G, 2.2), (3.0, 1.8)]


# --- reference formulas, written from MODEL.md ---------------------------------------------------

def ref_constants(c2, c3, eps_c):
    """c1, c4 of A4 as MODEL.md prints them."""
    return c3 / (c2 * eps_c ** (c2 - 1)), -c3 * eps_c * (c2 - 1) / c2


def ref_sigma(eps, c2, c3, eps_c):
    """A4: 0 for eps <= 0, c1 eps^c2 for 0 < eps < eps_C, c3 eps + c4 for eps >= eps_C."""
    c1, c4 = ref_constants(c2, c3, eps_c)
    if eps <= 0:
        return 0.0
    if eps < eps_c:
        return c1 * eps ** c2
    return c3 * eps + c4


def ref_force_ce(v, v_max, G, N):
    """F_CE / F_max from A1 (v <= 0) and A2 (v >= 0), in dimensional velocities as MODEL.md writes them."""
    if v <= 0:
        return (v_max + v) / (v_max - G * v)
    return N + (N - 1) * (v - v_max) / (7.56 * G * v + v_max)


def ref_force_length(l_ce, l_opt, width):
    return math.exp(math.log(0.05) * abs((l_ce - l_opt) / (width * l_opt)) ** 3)


def sigma_at_eps_c(c2, c3, eps_c):
    """Stress at the end of the toe region, the natural stress scale of A4 [Pa]."""
    return c3 * eps_c / c2


# --- helpers -------------------------------------------------------------------------------------

def derivatives(law: Callable) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Vectorised (f, f', f'') of ``law(x)`` by CasADi AD on an SX scalar."""
    x = ca.SX.sym("x")
    f = law(x)
    df = ca.gradient(f, x)
    fun = ca.Function("f", [x], [f, df, ca.gradient(df, x)])

    def evaluate(xs):
        xs = np.asarray(xs, dtype=float).reshape(1, -1)
        return tuple(np.array(o).ravel() for o in fun.map(xs.shape[1]).call([ca.DM(xs)]))

    return evaluate


def values(law: Callable) -> Callable[[np.ndarray], np.ndarray]:
    """Vectorised f of ``law(x)`` on an SX scalar."""
    x = ca.SX.sym("x")
    fun = ca.Function("f", [x], [law(x)])

    def evaluate(xs):
        xs = np.asarray(xs, dtype=float).reshape(1, -1)
        return np.array(fun.map(xs.shape[1])(ca.DM(xs))).ravel()

    return evaluate


def jump_ratio(f, step):
    """Largest jump between consecutive samples of ``f`` on a grid of spacing ``step`` (in units of the
    smoothing width w), in units of max|f| step: O(1) where f varies on the scale w, ~ 1/step at a jump."""
    assert np.all(np.isfinite(f))
    return np.max(np.abs(np.diff(f))) / (np.max(np.abs(f)) * step)


@dataclass(frozen=True)
class Law:
    name: str
    fn: Callable  # fn(x, w): the law at x with smoothing width w (None: exact)
    kinks: tuple[float, ...]
    unit: float  # length of one unit of the smoothing width w in units of x
    scale: float  # size of the law's values, for absolute errors
    domain: tuple[float, float]


LAWS = [
    Law("sigma_tendon", lambda x, w: laws.elastic_stress(x, C2, C3, EPS_C_TENDON, w), (0.0, EPS_C_TENDON),
        1.0, sigma_at_eps_c(C2, C3, EPS_C_TENDON), (-0.5, 0.5)),
    Law("sigma_pe", lambda x, w: laws.elastic_stress(x, C2, C3, EPS_C_PE, w), (0.0, EPS_C_PE),
        1.0, sigma_at_eps_c(C2, C3, EPS_C_PE), (-0.5, 0.5)),
    Law("f_v", lambda u, w: laws.force_velocity(u, G, N_ECC, w), (0.0,), 1.0, 1.0, (-2.0, 50.0)),
    Law("f_L", lambda lce, w: laws.force_length(lce, L_OPT, FL_WIDTH, w), (L_OPT,), FL_WIDTH * L_OPT, 1.0,
        (0.0, 2 * L_OPT)),
]
LAW_IDS = [law.name for law in LAWS]


def dense_grid(law: Law, widths=WIDTHS):
    """The law's domain, densely, plus a fine patch straddling each kink for every width."""
    parts = [np.linspace(*law.domain, 20001)]
    for k in law.kinks:
        parts += [k + law.unit * w * np.linspace(-20, 20, 401) for w in widths]
    return np.unique(np.concatenate(parts))


def kink_points(kinks, domain, n=1001):
    """A grid, the kinks themselves and points on both sides of each at distances 1e-15 ... 1e-3."""
    pts = list(np.linspace(*domain, n))
    for k in kinks:
        pts.append(k)
        for d in (1e-15, 1e-12, 1e-9, 1e-6, 1e-3):
            pts += [k - d, k + d]
    return pts


# --- exact forms are the paper's piecewise definitions -------------------------------------------

@pytest.mark.parametrize("c2, c3, eps_c", ELASTIC_PARAMS)
def test_elastic_constants_are_models(c2, c3, eps_c):
    assert laws.elastic_constants(c2, c3, eps_c) == pytest.approx(ref_constants(c2, c3, eps_c), rel=1e-14)


@pytest.mark.parametrize("c2, c3, eps_c", ELASTIC_PARAMS)
def test_exact_elastic_equals_piecewise_a4(c2, c3, eps_c):
    pts = kink_points((0.0, eps_c), (-0.5, 0.5))
    ref = [ref_sigma(e, c2, c3, eps_c) for e in pts]
    as_floats = [float(laws.elastic_stress(e, c2, c3, eps_c)) for e in pts]
    as_sx = values(lambda x: laws.elastic_stress(x, c2, c3, eps_c))(pts)
    for got in (as_floats, list(as_sx), [laws.elastic_stress_piecewise(e, c2, c3, eps_c) for e in pts]):
        # abs: c2 = 1.5 gives 1e-290 Pa instead of 0 when slack, see the next test.
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-280)


@pytest.mark.parametrize("c2", [1.75, 2.0, 3.0, 1.5,
                                1.2])
def test_exact_elastic_is_exactly_zero_when_slack(c2):
    """A4: sigma = 0 for eps <= 0, exactly (the docstring: the floor keeps the value exact there)."""
    eps = [0.0, -1e-300, -1e-12, -1e-3, -0.1, -0.5, -2.0]
    assert [float(laws.elastic_stress(e, c2, C3, EPS_C_TENDON)) for e in eps] == [0.0] * len(eps)
    assert list(values(lambda x: laws.elastic_stress(x, c2, C3, EPS_C_TENDON))(eps)) == [0.0] * len(eps)


@pytest.mark.parametrize("G_, N", FV_PARAMS)
def test_exact_force_velocity_equals_piecewise_a1_a2(G_, N):
    v_max = 1.12  # MODEL.md's derived v_max [m/s]; the package takes u = v / v_max
    pts = kink_points((0.0,), (-2.0, 50.0)) + [-1.0, 1 / G_, -1 / G_, -1 / (7.56 * G_), 1e6]
    ref = [ref_force_ce(u * v_max, v_max, G_, N) for u in pts]
    got_floats = [float(laws.force_velocity(u, G_, N)) for u in pts]
    got_sx = values(lambda x: laws.force_velocity(x, G_, N))(pts)
    for got in (got_floats, list(got_sx), [laws.force_velocity_piecewise(u, G_, N) for u in pts]):
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-14)


def test_force_velocity_special_values():
    for G_, N in FV_PARAMS:
        assert float(laws.force_velocity(0.0, G_, N)) == 1.0  # F_CE(0) = F_max
        assert float(laws.force_velocity(-1.0, G_, N)) == pytest.approx(0.0, abs=1e-15)  # v = -v_max
    assert float(laws.force_velocity(-1.0, G, N_ECC)) == 0.0  # exactly, for the defaults


@pytest.mark.parametrize("G_, N", FV_PARAMS)
def test_eccentric_limit(G_, N):
    lim = N + (N - 1) / (7.56 * G_)
    assert laws.eccentric_limit(G_, N) == pytest.approx(lim, rel=1e-15)
    k = 7.56 * G_
    for u in (1.0, 10.0, 1e2, 1e3, 1e4):
        # A2: lim - f(u) = (N - 1)(1 + k) / (k (1 + k u)) > 0, so f approaches lim from below.
        gap = lim - float(laws.force_velocity(u, G_, N))
        assert gap == pytest.approx((N - 1) * (1 + k) / (k * (1 + k * u)), rel=1e-6)
        assert gap > 0
    for w in (None, 1e-4):
        assert float(laws.force_velocity(1e9, G_, N, w)) == pytest.approx(lim, abs=1e-9)


# --- continuity of A4 at eps_C and the kinks ---------------------------------------------------

def one_sided_slope(f, x, h, side):
    """Second-order one-sided difference using only points on ``side`` (+1 or -1) of ``x``."""
    s = side * h
    return side * (-3 * f(x) + 4 * f(x + s) - f(x + 2 * s)) / (2 * h)


@pytest.mark.parametrize("c2, c3, eps_c", ELASTIC_PARAMS)
def test_constants_give_value_and_slope_continuity(c2, c3, eps_c):
    c1, c4 = laws.elastic_constants(c2, c3, eps_c)

    def toe(e):
        return c1 * e ** c2

    def linear(e):
        return c3 * e + c4

    assert toe(eps_c) == pytest.approx(linear(eps_c), rel=1e-13)
    h = 1e-6 * eps_c
    assert one_sided_slope(toe, eps_c, h, -1) == pytest.approx(c3, rel=1e-8)
    assert one_sided_slope(linear, eps_c, h, +1) == pytest.approx(c3, rel=1e-8)

    # The same on the package's exact law, from each side of eps_C, and at eps = 0 (slope 0 for c2 > 1).
    def sigma(e):
        return float(laws.elastic_stress(e, c2, c3, eps_c))

    left, right = one_sided_slope(sigma, eps_c, h, -1), one_sided_slope(sigma, eps_c, h, +1)
    assert left == pytest.approx(right, rel=1e-7)
    assert sigma(eps_c - 1e-12) == pytest.approx(sigma(eps_c + 1e-12), rel=1e-9)
    assert one_sided_slope(sigma, 0.0, 1e-9, -1) == pytest.approx(0.0, abs=1e-12 * c3)
    for h0 in (1e-6, 1e-9, 1e-12):  # right slope at 0 is O(h0^(c2 - 1)) -> 0
        assert abs(one_sided_slope(sigma, 0.0, h0, +1)) <= 3 * c1 * c2 * (2 * h0) ** (c2 - 1)


@pytest.mark.parametrize("G_, N", FV_PARAMS)
def test_force_velocity_continuous_in_value_not_slope(G_, N):
    def f(u):
        return float(laws.force_velocity(u, G_, N))

    assert f(-1e-12) == pytest.approx(f(1e-12), abs=1e-10)
    assert one_sided_slope(f, 0.0, 1e-6, -1) == pytest.approx(1 + G_, rel=1e-6)
    assert one_sided_slope(f, 0.0, 1e-6, +1) == pytest.approx((N - 1) * (1 + 7.56 * G_), rel=1e-6)


# --- smoothed vs exact --------------------------------------------------------------------------

@pytest.mark.parametrize("law", LAWS, ids=LAW_IDS)
def test_smoothed_converges_to_exact(law):
    grid = dense_grid(law)
    exact = values(lambda x: law.fn(x, None))(grid)
    errs = [np.max(np.abs(values(lambda x, w=w: law.fn(x, w))(grid) - exact)) / law.scale for w in WIDTHS]
    for w, err in zip(WIDTHS, errs, strict=True):
        assert 0 < err <= 13 * w  # O(w) or better
    for coarse, fine in zip(errs[:-1], errs[1:], strict=True):
        assert fine <= coarse / 8  # w / 10 gives at least ~ 10 times less error
    if law.name == "f_v":  # the only law whose deviation is of first order
        ratios = [coarse / fine for coarse, fine in zip(errs[:-1], errs[1:], strict=True)]
        assert ratios == pytest.approx([10, 10], rel=0.05)


@pytest.mark.parametrize("G_, N", FV_PARAMS)
@pytest.mark.parametrize("w", WIDTHS)
def test_smoothed_force_velocity_offset_at_zero(w, G_, N):
    """The largest deviation of f_v is at u = 0: both branches are shifted by w/2 onto the other side,
    f_s(0) - 1 = ((N - 1)(1 + 7.56 G) - (1 + G)) w / 2 + O(w^2) (12.5 w for the defaults)."""
    dev = float(laws.force_velocity(0.0, G_, N, w)) - 1
    assert dev == pytest.approx(((N - 1) * (1 + 7.56 * G_) - (1 + G_)) * w / 2, rel=30 * w)


@pytest.mark.parametrize("c2, c3, eps_c", ELASTIC_PARAMS[:2])
@pytest.mark.parametrize("w", WIDTHS)
def test_smoothed_elastic_deviation_at_kinks(w, c2, c3, eps_c):
    """At eps = 0: c1 (w/2)^c2 from the toe plus c3 w^2/(4 eps_C) from the linear branch's tail;
    at eps_C: O(w^2) since the slopes match there."""
    c1, _ = laws.elastic_constants(c2, c3, eps_c)
    at_zero = float(laws.elastic_stress(0.0, c2, c3, eps_c, w))
    assert at_zero == pytest.approx(c1 * (w / 2) ** c2 + c3 * w * w / (4 * eps_c), rel=0.02)
    dev_c = float(laws.elastic_stress(eps_c, c2, c3, eps_c, w)) - sigma_at_eps_c(c2, c3, eps_c)
    # sigma_s(eps_C) - sigma(eps_C) = c3 w^2 (1 + c2) / (8 eps_C) + O(w^3), from a Taylor expansion.
    assert dev_c == pytest.approx(c3 * w * w * (1 + c2) / (8 * eps_c), rel=0.02)


def test_smoothed_relative_error_away_from_kinks():
    w, far = 1e-5, 1e-2  # far = 1000 w
    for eps_c in (EPS_C_TENDON, EPS_C_PE):
        eps = np.concatenate([np.linspace(far, eps_c - far, 2001), np.linspace(eps_c + far, 0.5, 2001)])
        exact = values(lambda x, e=eps_c: laws.elastic_stress(x, C2, C3, e))(eps)
        smooth = values(lambda x, e=eps_c: laws.elastic_stress(x, C2, C3, e, w))(eps)
        assert np.max(np.abs(smooth / exact - 1)) < 1e-6
        # Slack side: the exact law is 0, the smoothed one a tail ~ c3 w^2 / (4 |eps - eps_C|).
        slack = np.linspace(-0.5, -far, 2001)
        tail = values(lambda x, e=eps_c: laws.elastic_stress(x, C2, C3, e, w))(slack)
        assert np.all(tail > 0)
        assert np.max(tail) < 1e-6 * sigma_at_eps_c(C2, C3, eps_c)

    u = np.concatenate([np.linspace(-1.0, -far, 2001), np.linspace(far, 50, 2001)])
    exact = values(lambda x: laws.force_velocity(x, G, N_ECC))(u)
    smooth = values(lambda x: laws.force_velocity(x, G, N_ECC, w))(u)
    assert np.max(np.abs(smooth - exact)) < 1e-7  # f_v(-1) = 0: relative error meaningless there
    big = np.abs(exact) > 0.05
    assert np.max(np.abs(smooth[big] / exact[big] - 1)) < 1e-6

    l_ce = np.linspace(0.0, 2 * L_OPT, 4001)
    exact = values(lambda x: laws.force_length(x, L_OPT, FL_WIDTH))(l_ce)
    smooth = values(lambda x: laws.force_length(x, L_OPT, FL_WIDTH, w))(l_ce)
    assert np.max(np.abs(smooth / exact - 1)) < 1e-6  # everywhere, also at l_opt (only C2 kink)


# --- smoothness and finiteness -----------------------------------------------------------------

@pytest.mark.parametrize("w", WIDTHS)
@pytest.mark.parametrize("law", LAWS, ids=LAW_IDS)
def test_smoothed_laws_are_c2_across_kinks(law, w):
    fd = derivatives(lambda x: law.fn(x, w))
    for k in law.kinks:
        s = np.linspace(-30, 30, 6001)  # in units of w
        f, df, ddf = fd(k + law.unit * w * s)
        step = s[1] - s[0]  # in units of w
        for g in (f, df, ddf):
            assert np.all(np.isfinite(g))
        # Consecutive differences bounded by C max|g| step / w: no jump in f, f' or f''.
        for g in (f, df, ddf):
            assert jump_ratio(g, step) < 5  # at most about 1, measured


def test_jump_detector_flags_the_exact_kinks():
    """The criterion above is not vacuous: the exact laws' kinks fail it."""
    s = np.linspace(-30, 30, 6001)
    step = s[1] - s[0]
    w = 1e-4
    _, dfv, _ = derivatives(lambda u: laws.force_velocity(u, G, N_ECC))(w * s)
    assert jump_ratio(dfv, step) > 20  # f_v' jumps from 1 + G to (N - 1)(1 + 7.56 G)
    _, _, dds = derivatives(lambda e: laws.elastic_stress(e, C2, C3, EPS_C_TENDON))(EPS_C_TENDON + w * s)
    assert jump_ratio(dds, step) > 20  # sigma'' jumps to 0 at eps_C


@pytest.mark.parametrize("w", (None, *WIDTHS, 1e-6))
def test_laws_finite_everywhere(w):
    for eps_c in (EPS_C_TENDON, EPS_C_PE):
        eps = kink_points((0.0, eps_c), (-2.0, 1.0)) + [-0.5, -1.0]
        for g in derivatives(lambda x, e=eps_c: laws.elastic_stress(x, C2, C3, e, w))(eps):
            assert np.all(np.isfinite(g))
    special = [-1 / G, 1 / G, -1 / (7.56 * G), 1 / (7.56 * G), -1.0]
    u = (kink_points((0.0,), (-50.0, 50.0)) + special + [s * (1 + d) for s in special for d in (-1e-9, 1e-9)]
         + [-50.0, 50.0, 1e6, -1e6])
    for g in derivatives(lambda x: laws.force_velocity(x, G, N_ECC, w))(u):
        assert np.all(np.isfinite(g))
    l_ce = kink_points((L_OPT,), (0.0, 3 * L_OPT))
    for g in derivatives(lambda x: laws.force_length(x, L_OPT, FL_WIDTH, w))(l_ce):
        assert np.all(np.isfinite(g))


def test_smoothed_elastic_finite_for_small_widths_on_the_slack_side():
    """laws.py promises the smoothed toe stays strictly inside (0, eps_C) for any w > 0. In floating
    point, 0.5 (x + sqrt(x^2 + w^2)) loses all digits once w^2 / |x| ~ |x| 1e-16, i.e. for
    eps below about -(w^2 eps_C / 4e-16)^(1/3): sigma'' is NaN from eps ~ -0.2 and sigma itself from
    eps ~ -0.33 at w = 1e-8 (tendon), from -1.0 / -1.4 at w = 1e-7 (at the default 1e-4 only beyond
    -100). The PE at lambda = 1.4 sits at eps_PE ~ -0.29 during the whole jump."""
    eps = np.linspace(-1.0, 0.0, 1001)
    for eps_c in (EPS_C_TENDON, EPS_C_PE):
        f, df, ddf = derivatives(lambda x, e=eps_c: laws.elastic_stress(x, C2, C3, e, 1e-8))(eps)
        assert np.all(np.isfinite(f)) and np.all(f >= 0)
        assert np.all(np.isfinite(df)) and np.all(np.isfinite(ddf))


# --- monotonicity and sign (hypothesis) ---------------------------------------------------------

SETTINGS = settings(max_examples=200, deadline=None, database=None)
WIDTH_OR_EXACT = st.sampled_from([None, *WIDTHS])


def near(points, spread, lo, hi):
    """Floats in [lo, hi], half of them within ``spread`` of one of ``points``."""
    around = st.builds(lambda k, d: k + d, st.sampled_from(points), st.floats(-spread, spread))
    return st.one_of(st.floats(lo, hi), around)


STRAIN = near([0.0, EPS_C_TENDON, EPS_C_PE], 1e-3, -0.5, 0.5)
VELOCITY = near([0.0, -1.0, -1 / G, -1 / (7.56 * G)], 1e-3, -50.0, 50.0)


def ordered(a, b):
    return (a, b) if a <= b else (b, a)


# Monotone up to rounding: the branch sums (and 0.5 (x + sqrt(x^2 + w^2)) on the slack side) are not
# monotone to the last bit, e.g. sigma_s(-0.28417063) > sigma_s(nextafter(-0.28417063, inf)).
ROUNDING = 1e-12


@SETTINGS
@given(a=STRAIN, b=STRAIN, eps_c=st.sampled_from([EPS_C_TENDON, EPS_C_PE]), w=WIDTH_OR_EXACT)
def test_elastic_monotone_and_nonnegative(a, b, eps_c, w):
    a, b = ordered(a, b)
    sa, sb = (float(laws.elastic_stress(e, C2, C3, eps_c, w)) for e in (a, b))
    assert sa >= 0 and sb >= 0
    assert sa <= sb + ROUNDING * C3
    if w is not None:
        assert sa > 0  # the smoothed law is never exactly slack


@SETTINGS
@given(a=VELOCITY, b=VELOCITY, N=st.sampled_from([1.4, 1.8, 2.2]), w=WIDTH_OR_EXACT)
def test_force_velocity_monotone(a, b, N, w):
    a, b = ordered(a, b)
    fa, fb = (float(laws.force_velocity(u, G, N, w)) for u in (a, b))
    assert fa <= fb + ROUNDING
    assert fb <= laws.eccentric_limit(G, N) + ROUNDING


@SETTINGS
@given(l_ce=st.floats(0.0, 3 * L_OPT), w=WIDTH_OR_EXACT)
def test_force_length_is_bounded_and_peaks_at_l_opt(l_ce, w):
    f = float(laws.force_length(l_ce, L_OPT, FL_WIDTH, w))
    assert 0 <= f <= 1
    assert f <= float(laws.force_length(L_OPT + (l_ce - L_OPT) / 2, L_OPT, FL_WIDTH, w)) + ROUNDING


# --- force-length -----------------------------------------------------------------------------

def test_exact_force_length_is_models_formula():
    pts = kink_points((L_OPT, L_OPT * (1 - FL_WIDTH), L_OPT * (1 + FL_WIDTH)), (0.0, 3 * L_OPT))
    ref = [ref_force_length(x, L_OPT, FL_WIDTH) for x in pts]
    assert [float(laws.force_length(x, L_OPT, FL_WIDTH)) for x in pts] == pytest.approx(ref, rel=1e-12)
    assert list(values(lambda x: laws.force_length(x, L_OPT, FL_WIDTH))(pts)) == pytest.approx(ref, rel=1e-12)
    assert float(laws.force_length(L_OPT, L_OPT, FL_WIDTH)) == 1.0
    for side in (-1, 1):
        l_edge = L_OPT * (1 + side * FL_WIDTH)
        assert float(laws.force_length(l_edge, L_OPT, FL_WIDTH)) == pytest.approx(0.05, rel=1e-12)
        assert float(laws.force_length(l_edge, L_OPT, FL_WIDTH, 1e-4)) == pytest.approx(0.05, rel=1e-6)
    for w in WIDTHS:
        assert float(laws.force_length(L_OPT, L_OPT, FL_WIDTH, w)) == 1.0


# --- the NaN-free derivative of the exact elastic law at eps <= 0 -------------------------------

@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
@pytest.mark.parametrize("symbolic_c2", [False, True])
def test_exact_elastic_derivative_is_zero_not_nan_when_slack(sym, symbolic_c2):
    eps, c2s, c3s, ecs = sym.sym("eps"), sym.sym("c2"), sym.sym("c3"), sym.sym("eps_c")
    c2 = c2s if symbolic_c2 else C2
    sigma = laws.elastic_stress(eps, c2, c3s, ecs)
    d_eps = ca.jacobian(sigma, eps)
    fun = ca.Function("f", [eps, c2s, c3s, ecs], [d_eps, ca.jacobian(d_eps, eps), ca.jacobian(sigma, c2s)])
    for e in (0.0, -1e-300, -1e-12, -1e-3, -0.5, -2.0):
        d1, d2, dc2 = (float(v) for v in fun(e, C2, C3, EPS_C_TENDON))
        assert d1 == 0.0  # not NaN
        assert d2 == 0.0  # the floor also keeps sigma'' and d sigma / d c2 finite where slack
        assert dc2 == 0.0
    c1, _ = ref_constants(C2, C3, EPS_C_TENDON)
    for e in (1e-6, 1e-3, 0.02):  # toe: c1 c2 eps^(c2 - 1)
        assert float(fun(e, C2, C3, EPS_C_TENDON)[0]) == pytest.approx(c1 * C2 * e ** (C2 - 1), rel=1e-12)
    for e in (0.04, 0.3):  # linear branch
        assert float(fun(e, C2, C3, EPS_C_TENDON)[0]) == pytest.approx(C3, rel=1e-10)


@pytest.mark.parametrize("G_, N", [(5.0, 1.8), (3.0, 1.4), (5.0, 2.2)])
def test_inverse_force_velocity_undoes_the_exact_law(G_, N):
    for u in (-0.99, -0.5, -0.1, 0.0, 0.05, 0.4, 3.0, 50.0):
        f = float(laws.force_velocity(u, G_, N))
        assert float(laws.force_velocity_inverse(f, G_, N)) == pytest.approx(u, rel=1e-9, abs=1e-12)
    # the smoothed inverse: close away from f = 1, increasing everywhere
    fs = np.linspace(-1 / G_ + 1e-3, laws.eccentric_limit(G_, N) - 1e-3, 2001)
    us = np.array([float(laws.force_velocity_inverse_smooth(f, G_, N, 1e-4)) for f in fs])
    assert np.all(np.diff(us) > 0)
    far = np.abs(fs - 1) > 0.05
    exact = np.array([float(laws.force_velocity_inverse(f, G_, N)) for f in fs])
    assert np.max(np.abs(us[far] - exact[far]) / np.maximum(np.abs(exact[far]), 1)) < 1e-4


def test_force_form_of_the_model_matches_the_velocity_form():
    """Same state, f = f_v(v): the force form's v_CE and its equilibrium residual match."""
    import dataclasses

    from longjump_ocp.config import Config
    from longjump_ocp.model import ModelStructure, build_model

    vel = build_model(ModelStructure(exact=True))
    force = build_model(dataclasses.replace(ModelStructure(exact=True), algebraic="force"))
    p = Config().vector()
    x = [-0.45, 1.03, 8.7, 0.05, 0.0799]
    for v in (-0.8, -0.1, 0.3, 0.7):
        f = float(laws.force_velocity(v / Config().geometry.v_max, 5.0, 1.8))
        ode_v, alg_v = (np.asarray(a).ravel() for a in vel.dae_function(x, v, p))
        ode_f, alg_f = (np.asarray(a).ravel() for a in force.dae_function(x, f, p))
        np.testing.assert_allclose(ode_f, ode_v, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(alg_f, alg_v, rtol=1e-10, atol=1e-12)


def test_the_laws_are_coded_only_in_laws_py():
    """The force-velocity constants (7.56), the force-length law (ln 0.05) and the limits of the
    force-velocity law are written only in laws.py (in code: text may quote them); every other
    module calls it."""
    import io
    import re
    import tokenize
    from pathlib import Path

    package = Path(__file__).parent.parent / "longjump_ocp"
    law = re.compile(r"7\.56|log \( 0\.05 \)|- 1 / G\b|\( N - 1 \)")
    text = {tokenize.STRING, tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE,
            *(getattr(tokenize, n) for n in ("FSTRING_START", "FSTRING_MIDDLE", "FSTRING_END")
              if hasattr(tokenize, n))}
    offenders = []
    for path in sorted(package.rglob("*.py")):
        if path.name == "laws.py":
            continue
        lines: dict[int, list[str]] = {}
        for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
            if tok.type not in text:
                lines.setdefault(tok.start[0], []).append(tok.string)
        offenders += [f"{path.relative_to(package)}:{n}: {' '.join(toks)}" for n, toks in lines.items()
                      if law.search(" ".join(toks))]
    assert not offenders, "\n".join(offenders)
    assert law.search(" ".join(["return", "-", "1", "/", "G"]))  # the pattern finds a re-coded limit
