"""The objective of ``redres tune``: the success rate first, then the median IAE, as one number.

Over the training runs of one trial (one method with one parameter set on
every training seed), with the campaign's definitions
(:mod:`redres_studies.campaign.stats`): the success rate ``s`` is over the
runs the method accepted (success = completed with every constraint kept
under the tolerance policy), the median IAE ``m`` [m·s] over its successful
runs. The objective, minimized, is

    (1 − s) · 10⁶ + ½ + arctan(log₁₀ m) / π        (the second term is 1 without a success)

The second term lies in (0, 1] and two success rates over at most
:data:`MAX_TRAINING_RUNS` runs differ by at least 10⁻⁶ when they differ, so a
higher success rate always wins and the median IAE only breaks ties: a
lexicographic order as one scalar, which keeps the TPE sampler simple (it
ranks trials, so the scale does not matter to it).
"""

from __future__ import annotations

import math

import pandas as pd

from redres_studies.campaign.stats import NOT_JUDGED, outcome

__all__ = ["OBJECTIVE", "MAX_TRAINING_RUNS", "SUCCESS_WEIGHT", "score"]

#: The weight of the failure rate in the objective.
SUCCESS_WEIGHT = 1e6
#: The most training runs (seeds × robots) a trial may have for the order to stay lexicographic.
MAX_TRAINING_RUNS = 1000
#: The objective in words (written into params.json and the report).
OBJECTIVE = ("(1 - success rate) * 1e6 + 1/2 + arctan(log10(median IAE [m s])) / pi, minimized (the second term "
             "is 1 without a success): the success rate (under the tolerance policy, over the accepted runs) "
             "first, then the median IAE of the successful runs")


def score(runs: pd.DataFrame) -> dict:
    """The objective of one trial's ``runs`` (rows of runs.parquet) and what it is made of.

    Returns ``{"n_runs", "n_accepted", "n_success", "success_rate", "iae_median", "objective"}``
    (``success_rate`` 0 and ``iae_median`` NaN when nothing was accepted or succeeded).
    """
    result = outcome(runs)
    accepted = int((~result.isin(NOT_JUDGED)).sum())
    success = result == "success"
    k = int(success.sum())
    rate = k / accepted if accepted else 0.0
    iae = runs.loc[success, "iae"].astype(float)
    iae = iae[iae.notna()]
    median = float(iae.median()) if len(iae) else math.nan
    term = 1.0 if math.isnan(median) else 0.5 + math.atan(math.log10(max(median, 1e-300))) / math.pi
    return {"n_runs": len(runs), "n_accepted": accepted, "n_success": k, "success_rate": rate,
            "iae_median": median, "objective": (1.0 - rate) * SUCCESS_WEIGHT + term}
