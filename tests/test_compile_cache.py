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


# --------------------------------------------------------------------------- what a reader can meet
# Each case runs the probe in its own process: a crash (SIGBUS, an OOM kill) or a hang fails the test
# instead of ending the test run.

def _rewrite_record(lib, data: bytes) -> None:
    """Make the sidecar agree with ``data`` (size and SHA-256), as a consistent rewrite would."""
    import hashlib

    side = lib.with_name(lib.name + ".json")
    record = json.loads(side.read_text())
    record.update(size=len(data), sha256=hashlib.sha256(data).hexdigest())
    side.write_text(json.dumps(record))


def _rebuilt_once(proc, lib) -> None:
    assert _value(proc) == pytest.approx(EXPECTED, rel=1e-14)
    warned = [line for line in proc.stderr.splitlines() if "rebuilding" in line]
    assert len(warned) == 1 and lib.name in warned[0], proc.stderr[-600:]
    assert not lib.is_symlink() and lib.is_file()


@pytest.mark.parametrize("keep", [1 / 3, 2 / 3, "all but 64 bytes"])
def test_a_truncated_library_with_a_consistent_record_is_rebuilt_not_loaded(tmp_path, keep):
    """Was: a library cut short whose sidecar was rewritten to match passed the check and the process
    died with SIGBUS ("Bus error", exit 135) in the dynamic loader."""
    assert _value(_probe(tmp_path)) == pytest.approx(EXPECTED, rel=1e-14)
    lib = _the_lib(tmp_path)
    data = lib.read_bytes()
    cut = data[:len(data) - 64] if isinstance(keep, str) else data[:int(len(data) * keep)]
    lib.write_bytes(cut)
    _rewrite_record(lib, cut)
    proc = _probe(tmp_path)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-400:])  # -7: SIGBUS
    _rebuilt_once(proc, lib)
    from longjump_ocp import compile_cache

    assert len(lib.read_bytes()) == len(data) and compile_cache.elf_problem(lib.read_bytes()) is None


def _limited_memory():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))  # a read without end fails fast


@pytest.mark.parametrize("kind", ["symlink to /dev/zero", "symlink out of the cache", "fifo", "folder"])
def test_a_library_that_is_not_a_regular_file_is_rebuilt_not_followed(tmp_path, kind):
    """Was: a symbolic link to /dev/zero in place of a library was read without end (MemoryError or
    an OOM kill) and a FIFO was waited on for ever."""
    cache = tmp_path / "cache"
    assert _value(_probe(cache)) == pytest.approx(EXPECTED, rel=1e-14)
    lib = _the_lib(cache)
    outside = tmp_path / "elsewhere.so"
    os.replace(lib, outside)
    if kind == "symlink to /dev/zero":
        os.symlink("/dev/zero", lib)
    elif kind == "symlink out of the cache":
        os.symlink(outside, lib)  # a working library, but not the cache's own file
    elif kind == "fifo":
        os.mkfifo(lib)
    else:
        lib.mkdir()
    env = dict(os.environ, LONGJUMP_OCP_CACHE=str(cache))
    proc = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                          timeout=120, preexec_fn=_limited_memory)  # a hang is a TimeoutExpired
    if kind == "folder":  # cannot be replaced by a file: one warning, the interpreted function
        assert proc.returncode == 0 and proc.stdout.split()[1:] == ["Function", "False"], proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and lib.name in proc.stderr
        return
    _rebuilt_once(proc, lib)
    assert outside.is_file()  # what the link pointed to is left alone


def test_the_loader_gets_a_private_copy_not_the_cached_file(tmp_path, monkeypatch):
    """A library mapped from the shared cache file dies with SIGBUS if another process truncates that
    file while it is mapped: the loader is given a private copy of the checked bytes."""
    from longjump_ocp import compile_cache

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    f = _probe_function()
    compile_cache._compile(f)
    lib = _the_lib(tmp_path)
    loaded = []
    real = compile_cache.ca.external

    def record(name, path):
        loaded.append((path, open(path, "rb").read()))
        return real(name, path)

    monkeypatch.setattr(compile_cache.ca, "external", record)
    g = compile_cache._compile(f)
    (path, data), = loaded
    assert os.path.abspath(path) != str(lib) and data == lib.read_bytes()
    assert not os.path.exists(path)  # removed once loaded: nothing else can write it
    lib.write_bytes(b"")  # the cached file cut under the loaded function: it still runs
    assert float(g([0.3, -1.0])) == pytest.approx(EXPECTED, rel=1e-14)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def _real_library(tmp_path) -> bytes:
    env = dict(os.environ, LONGJUMP_OCP_CACHE=str(tmp_path))
    subprocess.run([sys.executable, "-c", PROBE], env=env, check=True, capture_output=True, timeout=120)
    return _the_lib(tmp_path).read_bytes()


def test_every_prefix_of_a_library_fails_the_elf_check(tmp_path):
    """The check that stands between a cut library and the loader does not rely on the sidecar: a
    library cut anywhere (headers, code, the section table at its end) is refused by its own ELF
    headers, a whole one passes."""
    from longjump_ocp import compile_cache

    data = _real_library(tmp_path)
    assert compile_cache.elf_problem(data) is None
    cuts = sorted({*range(0, 200), *range(0, len(data), 97), *range(len(data) - 200, len(data))})
    refused = [n for n in cuts if compile_cache.elf_problem(data[:n]) is not None]
    assert refused == cuts


@pytest.mark.parametrize("value", ["", "  ", "relative/cache", "a file", "under a file"])
def test_the_cache_variable_must_name_an_absolute_writable_folder(tmp_path, monkeypatch, value):
    """Was: LONGJUMP_OCP_CACHE='' compiled into the current folder without a word."""
    from longjump_ocp import compile_cache
    from longjump_ocp.config import ConfigError, short

    (tmp_path / "file").write_text("x")
    value = {"a file": str(tmp_path / "file"), "under a file": str(tmp_path / "file" / "sub")}.get(
        value, value)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LONGJUMP_OCP_CACHE", value)
    with pytest.raises(ConfigError) as err:
        compile_cache._compile(_probe_function())
    message = str(err.value)
    assert len(message.splitlines()) == 1 and message.startswith(f"LONGJUMP_OCP_CACHE={short(value)}")
    assert "absolute" in message and "folder" in message
    assert sorted(os.listdir(tmp_path)) == ["file"]  # nothing compiled into the current folder


def test_a_bad_cache_variable_is_one_line_and_exit_2_from_the_command_line(tmp_path):
    config = tmp_path / "s.yaml"
    config.write_text("study:\n  kind: grid\n  x: {key: touchdown.angle_of_attack, start: 60, stop: 70, "
                      "num: 2}\n")
    env = dict(os.environ, LONGJUMP_OCP_CACHE="")
    proc = subprocess.run([sys.executable, "-m", "longjump_ocp.cli", "sweep", str(config)], env=env,
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "LONGJUMP_OCP_CACHE=''" in proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]


def test_a_library_recorded_by_an_earlier_version_is_rebuilt_without_a_warning(tmp_path):
    """Records without the source's hash (written before it was recorded) are not damage."""
    assert _value(_probe(tmp_path)) == pytest.approx(EXPECTED, rel=1e-14)
    lib = _the_lib(tmp_path)
    side = lib.with_name(lib.name + ".json")
    record = json.loads(side.read_text())
    del record["source_sha256"]
    side.write_text(json.dumps(record))
    proc = _probe(tmp_path)
    assert _value(proc) == pytest.approx(EXPECTED, rel=1e-14) and "rebuilding" not in proc.stderr
    assert "source_sha256" in json.loads(side.read_text())


def test_a_library_built_from_another_source_is_rebuilt(tmp_path, monkeypatch):
    from longjump_ocp import compile_cache

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    compile_cache._compile(_probe_function())
    lib = _the_lib(tmp_path)
    assert compile_cache.damage(lib) is None and "source_sha256" in compile_cache.damage(lib, "other C")


def test_a_private_copy_left_by_a_killed_loader_is_removed_at_the_next_load(tmp_path, monkeypatch):
    from longjump_ocp import compile_cache

    monkeypatch.setenv("LONGJUMP_OCP_CACHE", str(tmp_path))
    f = _probe_function()
    compile_cache._compile(f)
    _the_lib(tmp_path)  # built
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    orphan = tmp_path / f".{f.name()}.load-{int(dead.stdout)}-abc123.so"  # its process has ended
    mine = tmp_path / f".{f.name()}.load-{os.getpid()}-def456.so"       # a live process's copy
    orphan.write_bytes(b"left behind")
    mine.write_bytes(b"in use")
    g = compile_cache._compile(f)
    assert float(g([0.3, -1.0])) == pytest.approx(EXPECTED, rel=1e-14)
    assert not orphan.exists() and mine.exists()
