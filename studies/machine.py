"""The line naming the machine and package versions that reports print (``bench.md``, ``CAMPAIGN.md``,
``AGREEMENT.md``).

It only describes where a report was made, so it is a render-only source
(:data:`redres_studies.freshness.RENDER_ONLY`), kept out of the benchmark's
package so that a report quoting it does not depend on the benchmark's code.
"""

from __future__ import annotations

import os
import platform

from redres.study import versions

from .provenance import cpu_name

__all__ = ["hardware_line"]


def hardware_line() -> str:
    """CPU model, logical cores, OS, and the versions of Python, numpy, Pinocchio, Pink, qpsolvers,
    proxsuite and redres, on one line."""
    v = versions()
    return (f"CPU: {cpu_name()} ({os.cpu_count()} logical cores), {platform.system()} {platform.release()}; "
            f"Python {v['python']}, numpy {v['numpy']}, Pinocchio {v['pin']}, pin-pink {v['pin-pink']}, "
            f"qpsolvers {v['qpsolvers']}, proxsuite {v['proxsuite']}, redres {v['redres']}")
