"""The robustness study: why the proposed scheme leaves its limits, and the ``redres robustness`` report.

- :mod:`.analysis`: the classification of runs and the reproducers (re-exported here);
- :mod:`.runs`: the in-process runs behind the report;
- :mod:`.tables`: the campaign tables (outcome counts, targets, costs);
- :mod:`.figures`: the figures of typical failures;
- :mod:`.report`: ``ROBUSTNESS.md`` and the ``redres robustness`` command.
"""

from .analysis import *  # noqa: F403 (the analysis is this package's public names)
from .analysis import __all__  # noqa: F401
