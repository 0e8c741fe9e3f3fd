"""Fitting the model to one athlete's measured take-off (force plate, optionally motion capture):
weighted least squares with exact gradients, parameter uncertainty and identifiability, and the
fitted athlete's optimal technique with error bars."""

from .athlete import FitResult, fit_athlete, run_fit
from .data import DataError, Measured, read_measured, write_measured
from .estimate import FitFailed
from .lab import read_take_off
from .section import FitSpec, load_fit, parse_fit
from .synthetic import synthesize

__all__ = ["DataError", "FitFailed", "FitResult", "FitSpec", "Measured", "fit_athlete", "load_fit",
           "parse_fit", "read_measured", "read_take_off", "run_fit", "synthesize", "write_measured"]
