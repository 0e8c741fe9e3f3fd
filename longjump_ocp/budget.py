"""What one jump of the batch engine costs, measured: the budget of every layer that runs many
(studies, the global sensitivity analysis, the start grids of the optimisation).

Measured (batch.step = 1 ms, the refinement of alpha_opt included, benchmarks/bench_batch.py's
kernel): 10^4 jumps of the Fig. 5 grid 0.7-1.0 s and +34 MB, 10^5 jumps 7.4 s and +290 MB, i.e. ~75 us
and ~3 kB per jump; JUMP_SECONDS and JUMP_BYTES keep a margin for a loaded machine and for jumps slower
than the Fig. 5 grid's. This module imports nothing of the package, so any layer can read it.
"""

#: [s] time of one batch jump at batch.step = 1 ms (with a margin)
JUMP_SECONDS = 1.0e-4
#: [bytes] memory of one batch jump held in memory (with a margin)
JUMP_BYTES = 3600


def cost(jumps: int) -> str:
    """The up-front estimate of ``jumps`` batch jumps held in memory, for a refusal message."""
    jumps = min(max(jumps, 0), 10**18)  # (a count no message needs exactly, in a float's range)
    return f"would need about {jumps * JUMP_BYTES / 1e9:.3g} GB / {jumps * JUMP_SECONDS / 60:.3g} min"
