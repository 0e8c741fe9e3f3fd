"""Fitting the model to one athlete's measured take-off (force plate, optionally motion capture):
weighted least squares with exact gradients, parameter uncertainty and identifiability, and the
fitted athlete's optimal technique with error bars."""
