"""The ROS-free core of collidability_ros: measures, bounded laws, plant and simulation.

Nothing here imports rclpy, message types or DDS (a test enforces it).
"""

from .collidability import CollidabilityParams, MeasureResult, Region, collidability
from .config import Scenario, load_scenario
from .controller import ControllerConfig, ControllerOutput, RedundancyController
from .conventional import ConventionalParams, clearances, conventional
from .exceptions import CollidabilityError, ConfigError, InputError, ModelError, NumericalError
from .manipulability import manipulability
from .metrics import RunMetrics, compute_metrics
from .obstacles import SphereObstacles
from .plant import Plant, PlantConfig
from .robot import LinkEllipsoid, RobotModel, paper_arm_urdf_path
from .run_result import RunInfo, RunResult
from .simulation import simulate

__all__ = [
    'CollidabilityError',
    'CollidabilityParams',
    'ConfigError',
    'ControllerConfig',
    'ControllerOutput',
    'ConventionalParams',
    'InputError',
    'LinkEllipsoid',
    'MeasureResult',
    'ModelError',
    'NumericalError',
    'Plant',
    'PlantConfig',
    'RedundancyController',
    'Region',
    'RobotModel',
    'RunInfo',
    'RunMetrics',
    'RunResult',
    'Scenario',
    'SphereObstacles',
    'clearances',
    'collidability',
    'compute_metrics',
    'conventional',
    'load_scenario',
    'manipulability',
    'paper_arm_urdf_path',
    'simulate',
]
