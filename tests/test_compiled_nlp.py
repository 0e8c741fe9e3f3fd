"""The NLP compiled to C once (longjump_ocp/ocp/compiled.py): a later call loads the library without
building the NLP and solves to the symbolic NLP's answer; a damaged library is rebuilt, never loaded;
each compile policy does what it says; concurrent runs compile one key once.

Every test uses its own cache folder ($LONGJUMP_OCP_CACHE) and sets the policy itself. A parametric
Rosenbrock NLP stands in for the collocation NLP (the same code path, gcc compiles it in a fraction of
a second); one test compiles the real collocation NLP at N = 4 in a fresh process."""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import subprocess
import sys
import textwrap
import time
import warnings

import casadi as ca
import numpy as np
import pytest

from longjump_ocp import compile_cache
from longjump_ocp.config import ConfigError
from longjump_ocp.ocp import compiled

OPTIONS = {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12}, "print_time": False}
#: The constrained Rosenbrock problem min (1 - x0)^2 + p (x1 - x0^2)^2 subject to -1 <= x0 + x1 <= 0.5.
ARGS = {"x0": [-1.0, 1.0], "p": 100.0, "lbg": -1.0, "ubg": 0.5}
KEY = "rosenbrock with a parameter"


def rosenbrock() -> dict:
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    return {"x": x, "p": p, "f": (1 - x[0]) ** 2 + p * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}


class Builds:
    """A build() that counts its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self) -> dict:
        self.calls += 1
        return rosenbrock()


def unbuildable() -> dict:
    raise AssertionError("the NLP was built although its library is in the cache")


def answer(solver) -> np.ndarray:
    r = solver(**ARGS)
    assert solver.stats()["success"]
    return np.concatenate([np.asarray(r[k]).ravel() for k in ("x", "f", "lam_g", "lam_x")])


SYMBOLIC = None


def symbolic() -> np.ndarray:
    """The answer of the symbolic NLP, solved by IPOPT directly (the independent truth)."""
    global SYMBOLIC
    if SYMBOLIC is None:
        SYMBOLIC = answer(ca.nlpsol("truth", "ipopt", rosenbrock(), OPTIONS))
    return SYMBOLIC


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(compile_cache.CACHE_ENV, str(tmp_path))
    return tmp_path


def policy(monkeypatch, value: str) -> None:
    monkeypatch.setenv(compiled.POLICY_ENV, value)


def hidden(folder) -> list[str]:
    """Temporary files (private copies, locks, sources) left in the cache."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") or p.suffix in (".lock", ".log"))


def test_wait_compiles_and_a_later_call_loads_the_library_without_building(cache, monkeypatch):
    policy(monkeypatch, "wait")
    build = Builds()
    first = compiled.nlp_solver("first", KEY, build, OPTIONS)
    lib = compiled.compiled_path(KEY)
    assert build.calls == 1 and lib.parent == cache and compile_cache.damage(lib) is None
    later = compiled.nlp_solver("later", KEY, unbuildable, OPTIONS)
    np.testing.assert_allclose(answer(first), symbolic(), rtol=0, atol=1e-10)
    np.testing.assert_allclose(answer(later), symbolic(), rtol=0, atol=1e-10)
    assert hidden(cache) == []  # the private copies are removed once loaded


def test_the_library_serves_other_ipopt_options(cache, monkeypatch):
    """One library per NLP: it holds the exact Hessian even when the first solver used L-BFGS."""
    policy(monkeypatch, "wait")
    lbfgs = {**OPTIONS, "ipopt": {**OPTIONS["ipopt"], "hessian_approximation": "limited-memory"}}
    compiled.nlp_solver("lbfgs", KEY, Builds(), lbfgs)
    exact = compiled.nlp_solver("exact", KEY, unbuildable, OPTIONS)
    np.testing.assert_allclose(answer(exact), symbolic(), rtol=0, atol=1e-10)


def test_expand_is_left_out_for_the_library(cache, monkeypatch):
    """nlpsol's expand applies to the symbolic NLP; the compiled functions are served as they are."""
    policy(monkeypatch, "wait")
    expanded = {**OPTIONS, "expand": True}
    first = compiled.nlp_solver("first", KEY, Builds(), expanded)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        later = compiled.nlp_solver("later", KEY, unbuildable, expanded)
    for solver in (first, later):
        np.testing.assert_allclose(answer(solver), symbolic(), rtol=0, atol=1e-10)


def test_bad_options_raise_without_blaming_the_library(cache, monkeypatch):
    policy(monkeypatch, "wait")
    compiled.nlp_solver("first", KEY, Builds(), OPTIONS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "does not load; rebuilding" warning
        with pytest.raises(RuntimeError, match="No such IPOPT option"):
            compiled.nlp_solver("bad", KEY, Builds(), {"ipopt": {"no_such_option": 1}})
    assert compile_cache.damage(compiled.compiled_path(KEY)) is None


@pytest.mark.parametrize("damage", ["truncate", "edit"])
def test_a_damaged_library_is_rebuilt_with_one_warning_never_loaded(cache, monkeypatch, damage):
    policy(monkeypatch, "wait")
    compiled.nlp_solver("first", KEY, Builds(), OPTIONS)
    lib = compiled.compiled_path(KEY)
    data = lib.read_bytes()
    if damage == "truncate":
        bad = data[: len(data) // 2]
    else:
        i = len(data) // 2
        bad = data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:]
    lib.write_bytes(bad)
    loaded, real = [], compile_cache._load
    monkeypatch.setattr(compile_cache, "_load", lambda *a: loaded.append(a[2]) or real(*a))
    build = Builds()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        solver = compiled.nlp_solver("again", KEY, build, OPTIONS)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1 and "damaged" in messages[0] and "rebuilding" in messages[0], messages
    assert build.calls == 1 and compile_cache.damage(lib) is None
    assert loaded == [lib.read_bytes()] and bad not in loaded  # only the rebuilt library was loaded
    np.testing.assert_allclose(answer(solver), symbolic(), rtol=0, atol=1e-10)


def test_off_never_writes_nor_loads_a_library(cache, monkeypatch):
    policy(monkeypatch, "wait")
    compiled.nlp_solver("first", KEY, Builds(), OPTIONS)
    compiled.compiled_path(KEY).unlink()
    policy(monkeypatch, "off")
    build = Builds()
    solver = compiled.nlp_solver("off", KEY, build, OPTIONS)
    assert build.calls == 1 and list(cache.glob("*.so")) == [] and hidden(cache) == []
    np.testing.assert_allclose(answer(solver), symbolic(), rtol=0, atol=1e-10)
    compiled.wait_for_compiles()
    assert list(cache.glob("*.so")) == []


def test_background_returns_the_symbolic_solver_and_the_library_appears_later(cache, monkeypatch):
    policy(monkeypatch, "background")
    build = Builds()
    solver = compiled.nlp_solver("now", KEY, build, OPTIONS)
    assert build.calls == 1
    child = compiled._CHILDREN[-1].pid  # the compiler, still starting up (importing CasADi)
    with contextlib.suppress(ProcessLookupError):
        assert os.getpriority(os.PRIO_PROCESS, child) == 19  # it leaves the cores to the solve
    np.testing.assert_allclose(answer(solver), symbolic(), rtol=0, atol=1e-10)
    lib = compiled.compiled_path(KEY)
    deadline = time.monotonic() + 120
    while compile_cache.damage(lib) is not None or os.path.exists(lib.with_name(lib.name + ".lock")):
        assert time.monotonic() < deadline, (compile_cache.damage(lib), sorted(os.listdir(cache)))
        time.sleep(0.1)
    compiled.wait_for_compiles()  # reap the child
    assert hidden(cache) == []  # its serialised NLP, lock and log are gone
    later = compiled.nlp_solver("later", KEY, unbuildable, OPTIONS)
    np.testing.assert_allclose(answer(later), symbolic(), rtol=0, atol=1e-10)


def test_a_library_being_published_under_its_lock_is_not_called_damaged(cache, monkeypatch):
    policy(monkeypatch, "background")
    lib = compiled.compiled_path(KEY)
    lib.write_bytes(b"\x7fELF half written")  # no record yet: the compiler publishes it next
    assert compiled._lock(lib, os.getpid())
    build, started = Builds(), len(compiled._CHILDREN)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        solver = compiled.nlp_solver("meanwhile", KEY, build, OPTIONS)
    assert build.calls == 1 and len(compiled._CHILDREN) == started  # no second compiler started
    np.testing.assert_allclose(answer(solver), symbolic(), rtol=0, atol=1e-10)
    compiled._unlock(lib, os.getpid())


def test_a_lock_is_held_once_and_a_stale_one_is_taken_over(cache, monkeypatch):
    lib = compiled.compiled_path(KEY)
    assert compiled._lock(lib, os.getpid()) and not compiled._lock(lib, os.getpid())
    compiled._unlock(lib, os.getpid())
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    lib.with_name(lib.name + ".lock").write_text(str(gone.pid))  # left by a killed compiler
    policy(monkeypatch, "wait")
    compiled.nlp_solver("first", KEY, Builds(), OPTIONS)
    assert compile_cache.damage(lib) is None and hidden(cache) == []


# In a fresh interpreter: the Rosenbrock NLP through nlp_solver; prints its answer.
TWICE = textwrap.dedent("""
    import sys, numpy as np
    sys.path.insert(0, {tests!r})
    from test_compiled_nlp import KEY, OPTIONS, Builds, answer
    from longjump_ocp.ocp import compiled
    print(repr(answer(compiled.nlp_solver("s", KEY, Builds(), OPTIONS)).tolist()))
""")


def test_two_processes_compiling_one_key_run_gcc_once(cache, tmp_path_factory):
    bin_dir, log = tmp_path_factory.mktemp("bin"), tmp_path_factory.mktemp("log") / "gcc.log"
    gcc = bin_dir / "gcc"  # the real gcc, slowed down so that the two compilations overlap
    gcc.write_text(f'#!/bin/sh\necho "$@" >> {log}\nsleep 2\nexec {shutil.which("gcc")} "$@"\n')
    gcc.chmod(gcc.stat().st_mode | stat.S_IXUSR)
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}",
               **{compile_cache.CACHE_ENV: str(cache), compiled.POLICY_ENV: "wait"})
    code = TWICE.format(tests=os.path.dirname(__file__))
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=180) for p in procs]
    for p, (out, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err[-600:]
        np.testing.assert_allclose(eval(out), symbolic(), rtol=0, atol=1e-10)
    assert len(log.read_text().splitlines()) == 1  # one compilation, the other process loaded it
    assert compile_cache.damage(compiled.compiled_path(KEY)) is None and hidden(cache) == []


def test_a_bad_policy_is_refused_in_one_line(cache, monkeypatch):
    policy(monkeypatch, "sometimes")
    with pytest.raises(ConfigError) as err:
        compiled.nlp_solver("s", KEY, unbuildable, OPTIONS)
    message = str(err.value)
    assert len(message.splitlines()) == 1 and message.startswith(f"{compiled.POLICY_ENV}='sometimes'")
    assert all(p in message for p in compiled.POLICIES)


# The collocation NLP of configs/optimal_technique.yaml at N = 4 through nlp_solver in a fresh process
# whose build() fails: prints the solution.
LATER = textwrap.dedent("""
    import sys, numpy as np
    from longjump_ocp.ocp import compiled
    args = dict(np.load(sys.argv[1]))
    def build():
        raise SystemExit("the NLP was built")
    solver = compiled.nlp_solver("later", sys.argv[2], build, {"print_time": False,
                                 "ipopt": {"print_level": 0, "sb": "yes", "mu_init": 1e-3}})
    r = solver(**args)
    assert solver.stats()["success"], solver.stats()["return_status"]
    print(repr(np.asarray(r["x"]).ravel().tolist()))
""")


@pytest.mark.slow  # gcc on the collocation NLP's C code: 10 s or more
def test_the_collocation_nlp_compiled_once_is_loaded_by_a_later_process(cache, monkeypatch, tmp_path_factory):
    from longjump_ocp.ocp import load_problem
    from longjump_ocp.ocp.solver import nlp_bounds, problem_solvers
    from longjump_ocp.simulate import simulate_without_check

    cfg, problem = load_problem("optimal_technique")
    tr = problem_solvers(cfg, problem, "tendon_slack", 4)[0]
    sim = simulate_without_check(cfg)
    lbw, ubw, lbg, ubg = nlp_bounds(tr, cfg, problem)
    w0 = tr.guess_from([problem.decisions[0].guess], sim.summary["contact_time"], sim.series,
                       tr.model.algebraic_series(sim.series, cfg))
    args = dict(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, p=np.asarray(cfg.vector()))
    nlp = {"x": tr.w, "f": -tr.distance, "g": tr.g, "p": tr.p_nlp}
    options = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "mu_init": 1e-3}}
    truth = ca.nlpsol("truth", "ipopt", nlp, options)(**args)
    policy(monkeypatch, "wait")
    key = "optimal_technique, tendon slack, N = 4"
    compiled.nlp_solver("first", key, lambda: nlp, options)
    saved = tmp_path_factory.mktemp("args") / "args.npz"
    np.savez(saved, **args)
    proc = subprocess.run([sys.executable, "-c", LATER, str(saved), key], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-600:]
    np.testing.assert_allclose(eval(proc.stdout), np.asarray(truth["x"]).ravel(), rtol=0, atol=1e-10)


OPTIMUM = textwrap.dedent("""
    import sys
    from longjump_ocp.ocp import load_problem, optimize
    from longjump_ocp.ocp.transcription import Transcription

    if sys.argv[1] == "loaded":  # the NLP must come from the library: building its graph fails
        def refuse(self):
            raise AssertionError("the NLP's graph was built")
        Transcription._build = refuse
    cfg, problem = load_problem("optimal_technique")
    problem = problem.with_settings(intervals=6, refine_check=False, global_points=0, multistart=(),
                                    verify_tolerance=0.05)
    res = optimize(cfg, problem)
    assert res.ok, res.summary.get("reason")
    print(repr([res.distance, res.decision["touchdown.angle_of_attack"], res.summary["phases"]["build"]]))
""")


@pytest.mark.slow  # gcc on a (small) collocation NLP's C code, two whole processes
def test_an_optimum_of_a_later_process_comes_from_the_library_without_building_the_nlp(cache):
    """The one solve path on the compiled cache: a first process compiles the NLP (policy wait), a
    later one optimises without building its graph and finds the same optimum to the last digit."""
    env = {**os.environ, "LONGJUMP_OCP_CACHE": str(cache), "LONGJUMP_OCP_NLP_COMPILE": "wait"}

    def run(mode):
        proc = subprocess.run([sys.executable, "-c", OPTIMUM, mode], capture_output=True, text=True,
                              timeout=600, env=env)
        assert proc.returncode == 0, proc.stderr[-800:]
        return eval(proc.stdout)

    first = run("compiles")
    assert list(cache.glob("nlp_*.so"))
    later = run("loaded")
    assert later[:2] == first[:2]
