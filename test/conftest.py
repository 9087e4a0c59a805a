"""Suite-wide test settings.

Hypothesis runs derandomised (the same examples on every run), so that CI results are
reproducible; ``HYPOTHESIS_PROFILE=explore`` searches with fresh random examples instead.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    'repeatable', derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile('explore', deadline=None)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'repeatable'))
