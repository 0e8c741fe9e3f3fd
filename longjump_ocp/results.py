"""Result of one simulated take-off: the time series, the summary, saving and loading.

A result folder holds::

    summary.json     summary, status, the fully resolved config, package and CasADi versions
    config.yaml      the resolved config again, ready to re-run: ``longjump-ocp simulate DIR/config.yaml``
    timeseries.csv   one column per series (header row ``name [unit]``)
    timeseries.npz   the same arrays, exact
    manifest.json    every file's size and SHA-256, written last (see :mod:`longjump_ocp.folders`)
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from . import arguments, folders, plausibility
from .config import Config, ConfigError, from_dict, task_sections
from .folders import ResultFolderError
from .model import UNITS, Status, not_long_jump_reason, takeoff_quantities
from .opensim_files import write_storage
from .summary import (  # (re-exported: a result's summary is checked against them)
    EXTREMA,
    SUMMARY_SOURCES,
    SUMMARY_UNITS,
    extremum_score,
    summarize,
    summary_keys,
)
from .versions import versions  # (re-exported: the results record them)

#: The summary entries of the exact check (:func:`compare_exact`): a jump on smoothed laws is
#: integrated again on the exact piecewise laws. ``smoothing_check`` says what was found (one of
#: :data:`SMOOTHING_CHECKS`), ``exact_status`` how the exact laws end, ``exact_distance`` their
#: distance and ``smoothing_error`` = distance - exact_distance [m].
EXACT_KEYS = ("exact_distance", "smoothing_error")
EXACT_ENTRIES = ("smoothing_check", "exact_status", *EXACT_KEYS)
#: What the exact check can find, and what it means.
SMOOTHING_CHECKS = {
    "exact_laws": "none needed, the config uses the exact piecewise laws (smoothing.exact: true)",
    "no_smoothed_laws": "none needed, the model has no smoothed laws",
    "agrees": "the exact laws end the same way, the distance within smoothing.tolerance",
    "beyond_tolerance": "the exact laws' distance differs by more than smoothing.tolerance",
    "ends_otherwise": "the exact laws end with another status",
}
#: The findings that are flagged: a warning, and an optimum that is not "optimal".
FLAGGED_CHECKS = ("beyond_tolerance", "ends_otherwise")


def not_compared(check: str) -> dict:
    """The exact-check entries (:data:`EXACT_ENTRIES`) where there is nothing to compare: ``check``
    is ``"exact_laws"`` or ``"no_smoothed_laws"``."""
    return {"smoothing_check": check, "exact_status": None, "exact_distance": None, "smoothing_error": None}


def compare_exact(summary: dict, exact: dict, tolerance: float) -> dict:
    """The exact-check entries (:data:`EXACT_ENTRIES`) of ``summary``, a jump on smoothed laws,
    against ``exact`` (its ``status`` and ``distance``), the same jump on the exact piecewise laws:
    ``ends_otherwise`` where the statuses differ, ``beyond_tolerance`` where both have a distance and
    they differ by more than ``tolerance`` [m], ``agrees`` otherwise."""
    d, e = summary.get("distance"), exact.get("distance")
    out = {"exact_status": exact["status"], "exact_distance": e, "smoothing_error": None}
    if exact["status"] != summary["status"]:
        out["smoothing_check"] = "ends_otherwise"
    elif d is None or e is None:
        out["smoothing_check"] = "agrees"
    else:
        out["smoothing_error"] = d - e
        out["smoothing_check"] = "beyond_tolerance" if abs(d - e) > tolerance else "agrees"
    return {"smoothing_check": out.pop("smoothing_check"), **out}


def smoothing_warning(summary: dict, config: Config) -> str | None:
    """One line on a flagged exact check (:data:`FLAGGED_CHECKS`) of ``summary`` (a jump on
    ``config``'s laws), or None."""
    check = summary.get("smoothing_check")
    if check not in FLAGGED_CHECKS:
        return None
    s = config.smoothing
    laws = f"smoothing.strain_width = {s.strain_width:g}, smoothing.velocity_width = {s.velocity_width:g}"
    if check == "beyond_tolerance":
        found = (f"the smoothed laws ({laws}) change the distance by {summary['smoothing_error']:+.4f} m "
                 f"against the exact piecewise laws ({summary['exact_distance']:.4f} m), beyond "
                 f"smoothing.tolerance = {s.tolerance:g} m")
    else:
        found = (f"on the exact piecewise laws the jump ends as {summary['exact_status']}, on the smoothed "
                 f"laws ({laws}) as {summary['status']}")
    return f"{found}; narrow the widths or set smoothing.exact: true"


def smoothing_note(summary: dict) -> str | None:
    """Why a summary has no exact check (:func:`not_compared`), in words; None where it has one."""
    check = summary.get("smoothing_check")
    return SMOOTHING_CHECKS[check] if check in ("exact_laws", "no_smoothed_laws") else None


def _exact_problem(summary: dict, config: Config) -> str | None:
    """Why the exact-check entries of ``summary`` do not follow from its status, distance, the
    exact run's status and distance and ``config``'s smoothing settings, or None. A summary without
    them (written before the check existed, or by :func:`~longjump_ocp.summary.summarize` alone)
    must have no numbers there."""
    check = summary.get("smoothing_check")
    if check is None:
        extra = next((k for k in EXACT_ENTRIES if summary.get(k) is not None), None)
        return None if extra is None else f"summary {extra} = {summary[extra]!r} without a smoothing_check"
    if check not in SMOOTHING_CHECKS:
        return f"summary smoothing_check {check!r} is not one of {', '.join(SMOOTHING_CHECKS)}"
    if (check == "exact_laws") != config.smoothing.exact:
        return (f"summary smoothing_check {check!r} with smoothing.exact = "
                f"{str(config.smoothing.exact).lower()} in the config")
    if check in ("exact_laws", "no_smoothed_laws"):
        again = not_compared(check)
    elif summary.get("exact_status") not in {s.value for s in Status}:
        return f"summary exact_status {summary.get('exact_status')!r} is not a status"
    else:
        exact = {"status": summary["exact_status"], "distance": summary.get("exact_distance")}
        again = compare_exact(summary, exact, config.smoothing.tolerance)
    for key in EXACT_ENTRIES:
        stored = summary.get(key)
        same = _same(stored, again[key]) if key in EXACT_KEYS else stored == again[key]
        if not same:
            return f"summary {key} = {stored!r}, its status, distance and exact check give {again[key]!r}"
    return None


#: The rows of a jump's summary on the terminal: (entry, unit shown, scale from the summary's unit).
TEXT_ROWS = (("distance", "m", 1), ("flight_distance", "m", 1), ("x_E", "m", 1),
             ("takeoff_angle_deg", "deg", 1), ("energy_ratio", "-", 1), ("energy_lost", "J", 1),
             ("peak_grf", "kN", 1e-3), ("peak_mtc_force", "kN", 1e-3), ("contact_time", "ms", 1e3),
             ("min_knee_angle", "deg", 1), ("max_tendon_strain", "%", 1e2), ("max_fibre_strain", "%", 1e2),
             ("peak_ankle_force", "kN", 1e-3), ("min_ankle_angle", "deg", 1),
             ("max_achilles_strain", "%", 1e2))


def exact_lines(summary: dict) -> list[str]:
    """The exact check's rows of a jump's summary: the distance on the exact piecewise laws and the
    smoothing error, or why there are none."""
    note = smoothing_note(summary)
    if note is not None:
        return [f"  {'exact_distance':<20} {'-':>12} m: {note}"]
    if "smoothing_check" not in summary:
        return []
    return [f"  {key:<20} {'-' if summary.get(key) is None else format(summary[key], '.4f'):>12} m"
            for key in EXACT_KEYS]


def exact_text(summary: dict) -> str:
    """An optimum's exact check in words: its distance on the exact laws and the smoothing error."""
    note = smoothing_note(summary)
    if note is not None:
        return f"- ({note})"
    d, e = summary.get("exact_distance"), summary.get("smoothing_error")
    if d is None:
        return f"- (the exact laws end as {summary.get('exact_status')})"
    return f"{d:.5f} m" + ("" if e is None else f" (smoothing error {e:+.5f} m)")


def summary_lines(summary: dict, keys=None) -> list[str]:
    """The summary's main rows (:data:`TEXT_ROWS`) and its exact check; ``keys``: the entries the
    jump's model has (default: all; e.g. no tendon in the spring-mass model)."""
    lines = [f"status: {summary['status']} ({summary['reason']})"]
    for key, unit, scale in TEXT_ROWS:
        if keys is None or key in keys:
            v = summary.get(key)
            lines.append(f"  {key:<20} {'-' if v is None else format(v * scale, '.4f'):>12} {unit}")
    return lines + exact_lines(summary)


@dataclass
class SimulationResult:
    """One simulated contact phase.

    ``series``: time series (see :data:`longjump_ocp.model.UNITS`), sampled every
    ``simulation.output_step`` with the exact take-off instant as the last sample. ``summary``:
    scalar results (see :data:`longjump_ocp.summary.SUMMARY_UNITS`), ``None`` where the quantity
    does not exist (no take-off: no distance).
    """

    config: Config
    series: dict
    summary: dict
    meta: dict = field(default_factory=versions)

    def __post_init__(self):
        arguments.attributes(self, config=arguments.instance(Config, "load_config(...)"),
                             series=arguments.mapping(), summary=arguments.mapping("status"))

    @property
    def status(self) -> str:
        return self.summary["status"]

    @property
    def ending(self) -> str | None:
        return self.summary["ending"]

    @property
    def reason(self) -> str:
        return self.summary["reason"]

    def text(self) -> str:
        """The jump on the terminal: its summary's rows, the exact check, the plausibility verdict and,
        where the exact laws do not confirm the smoothed ones, a warning."""
        lines = summary_lines(self.summary, self.summary_keys()) + plausibility.text_lines(self.plausibility)
        warning = smoothing_warning(self.summary, self.config)
        return "\n".join(lines + ([] if warning is None else [f"warning: {warning}"]))

    def summary_keys(self) -> tuple[str, ...]:
        """The summary entries that mean something for this jump's model
        (:func:`~longjump_ocp.summary.summary_keys`)."""
        return summary_keys(self.series)

    @property
    def ok(self) -> bool:
        """True when the jump took off (and so has a distance)."""
        return self.status == Status.TAKEOFF

    @property
    def plausibility(self) -> dict:
        """The verdict of the config's physiological limits on this jump
        (:func:`longjump_ocp.plausibility.verdict`), computed from the series."""
        return plausibility.verdict(self.config, plausibility.simulation_values(self))

    def save(self, folder: str | Path, draw=None) -> Path:
        """Write the result folder (see module docstring) atomically; returns its path. ``draw``:
        what draws its figures into a folder, ``draw(folder)``, after the data files (e.g.
        :func:`longjump_ocp.result_kinds.drawing` of this result: the figures are drawn by their
        caller, the result never imports them); None: no figures.

        The folder appears whole or not at all (see :mod:`longjump_ocp.folders`); an existing result
        folder there is replaced, any other existing folder or file is refused (ResultFolderError).
        """
        return folders.save(self, folder, draw=draw)

    def write(self, folder: str | Path, kind: str = "simulation", sections: dict | None = None,
              draw=None) -> Path:
        """Write the files, ``draw(folder)``'s figures if given, and the manifest into the existing
        folder ``folder`` (not atomic: for a folder that is itself being staged); ``sections`` (task
        sections by name) go into its config.yaml, so that it re-runs the command that made it.

        A summary whose derived numbers are not those of the series (:func:`derived_problem`) is
        refused with ValueError before anything is written."""
        extra = self.write_files(folder, sections)
        if draw is not None:
            draw(folder)
        folders.finish(folder, kind, **extra)
        return Path(folder)

    def ground_reaction(self) -> tuple[np.ndarray, np.ndarray]:
        """(F_x, F_y) [N]: the ground reaction on the jumper, F_G along the leg from the foot (the
        origin) to the hip, at every sample."""
        s = self.series
        with np.errstate(invalid="ignore", divide="ignore"):
            return s["F_G"] * s["x"] / s["leg_length"], s["F_G"] * s["y"] / s["leg_length"]

    def opensim_tables(self) -> dict[str, dict[str, np.ndarray]]:
        """The jump as OpenSim storage tables: ``states`` (time and every series of the jump: the
        body's state, the muscle-tendon lengths, velocities, forces, strains, powers and works,
        angles in degrees, see :data:`longjump_ocp.model.UNITS`) and ``grf`` (the ground reaction
        on the jumper as OpenSim's external load ``ground_force`` acting at the foot, the model's
        origin, with a zero ``ground_torque``; OpenSim's ground frame is the model's: x forward,
        y up, z to the side)."""
        s = self.series
        # (inDegrees=yes: a series in radians, the foot model's ankle angle unknown beta, in degrees)
        states = {"time": s["t"], **{k: np.degrees(v) if UNITS.get(k) == "rad" else v
                                     for k, v in s.items() if k != "t"}}
        fx, fy = self.ground_reaction()
        zero = np.zeros_like(s["t"])
        grf = {"time": s["t"], "ground_force_vx": fx, "ground_force_vy": fy,
               "ground_force_vz": zero, "ground_force_px": zero, "ground_force_py": zero,
               "ground_force_pz": zero, "ground_torque_x": zero, "ground_torque_y": zero,
               "ground_torque_z": zero}
        return {"states": states, "grf": grf}

    def export_opensim(self, folder: str | Path, stem: str = "takeoff") -> list[Path]:
        """Write :meth:`opensim_tables` into the existing ``folder`` as ``<stem>_states.sto`` and
        ``<stem>_grf.mot`` (OpenSim's storage files, :mod:`longjump_ocp.opensim_files`), so that a
        lab opens them beside its own data; returns their paths."""
        folder = Path(folder)
        tables = self.opensim_tables()
        return [write_storage(folder / f"{stem}_states.sto", f"{stem} states (longjump-ocp)",
                              tables["states"], in_degrees=True),
                write_storage(folder / f"{stem}_grf.mot", f"{stem} ground reaction (longjump-ocp)",
                              tables["grf"], in_degrees=False)]

    def write_files(self, folder: str | Path, sections: dict | None = None) -> dict:
        """The data files and config.yaml of :meth:`write` (no figures, no manifest); returns the
        manifest's entries about them (samples, series)."""
        problem = derived_problem(self.series, self.summary, self.config)
        if problem:
            raise ValueError(f"result not saved: {problem}")
        folder = Path(folder)
        doc = {"summary": self.summary, "units": SUMMARY_UNITS, "plausibility": self.plausibility,
               "config": self.config.to_dict(), "versions": self.meta}
        (folder / "summary.json").write_text(json.dumps(doc, indent=2))
        self.config.save(folder / "config.yaml", sections)
        names = list(self.series)
        np.savez(folder / "timeseries.npz", **self.series)
        data = np.column_stack([self.series[n] for n in names])
        header = ",".join(f"{n} [{UNITS.get(n, '-')}]" for n in names)
        np.savetxt(folder / "timeseries.csv", data, delimiter=",", header=header, comments="", fmt="%.10g")
        return {"samples": len(self.series["t"]), "series": names}

    @classmethod
    def load(cls, folder: str | Path) -> SimulationResult:
        """Read a folder written by :meth:`save` (or an optimisation folder: its optimal trajectory).

        The files are checked against the manifest, then the series against each other, the config
        and the summary. Raises :class:`~longjump_ocp.folders.ResultFolderError`.
        """
        manifest, files = folders.read_folder(folder, LOADABLE_KINDS, SAVED_FILES)
        doc = folders.json_file(folder, files, "summary.json", ("summary", "config"))
        try:
            config = from_dict(doc["config"])
        except ConfigError as exc:
            raise ResultFolderError(folder, f"config not valid ({exc})", "summary.json") from None
        if load_config_text(files["config.yaml"]) != config:
            raise ResultFolderError(folder, "differs from the config in summary.json", "config.yaml")
        series = folders.npz_file(folder, files, "timeseries.npz")
        summary = doc["summary"]
        check_consistent(folder, series, summary, config, manifest, _control_knots(folder, manifest, files))
        _check_csv(folder, files["timeseries.csv"], series)
        return cls(config=config, series=series, summary=summary, meta=doc.get("versions", {}))


#: Manifest kinds whose folder holds a simulation result (an optimum carries its trajectory).
LOADABLE_KINDS = ("simulation", "optimization")
SAVED_FILES = ("summary.json", "config.yaml", "timeseries.csv", "timeseries.npz")
# (the exact check's entries may be absent: a folder written before the check existed)
_SUMMARY_KEYS = ("status", "ending", "reason", *(k for k in SUMMARY_UNITS if k not in EXACT_KEYS))


def load_config_text(data: bytes) -> Config | None:
    """The config of a ``config.yaml`` file's bytes; None when it does not parse."""
    try:
        doc = yaml.safe_load(data.decode())
        return from_dict({k: v for k, v in doc.items() if k not in task_sections()}
                         if isinstance(doc, dict) else doc)
    except (ConfigError, ValueError, yaml.YAMLError):
        return None


def _control_knots(folder, manifest: dict, files: dict) -> list:
    """The knots [s] of the piecewise-constant controls that drove the folder's jump: an optimum's
    ``control_knots`` (its re-simulation has a sample at each), none for any other jump."""
    if manifest.get("kind") != "optimization" or "optimum.json" not in files:
        return []
    summary = folders.json_file(folder, files, "optimum.json", ("summary",))["summary"]
    knots = summary.get("control_knots") if isinstance(summary, dict) else None
    return knots if isinstance(knots, list) and all(isinstance(k, int | float) for k in knots) else []


def check_consistent(folder, series: dict, summary, config: Config, manifest: dict,
                     knots: list = ()) -> None:
    """Raise ResultFolderError unless series, summary and config describe one jump. ``knots``: the
    times [s] of the controls' steps, where the simulation adds a sample of its own."""
    def bad(problem: str, file: str = "timeseries.npz"):
        raise ResultFolderError(folder, problem, file)

    if not isinstance(summary, dict) or any(k not in summary for k in _SUMMARY_KEYS):
        bad("summary lacks keys (status, ending, reason and every summary entry)", "summary.json")
    if not series or "t" not in series:
        bad("no time series 't'")
    n = len(series["t"])
    for name, v in series.items():
        if v.ndim != 1 or len(v) != n or not np.issubdtype(v.dtype, np.number):
            bad(f"series {name!r} has shape {v.shape}, expected ({n},) numbers like 't'")
    if manifest.get("samples") not in (None, n) or set(manifest.get("series", series)) != set(series):
        bad(f"{n} samples of {len(series)} series, the manifest says {manifest.get('samples')} of "
            f"{len(manifest.get('series', []))}")
    t = series["t"]
    if n < 2 or not np.all(np.diff(t) > 0):
        bad("time 't' does not increase")
    # samples every output_step (and at each control step), then the exact end instant: n - 2 whole
    # steps fit before t[-1]
    h = config.simulation.output_step
    steps = sum(1 for k in knots if t[0] < k < t[-1])
    if not (n - 2 - steps) * h <= t[-1] - t[0] + 1e-9 * h or (n - 1) * h < t[-1] - t[0] - 1e-9 * h:
        bad(f"{n} samples over {t[-1] - t[0]:.6g} s do not fit the config's output_step {h:g} s")
    problem = derived_problem(series, summary, config)
    if problem:
        bad(problem, "summary.json")


#: Relative tolerance [-] of a summary entry recomputed from the stored series: the same functions on
#: the same numbers, so only rounding (none, in practice) can separate them.
DERIVED_RTOL = 1e-9

#: Summary entries the simulation locates between the stored samples (``refined`` of
#: :func:`~longjump_ocp.summary.summarize`): the samples bound them (``_refined_problem``) but do
#: not give them.
REFINED_KEYS = (*EXTREMA, *(t for _, _, t in EXTREMA.values() if t), "fibre_shortening_until",
                "fibre_lengthening_until")


def _same(stored, recomputed) -> bool:
    if stored is None or recomputed is None:
        return stored is None and recomputed is None
    return (isinstance(stored, float | int) and not isinstance(stored, bool)
            and math.isclose(stored, recomputed, rel_tol=DERIVED_RTOL, abs_tol=1e-12))


def derived_problem(series: dict, summary: dict, config: Config) -> str | None:
    """Why the derived numbers of ``summary`` are not those of ``series``, or None: one line naming
    the entry, the stored and the recomputed value.

    Every series must be finite. The status must agree with the series: a take-off (``takeoff`` or
    ``not_long_jump``) has an ending and its take-off state decides which of the two it is
    (:func:`~longjump_ocp.model.not_long_jump_reason`); any other status has no ending. The summary
    is then computed again by :func:`~longjump_ocp.summary.summarize` from the series and the
    config (the take-off
    measures from the last sample, the energies and works, the contact time) and every entry must
    agree to :data:`DERIVED_RTOL`; the entries located between the samples (:data:`REFINED_KEYS`)
    must lie where the samples allow (``_refined_problem``); the exact check's entries
    (:data:`EXACT_ENTRIES`) must follow from the status, the distance, the exact run's status and
    distance and the config's smoothing settings (:func:`compare_exact`)."""
    status, ending = summary.get("status"), summary.get("ending")
    if status not in {s.value for s in Status}:
        return f"summary status {status!r} is not a status"
    for name, values in series.items():
        bad = np.nonzero(~np.isfinite(np.asarray(values, dtype=float)))[0]
        if len(bad):
            return f"series {name} is {values[bad[0]]} at sample {bad[0]}, not a finite number"
    took = status in (Status.TAKEOFF, Status.NOT_LONG_JUMP)
    if took != (ending is not None):
        return (f"summary status {status} with ending {ending!r}: a take-off has an ending, any other "
                "status none")
    p = config.vector()
    if took:
        tq = {k: float(v) for k, v in takeoff_quantities([series[k][-1] for k in ("x", "y", "vx", "vy")],
                                                         p).items()}
        why = not_long_jump_reason(tq)
        if (why is None) != (status == Status.TAKEOFF):
            return (f"summary status {status}, the take-off state of the series gives "
                    f"{'a long jump' if why is None else Status.NOT_LONG_JUMP.value}")
    refined = {k: summary.get(k) for k in REFINED_KEYS if SUMMARY_SOURCES[k] in series}
    again = summarize(series, p, status, ending, summary.get("reason"), refined)
    for key in SUMMARY_UNITS:
        if key not in EXACT_KEYS and not _same(summary.get(key), again[key]):
            return f"summary {key} = {summary.get(key)!r}, the series give {again[key]!r}"
    return _refined_problem(series, summary, ending) or _exact_problem(summary, config)


def _refined_problem(series: dict, summary: dict, ending: str | None) -> str | None:
    """Why a refined summary entry (:data:`REFINED_KEYS`) cannot come from ``series``, or None.

    The simulation searches every sample of a finer grid (the stored ones among them) and then
    between them, and keeps a better value only: an extremum is at least the best stored sample
    (:func:`~longjump_ocp.summary.extremum_score`) and exceeds it by no more than the largest
    change of its series between
    neighbouring samples (a parabolic peak rises above its best sample by at most a third of the drop
    to the farther neighbour; measured: at most 2 % of that change, at output_step 5 ms); its instant
    and the fibre phase ends lie within the contact."""
    t = series["t"]
    for key, (name, sense, _) in EXTREMA.items():
        if name not in series:
            continue
        value = summary[key]
        if not isinstance(value, float | int) or isinstance(value, bool):
            return f"summary {key} = {value!r}, the series {name} has a value for it"
        best = float(np.max(extremum_score(series, key, ending)))
        slack = float(np.max(np.abs(np.diff(series[name])), initial=0.0))
        tol = DERIVED_RTOL * max(abs(best), 1.0)
        if not best - tol <= sense * value <= best + slack + tol:
            lo, hi = sorted((sense * best, sense * (best + slack)))
            return (f"summary {key} = {value:.10g}, the samples of {name} give {lo:.10g} to {hi:.10g}")
    for key in (k for k in REFINED_KEYS if k.endswith(("_time", "_until"))):
        value = summary.get(key)
        if key.endswith("_time") and SUMMARY_SOURCES[key] in series and not isinstance(value, float | int):
            return f"summary {key} = {value!r}, the series {SUMMARY_SOURCES[key]} has a value for it"
        if value is not None and not t[0] <= value <= t[-1]:
            return f"summary {key} = {value!r}, outside the contact {t[0]:.10g} to {t[-1]:.10g} s"
    return None


def _check_csv(folder, data: bytes, series: dict) -> None:
    """The CSV holds the same series: same header names, same sample count (values are %.10g)."""
    lines = data.decode(errors="replace").splitlines()
    names = [h.rsplit(" [", 1)[0] for h in lines[0].split(",")] if lines else []
    if names != list(series) or len(lines) - 1 != len(series["t"]):
        raise ResultFolderError(folder, f"{len(lines) - 1} rows of {len(names)} columns, the arrays have "
                                f"{len(series['t'])} of {len(series)}", "timeseries.csv")
    widths = {len(line.split(",")) for line in lines[1:]}
    if widths != {len(names)}:
        raise ResultFolderError(folder, f"rows of {sorted(widths)} columns, expected {len(names)}",
                                "timeseries.csv")
