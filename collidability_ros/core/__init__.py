"""The ROS-free core of collidability_ros: measures, bounded laws, plant and simulation.

Nothing here imports rclpy, message types or DDS (a test enforces it).
"""

from .config.scenario import Scenario, load_scenario
from .control.controller import ControllerConfig, ControllerOutput, RedundancyController
from .exceptions import CollidabilityError, ConfigError, InputError, ModelError, NumericalError
from .measures.collidability import CollidabilityParams, MeasureResult, Region, collidability
from .measures.conventional import ConventionalParams, clearances, conventional
from .measures.manipulability import manipulability
from .model.obstacles import SphereObstacles
from .model.robot import LinkEllipsoid, RobotModel, paper_arm_urdf_path
from .plant.plant import Plant, PlantConfig
from .simulation.metrics import RunMetrics, compute_metrics
from .simulation.run_result import RunInfo, RunResult
from .simulation.simulator import simulate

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
