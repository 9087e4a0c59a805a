"""Parameters and configuration.

The nodes' parameter table, the validated scenario built from it once, and the goal
sequencer's settings.
"""

from .scenario import Scenario, load_scenario

__all__ = ['Scenario', 'load_scenario']
