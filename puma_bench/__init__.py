"""puma_bench: MOEA benchmark suite on PUMA 560 computed-torque gain tuning.

``puma_bench.evaluate(X, scenario="realistic")`` -> (N, 6) IAE objectives (rad) of (N, 12) gains.
``puma_bench.decode(U, scenario)`` / ``encode``: the optimisers' variables <-> gains (the stable gain space).
``puma_bench.tuning_problem(robot=..., scenario=...)``: the problem for any optimiser (batched
callable, pymoo ``Problem``, Optuna objective) and a recorder that writes its runs for the report.
"""

__version__ = "0.1.0"

from puma_bench.core import cpu_target  # noqa: E402

cpu_target.pin()   # first, before numpy and numba start: one CPU target on every host (core/cpu_target.py)

from puma_bench.model.robots import puma560  # noqa: E402
from puma_bench.model.scenario import load_scenario  # noqa: E402
from puma_bench.problem.problem import decode, encode, evaluate, reference_gains, simulate, variable_box  # noqa: E402
from puma_bench.run.tuning import RunRecorder, TuningProblem, tuning_problem  # noqa: E402

__all__ = ["evaluate", "simulate", "decode", "encode", "variable_box", "reference_gains", "load_scenario", "puma560",
           "tuning_problem", "TuningProblem", "RunRecorder", "__version__"]
