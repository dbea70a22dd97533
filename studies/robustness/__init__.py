"""The robustness study: why the proposed scheme leaves its limits, and the ``redres robustness`` report.

- :mod:`.analysis`: the classification of runs (re-exported here);
- :mod:`.reproducers`: three failing runs as scenario instances (re-exported here);
- :mod:`.runs`: the in-process runs behind the report;
- :mod:`.tables`: the campaign tables (outcome counts, targets, costs);
- :mod:`.figures`: the figures of typical failures;
- :mod:`.tracking`: vjwln-robust against vjwln where vjwln keeps every constraint (section 6);
- :mod:`.report`: ``ROBUSTNESS.md`` and the ``redres robustness`` command.
"""

from . import analysis, reproducers
from .analysis import *  # noqa: F403 (the analysis and the reproducers are this package's public names)
from .reproducers import *  # noqa: F403

__all__ = [*analysis.__all__, *reproducers.__all__]
