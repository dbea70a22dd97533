"""Tuning: every method's tunables drawn with the same budget on training seeds (``redres tune``).

The Python API::

    from redres_studies.tune import run_tune
    result = run_tune("tune", families=["case1"], seeds=5, methods=["sns", "vjwln"], trials=20)
    result.params["params"]     # {method: {family: {parameter: value}}}, also in tune/params.json

then ``redres campaign --params tune/params.json --seed-range 100:150`` compares
each method with its tuned variant on held-out seeds. Modules: :mod:`.objective`
(success rate, then median IAE, as one number), :mod:`.trials` (the
resumable directory), :mod:`.tuner` (the studies and their batches),
:mod:`.cli` (the command).
"""

from .objective import OBJECTIVE, score
from .tuner import DEFAULT_BATCH, TuneResult, run_tune

__all__ = ["OBJECTIVE", "score", "DEFAULT_BATCH", "TuneResult", "run_tune"]
