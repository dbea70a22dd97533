"""The paper's study: its scenarios and Tables 3–5, Case III, and the reproduction report.

- :mod:`.scenarios`: Case I and Case II with the paper's parameters, Tables 3–5 as studies
  (re-exported here: ``from redres_studies.paper import Q_MAX`` keeps working);
- :mod:`.case3`: Case III (ours): obstacles and collisions as constraints;
- :mod:`.reproduction`, :mod:`.report_text`, :mod:`.figures`: the report ``REPRODUCTION.md`` and its figures;
- :mod:`.distance_cost`: the cost of one distance row beside the ``vjwln`` step.
"""

from .scenarios import *  # noqa: F403 (the scenarios are this package's public names)
from .scenarios import __all__  # noqa: F401
