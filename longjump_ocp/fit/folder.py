"""A fit's result folder: written atomically, read back verified, re-run from its own config.

The folder (``longjump-ocp fit CONFIG --out DIR``, :meth:`FitResult.save`; see :mod:`..folders` for
the atomic writing and the manifest that every load checks)::

    fit.json       the summary: what ``longjump-ocp fit --json`` prints (undetermined values as null)
    channels.npz   t [s] and, for each channel c that entered the fit: c_measured, and (a converged
                   fit) c_fitted and c_residual = fitted - measured [N or m], at the sample times
    data.csv       the measured take-off the fit read (the file's own bytes when it still holds them)
    config.yaml    the resolved config with its ``fit`` section (``fit.data: data.csv``) and the
                   ``optimize`` section of the athlete's optimum: ``longjump-ocp fit DIR/config.yaml``
                   fits the same data again and finds the same estimate
    report.md      the estimate table, identifiability, noise, contact time, the athlete's optimum
                   with error bars, the bootstrap check, and whether the data are synthetic
    channels.png   measured and fitted channels over time, the residuals below
    correlation.png, optimum.png   the correlation matrix; the optimum with its error bars
                   (a converged fit only)

:func:`load` gives a :class:`LoadedFit`: the summary, the channels, the config, the ``fit`` section and
the optimum's problem; it is *sealed* like a fresh :class:`~.athlete.FitResult` when the fit failed
(asking for its estimate raises :class:`~.estimate.FitFailed`). Saving a loaded fit writes the same
files as saving the fresh one (the manifest's time stamp apart): both are written from the same
:class:`LoadedFit` record.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .. import arguments as check
from .. import folders
from ..arguments import checked
from ..config import Config, ConfigError, from_dict, task_sections
from ..folders import ResultFolderError
from ..ocp import Problem
from ..ocp.problem import SECTION as OPTIMIZE
from .data import DataError, Measured, read_measured, write_measured
from .estimate import FitFailed
from .section import SECTION, FitSpec, parse_fit, parse_optimum

KIND = "fit"  #: the manifest kind of a fit's folder
DATA = "data.csv"  #: the copy of the measured data in the folder
SUMMARY = "fit.json"
CHANNELS_FILE = "channels.npz"
#: the statuses whose folder holds the model's channels (a misfit's show how the model misses the data)
FITTED = ("converged", "misfit")
#: the files every fit folder has (the figures are listed in :data:`.report.FIGURES`)
FILES = (SUMMARY, CHANNELS_FILE, DATA, "config.yaml", "report.md")


@dataclass
class LoadedFit:
    """A fit as its folder holds it: enough for the report, the figures and a re-save.

    ``measured`` holds every column of the data file; ``names`` the channels that entered the fit;
    ``fitted_channels`` the model's channels at the sample times (None when the fit failed; a misfit
    has them, to show how the model misses the data, but no estimate)."""

    summary: dict
    cfg: Config
    spec: FitSpec
    problem: Problem
    measured: Measured
    names: tuple[str, ...]
    fitted_channels: dict[str, np.ndarray] | None
    data: bytes  #: the data file's bytes (``data.csv``)
    folder: Path | None = None  #: where it was loaded from (None: built from a fresh result)

    @property
    def ok(self) -> bool:
        return self.summary.get("status") == "converged"

    def _sealed(self):
        if not self.ok:
            what = "is a misfit" if self.summary.get("status") == "misfit" else "failed"
            raise FitFailed(f"the fit {what} ({self.summary.get('reason', '')}): it has no estimate")

    @property
    def t(self) -> np.ndarray:
        return self.measured.t

    @property
    def estimate(self) -> dict[str, float]:
        """The fitted parameters [config units] (FitFailed if the fit failed)."""
        self._sealed()
        return dict(self.summary["estimate"])

    def fitted(self) -> dict[str, np.ndarray]:
        """The model's channels at the sample times, at the estimate."""
        self._sealed()
        return dict(self.fitted_channels)

    def residuals(self) -> dict[str, np.ndarray]:
        """Fitted minus measured, per channel [N or m]."""
        f = self.fitted()
        return {c: f[c] - self.measured.channels[c] for c in self.names}

    def figures(self) -> dict:
        """The report's figures as matplotlib Figures, {file name: Figure} (see :mod:`.report`)."""
        from . import report

        return report.figures(self)

    def report(self) -> str:
        """The text of report.md (markdown)."""
        from . import report

        return report.markdown(self.summary, report.figure_names(self))

    def save(self, folder: str | Path, figures: bool = True) -> Path:
        """Write this fit's folder (see the module docstring) atomically; returns its path."""
        return save(self, folder, figures)

    def draw_figures(self, folder: str | Path, fmt: str = "png") -> list[Path]:
        """The report's figures into ``folder`` (:func:`.report.draw_figures`)."""
        from . import report

        return report.draw_figures(self, folder, fmt)

    @classmethod
    def load(cls, folder: str | Path) -> LoadedFit:
        return load(folder)


# --------------------------------------------------------------------------- writing

def plain(value):
    """``value`` as plain JSON types: numpy scalars and arrays converted, NaN and inf as None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _data_bytes(measured: Measured) -> bytes:
    """The data file's own bytes when the file still reads to exactly ``measured``; otherwise the
    samples written anew (``write_measured`` reads back exactly)."""
    path = Path(measured.path) if measured.path else None
    if path is not None and path.is_file():
        raw = path.read_bytes()
        try:
            again = _parse_data(raw)
        except DataError:
            again = None
        if again is not None and _same_samples(again, measured):
            return raw
    with tempfile.TemporaryDirectory() as tmp:
        write_measured(Path(tmp) / DATA, measured)
        return (Path(tmp) / DATA).read_bytes()


def _same_samples(a: Measured, b: Measured) -> bool:
    return (np.array_equal(a.t, b.t) and set(a.channels) == set(b.channels)
            and all(np.array_equal(a.channels[c], b.channels[c]) for c in a.channels))


def _parse_data(raw: bytes, path: str = DATA) -> Measured:
    """The take-off in ``raw`` (a data file's bytes), read by the one CSV reader."""
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / DATA
        file.write_bytes(raw)
        m = read_measured(file, check=False)
    return Measured(path=path, t=m.t, channels=m.channels, comments=m.comments)


def record(result) -> LoadedFit:
    """The folder's content of a fresh :class:`~.athlete.FitResult` (or a :class:`LoadedFit` as is)."""
    if isinstance(result, LoadedFit):
        return result
    model = result.model_channels()
    fitted = None if model is None else {c: np.asarray(v, dtype=float) for c, v in model.items()}
    return LoadedFit(summary=plain(result.summary), cfg=result.cfg, spec=result.spec, problem=result.problem,
                     measured=result.measured, names=tuple(result.names), fitted_channels=fitted,
                     data=_data_bytes(result.measured))


def config_text(rec: LoadedFit) -> str:
    """config.yaml: the resolved config, the ``fit`` section reading the folder's data copy, and the
    optimum's ``optimize`` section. A lab file's settings are left out: the copy is the take-off as
    read (in the model's frame) and the config holds the touch-down state the data gave."""
    section = {k: v for k, v in rec.spec.to_dict().items() if k != "lab"}
    return rec.cfg.yaml({SECTION: {**section, "data": DATA}, OPTIMIZE: rec.problem.to_dict()})


def save(result, folder: str | Path, figures: bool = True) -> Path:
    """Write the folder of the module docstring for ``result`` (a FitResult or a LoadedFit),
    atomically: whole or not at all; ``figures`` False: without the figures (``longjump-ocp plot``
    draws them later)."""
    from . import report

    rec = record(result)
    with folders.staging(folder) as tmp:
        (tmp / SUMMARY).write_text(json.dumps(rec.summary, indent=2, allow_nan=False) + "\n")
        arrays = {"t": np.asarray(rec.t, dtype=float)}
        for c in rec.names:
            arrays[f"{c}_measured"] = np.asarray(rec.measured.channels[c], dtype=float)
            if rec.fitted_channels is not None:
                arrays[f"{c}_fitted"] = rec.fitted_channels[c]
                arrays[f"{c}_residual"] = rec.fitted_channels[c] - arrays[f"{c}_measured"]
        np.savez(tmp / CHANNELS_FILE, **arrays)
        (tmp / DATA).write_bytes(rec.data)
        (tmp / "config.yaml").write_text(config_text(rec))
        report.write(rec, tmp, figures)
        folders.finish(tmp, KIND)
    return Path(folder)


# --------------------------------------------------------------------------- reading

@checked(folder=check.path)
def load(folder: str | Path) -> LoadedFit:
    """Read a fit's folder, every file checked against its manifest and against each other (the
    summary, the channels, the data copy and config.yaml). Raises :class:`ResultFolderError`."""
    folder = Path(folder)
    _, files = folders.read_folder(folder, (KIND,), FILES)
    summary = folders.json_file(folder, files, SUMMARY, ("status", "reason", "data", "parameters"))

    def bad(problem: str, file: str):
        return ResultFolderError(folder, problem, file)

    try:
        doc = yaml.safe_load(files["config.yaml"].decode())
        cfg = from_dict({k: v for k, v in doc.items() if k not in task_sections()})
        spec = parse_fit(doc[SECTION], cfg, folder)
        problem = parse_optimum(doc, cfg, spec)
    except (ConfigError, ValueError, KeyError, AttributeError, TypeError, yaml.YAMLError) as exc:
        raise bad(f"not a valid fit config ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})",
                  "config.yaml") from None
    if spec.data != DATA:
        raise bad(f"fit.data is {spec.data!r}, not the folder's copy {DATA!r}", "config.yaml")
    if list(spec.keys) != list(summary["parameters"]):
        raise bad(f"fits {', '.join(spec.keys)}, the summary {', '.join(map(str, summary['parameters']))}",
                  "config.yaml")
    try:
        measured = _parse_data(files[DATA], str(folder / DATA))
    except DataError as exc:
        raise bad(f"not a readable take-off ({exc})", DATA) from None
    arrays = folders.npz_file(folder, files, CHANNELS_FILE)
    names = tuple(summary["data"].get("channels", ()))
    ok = summary["status"] in FITTED
    if "t" not in arrays or not np.array_equal(arrays["t"], measured.t):
        raise bad(f"its t differs from the sample times of {DATA}", CHANNELS_FILE)
    fitted = {} if ok else None
    for c in names:
        m = arrays.get(f"{c}_measured")
        if c not in measured.channels or m is None or not np.array_equal(m, measured.channels[c]):
            raise bad(f"channel {c} differs from the column of {DATA} (or is missing)", CHANNELS_FILE)
        has = f"{c}_fitted" in arrays
        if has != ok:
            raise bad(f"status {summary['status']!r} but channel {c} is "
                      f"{'fitted' if has else 'not fitted'}", CHANNELS_FILE)
        if ok:
            f, r = arrays[f"{c}_fitted"], arrays.get(f"{c}_residual")
            tol = 1e-9 * (1 + float(np.abs(m).max()))
            if f.shape != m.shape or r is None or not np.allclose(r, f - m, rtol=0, atol=tol):
                raise bad(f"channel {c}: fitted and residual do not match the measured samples",
                          CHANNELS_FILE)
            fitted[c] = f
    if summary["data"].get("samples") != len(measured.t):
        raise bad(f"says {summary['data'].get('samples')} samples, {DATA} has {len(measured.t)}", SUMMARY)
    if summary["status"] == "converged" and set(summary.get("estimate", {})) != set(spec.keys):
        raise bad("its estimate does not name the fitted parameters", SUMMARY)
    return LoadedFit(summary=summary, cfg=cfg, spec=spec, problem=problem, measured=measured, names=names,
                     fitted_channels=fitted, data=files[DATA], folder=folder)


__all__ = ["DATA", "FILES", "KIND", "LoadedFit", "load", "plain", "record", "save"]
