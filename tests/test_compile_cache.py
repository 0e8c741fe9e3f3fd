"""The compiled-kernel cache repairs itself: damaged libraries are rebuilt, never loaded.

Every test uses its own cache folder ($LONGJUMP_OCP_CACHE), never the user's. A probe function stands
in for the batch kernels (same code path, compiles in a fraction of a second)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import casadi as ca
import pytest

# In a fresh interpreter: compile the probe through batch._compile (the path the kernels take) and
# print its value; warnings go to stderr.
PROBE = """
import casadi as ca
from longjump_ocp import batch
x = ca.SX.sym("x", 2)
f = ca.Function("probe", [x], [ca.sin(x[0]) * ca.exp(x[1]) + x[0] ** 1.75])
g = batch._compile(f)
print(repr(float(g([0.3, -1.0]))), type(g).__name__, g.is_a("External"))
"""
EXPECTED = 0.3 ** 1.75 + __import__("math").sin(0.3) * __import__("math").exp(-1.0)


def _probe(cache) -> subprocess.CompletedProcess:
    env = dict(os.environ, LONGJUMP_OCP_CACHE=str(cache))
    return subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120)


def _value(proc) -> float:
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-400:])
    value, _, external = proc.stdout.split()
    assert external == "True"  # the compiled library, not the interpreted fallback
    return float(value)


def _the_lib(cache):
    libs = list(cache.glob("probe_*.so"))
    assert len(libs) == 1, libs
    return libs[0]


def _probe_function():
    import casadi as ca

    x = ca.SX.sym("x", 2)
    return ca.Function("probe", [x], [ca.sin(x[0]) * ca.exp(x[1]) + x[0] ** 1.75])


@pytest.mark.parametrize("damage", ["truncate", "flip", "empty", "foreign"])
def test_a_damaged_cached_library_is_rebuilt_not_loaded(tmp_path, damage):
    """Was: a truncated library in the cache made every later run die with "Bus error" (exit 135)."""
    assert _value(_probe(tmp_path)) == pytest.approx(EXPECTED, rel=1e-14)
    lib = _the_lib(tmp_path)
    data = lib.read_bytes()
    if damage == "truncate":
        lib.write_bytes(data[: len(data) // 3])
    elif damage == "flip":
        i = len(data) // 2
        lib.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])
    elif damage == "empty":
        lib.write_bytes(b"")
    else:  # not a library of this machine at all
        lib.write_bytes(b"\x7fELF" + b"\x00" * 60 + os.urandom(2000))
    proc = _probe(tmp_path)
    assert _value(proc) == pytest.approx(EXPECTED, rel=1e-14)
    warned = [line for line in proc.stderr.splitlines() if "rebuilding" in line]
    assert len(warned) == 1 and lib.name in warned[0]
    assert lib.read_bytes() != b"" and len(lib.read_bytes()) >= len(data) // 2
    proc = _probe(tmp_path)  # repaired: the next run loads it silently
    assert _value(proc) == pytest.approx(EXPECTED, rel=1e-14) and "rebuilding" not in proc.stderr


def test_the_record_is_checked_before_loading(tmp_path, monkeypatch):
    from longjump_ocp import compile_cache

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    f = _probe_function()
    g = compile_cache._compile(f)
    lib = _the_lib(tmp_path)
    record = json.loads(lib.with_name(lib.name + ".json").read_text())
    assert record["size"] == lib.stat().st_size
    assert compile_cache.damage(lib) is None
    lib.with_name(lib.name + ".json").unlink()  # a library without its record is not trusted
    assert "record" in compile_cache.damage(lib)

    loaded = []
    real = compile_cache.ca.external
    monkeypatch.setattr(compile_cache.ca, "external", lambda *a: loaded.append(a) or real(*a))
    with pytest.warns(UserWarning, match="rebuilding"):
        h = compile_cache._compile(f)
    assert len(loaded) == 1 and compile_cache.damage(lib) is None  # rebuilt, then loaded once
    assert float(h([2.0, 0.5])) == pytest.approx(float(g([2.0, 0.5])), rel=1e-14)


def test_a_library_that_passes_the_check_but_does_not_load_is_rebuilt(tmp_path, monkeypatch):
    from longjump_ocp import compile_cache

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    f = _probe_function()
    compile_cache._compile(f)
    real, calls = compile_cache.ca.external, []

    def flaky(*a):
        calls.append(a)
        if len(calls) == 1:
            raise RuntimeError("cannot load shared library: invalid ELF header")
        return real(*a)

    monkeypatch.setattr(compile_cache.ca, "external", flaky)
    with pytest.warns(UserWarning, match="does not load"):
        g = compile_cache._compile(f)
    assert len(calls) == 2 and g.is_a("External")


def test_two_processes_compiling_into_an_empty_cache_both_get_a_working_library(tmp_path):
    env = dict(os.environ, LONGJUMP_OCP_CACHE=str(tmp_path))
    procs = [subprocess.Popen([sys.executable, "-c", PROBE], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert _value(subprocess.CompletedProcess(p.args, p.returncode, out, err)) == pytest.approx(
            EXPECTED, rel=1e-14)
        assert "rebuilding" not in err and "not compiled" not in err
    from longjump_ocp import compile_cache

    assert compile_cache.damage(_the_lib(tmp_path)) is None
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == []  # no temporary files left behind


def test_without_gcc_the_interpreted_function_is_used_with_one_warning(tmp_path, monkeypatch):
    from longjump_ocp import compile_cache

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    monkeypatch.setattr(compile_cache, "_NO_COMPILER", [])
    f = _probe_function()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        g = compile_cache._compile(f)
        h = compile_cache._compile(ca.Function("other", [x := ca.SX.sym("x")], [2 * x]))
    # one warning for the whole process, naming gcc (was: one raw warning per kernel)
    assert g is f and h.name() == "other" and len(caught) == 1
    assert "gcc not found" in str(caught[0].message) and "interpreted" in str(caught[0].message)
