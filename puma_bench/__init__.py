"""puma_bench: MOEA benchmark suite on PUMA 560 computed-torque gain tuning.

``puma_bench.evaluate(X, scenario="realistic")`` -> (N, 6) IAE objectives (rad) of (N, 12) gains.
"""

__version__ = "0.1.0"

from .problem import evaluate, reference_gains, simulate  # noqa: E402
from .robots import puma560  # noqa: E402
from .scenario import load_scenario  # noqa: E402

__all__ = ["evaluate", "simulate", "reference_gains", "load_scenario", "puma560", "__version__"]
