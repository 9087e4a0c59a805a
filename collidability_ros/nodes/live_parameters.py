"""Live tuning: the parameters a running node accepts, validated as at start-up, applied later.

A node registers one :class:`LiveParameters` after it has declared its parameters
(``add_on_set_parameters_callback``, rclpy's API, so the same code runs on both runtimes):

- a **tunable** parameter (the node's table: :data:`CONTROLLER_TUNABLE`, ...) is checked by its
  :class:`~collidability_ros.core.config.params.ParamSpec` and then by building the node's new
  settings with ``dataclasses.replace`` on the frozen configs (their ``__post_init__`` checks the
  cross-parameter rules, e.g. ``safety.margin_m`` below ``safety.influence_distance_m``). Any
  problem refuses the whole set with the one-line :class:`ConfigError` text of start-up
  (``invalid parameter 'redundancy_controller.alpha_plane' in set_parameters: got ...;
  allowed: ...``, where start-up names the file or ``-p``) and the old value stays. Accepted,
  the new settings wait in :meth:`LiveParameters.take` until the node's next period boundary
  (the start of its next control step), where the node swaps them in and counts them in its
  diagnostics (``parameter_updates``, ``last_update``).
- every other parameter of the node's table is **structural** (robot, law, terms switched on,
  rates, topics, timing): refused with ``parameter '<node>.<name>' is read-only while the node
  runs: <why>; restart the node with the new value``. The descriptors say the same in their
  ``additional_constraints``; their ``read_only`` flag is false, because rclpy refuses a
  read-only parameter with its own fixed text before any callback could give the reason.

Type and range refusals come first, from the descriptor (rclpy's ``_apply_descriptor`` texts,
mirrored by the standalone runtime). Parameters outside the table (``use_sim_time``) keep
their runtime's own handling.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from collidability_ros.core.config.params import NodeSchema, ParamSpec
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime import SetParametersResult

__all__ = [
    'CONTROLLER_TUNABLE',
    'PLANT_TUNABLE',
    'TRACKER_TUNABLE',
    'TUNABLE',
    'LiveParameters',
    'structural_reason',
    'read_only_text',
    'build_controller_settings',
    'build_plant_settings',
    'build_tracker_settings',
    'retune_controller',
]

#: Controller: gains, the measure's and terms' weights, the safety filter's margins, gain and
#: weight, the live commands' shaping bounds, and the timeouts.
CONTROLLER_TUNABLE = (
    'alpha_measure',
    'alpha_manipulability',
    'alpha_joint_limits',
    'alpha_plane',
    'alpha_self_collision',
    'kinematic.position_gain_per_s',
    'dynamic.position_gain_per_s2',
    'dynamic.velocity_gain_per_s',
    'dynamic.nullspace_gain_per_s',
    'safety.influence_distance_m',
    'safety.margin_m',
    'safety.gain_per_s',
    'safety.task_weight',
    'safety.self_influence_distance_m',
    'safety.self_margin_m',
    'safety.joint_limit_margin_rad',
    'command_in.max_speed_m_s',
    'command_in.max_angular_speed_rad_s',
    'command_in.max_acceleration_m_s2',
    'command_in.goal_tolerance_m',
    'command_in.timeout_s',
    'joint_state_timeout_s',
    'obstacle_timeout_s',
)
#: Plant: the timeouts.
PLANT_TUNABLE = ('command_timeout_s', 'lockstep_timeout_s')
#: Tracker: the track timeout.
TRACKER_TUNABLE = ('kalman.track_timeout_s',)
TUNABLE = {
    'redundancy_controller': CONTROLLER_TUNABLE,
    'simulated_plant': PLANT_TUNABLE,
    'obstacle_tracker': TRACKER_TUNABLE,
}

_CHOICES = (
    'law',
    'measure',
    'saturation',
    'mode',
    'source',
    'task.orientation',
    'command_in.type',
    'command_out.type',
    'command_out.effort_includes_gravity',
    'safety.enabled',
    'safety.plane',
    'safety.self_collision',
    'safety.joint_limits',
    'plane.enabled',
    'self_collision.enabled',
    'joint_limits.enabled',
)


def structural_reason(name: str) -> str:
    """Why parameter ``name`` cannot change while the node runs."""
    if name.startswith('robot.') or name in ('initial_position_rad', 'initial_velocity_rad_s'):
        return 'the robot model and its state are built from it at start-up'
    if name in _CHOICES:
        return 'it chooses the law, its terms or the message types at start-up'
    if name.endswith('_rate_hz'):
        return "it sets the node's period and timers at start-up"
    if name.endswith(('.topic', 'topic', '.joints', 'frame_id')):
        return "the node's publishers, subscriptions and joint order are made at start-up"
    if name.startswith('timing.'):
        return 'it sets how the node is scheduled at start-up'
    return 'the node reads it at start-up only'


def read_only_text(node: str, name: str) -> str:
    """The refusal of a structural parameter (also the descriptor's constraint text)."""
    return (
        f"parameter '{node}.{name}' is read-only while the node runs: "
        f'{structural_reason(name)}; restart the node with the new value'
    )


def build_controller_settings(s: Any, v: Mapping[str, Any]) -> Any:
    """``ControllerSettings`` ``s`` with the tunable values ``v`` (``dataclasses.replace``)."""
    c = s.controller
    kinematic, dynamic, safety = c.kinematic, c.dynamic, c.safety
    if kinematic is not None:
        kinematic = replace(kinematic, position_gain_per_s=v['kinematic.position_gain_per_s'])
    if dynamic is not None:
        dynamic = replace(
            dynamic,
            position_gain_per_s2=v['dynamic.position_gain_per_s2'],
            velocity_gain_per_s=v['dynamic.velocity_gain_per_s'],
            nullspace_gain_per_s=v['dynamic.nullspace_gain_per_s'],
        )
    if safety is not None:
        safety = replace(
            safety,
            influence_distance_m=v['safety.influence_distance_m'],
            margin_m=v['safety.margin_m'],
            gain_per_s=v['safety.gain_per_s'],
            task_weight=v['safety.task_weight'],
            self_influence_distance_m=v['safety.self_influence_distance_m'],
            self_margin_m=v['safety.self_margin_m'],
            joint_limit_margin_rad=v['safety.joint_limit_margin_rad'],
        )
    config = replace(
        c,
        alpha_measure=v['alpha_measure'],
        alpha_manipulability=v['alpha_manipulability'],
        alpha_joint_limits=v['alpha_joint_limits'],
        # the plane and self-collision weights are kept as the settings had them when the
        # term is off (ControllerConfig then holds 0.0)
        alpha_plane=v['alpha_plane'] if c.plane is not None else c.alpha_plane,
        alpha_self_collision=(
            v['alpha_self_collision'] if c.self_collision is not None else c.alpha_self_collision
        ),
        kinematic=kinematic,
        dynamic=dynamic,
        safety=safety,
    )
    live = replace(
        s.live,
        max_speed_m_s=v['command_in.max_speed_m_s'],
        max_angular_speed_rad_s=v['command_in.max_angular_speed_rad_s'],
        max_acceleration_m_s2=v['command_in.max_acceleration_m_s2'],
        goal_tolerance_m=v['command_in.goal_tolerance_m'],
        timeout_s=v['command_in.timeout_s'],
    )
    return replace(
        s,
        controller=config,
        live=live,
        joint_state_timeout_s=v['joint_state_timeout_s'],
        obstacle_timeout_s=v['obstacle_timeout_s'],
    )


def build_plant_settings(s: Any, v: Mapping[str, Any]) -> Any:
    """``PlantSettings`` ``s`` with the tunable values ``v``."""
    return replace(
        s, command_timeout_s=v['command_timeout_s'], lockstep_timeout_s=v['lockstep_timeout_s']
    )


def build_tracker_settings(s: Any, v: Mapping[str, Any]) -> Any:
    """``TrackerSettings`` ``s`` with the tunable values ``v``."""
    return replace(s, track_timeout_s=v['kalman.track_timeout_s'])


#: Where a live value comes from, in the error line (``in -p ...`` / ``in FILE`` at start-up).
_SOURCE = 'set_parameters'


def _plain(value: Any) -> Any:
    if isinstance(value, str | bool | int | float) or value is None:
        return value
    return list(value)


class LiveParameters:
    """The set-parameters validation of one node (see the module docstring).

    Args:
        node: The node (its parameters declared).
        schema: Its parameter table.
        settings: Its current (frozen) settings.
        build: ``build(settings, tunable values) -> settings`` (raises ConfigError).
        tunable: The names that may change while the node runs.
    """

    def __init__(
        self,
        node: Any,
        schema: NodeSchema,
        settings: Any,
        build: Callable[[Any, Mapping[str, Any]], Any],
        tunable: tuple[str, ...],
    ):
        self._node = node
        self._node_name = node.get_name()
        self._specs: dict[str, ParamSpec] = {s.name: s for s in schema.params}
        for _list_name, specs in schema.items:
            for spec in specs:
                self._specs[spec.name] = spec
        self._tunable = frozenset(tunable)
        self._build = build
        self._values = {n: _plain(node.get_parameter(n).value) for n in tunable}
        self._settings = settings
        self._pending: Any = None
        self._pending_names: dict[str, Any] = {}
        #: Updates applied so far, and the last one (``name=value, ...``), for diagnostics.
        self.applied = 0
        self.last_update = ''
        node.add_on_set_parameters_callback(self._on_set)

    def _spec_of(self, name: str) -> ParamSpec | None:
        if name in self._specs:
            return self._specs[name]
        for pattern, spec in self._specs.items():  # per-item names: '{item}' stands for one
            if '{item}' in pattern:
                head, tail = pattern.split('{item}')
                if name.startswith(head) and name.endswith(tail) and len(name) > len(pattern) - 6:
                    return spec
        return None

    def _on_set(self, parameters: list) -> SetParametersResult:
        values = dict(self._values)
        changed: dict[str, Any] = {}
        for parameter in parameters:
            spec = self._spec_of(parameter.name)
            if spec is None:  # not ours (use_sim_time): the runtime's own rules
                continue
            if parameter.name not in self._tunable:
                return SetParametersResult(
                    successful=False, reason=read_only_text(self._node_name, parameter.name)
                )
            full = f'{self._node_name}.{parameter.name}'
            try:
                value = spec.validate(_plain(parameter.value), full, _SOURCE)
            except ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
            values[parameter.name] = _plain(value)
            changed[parameter.name] = value
        if not changed:
            return SetParametersResult(successful=True)
        base = self._settings if self._pending is None else self._pending
        try:
            settings = self._build(base, values)
        except ConfigError as err:
            name = err.name if err.name.startswith(self._node_name + '.') else None
            if name is None:
                name = f'{self._node_name}.{err.name}'
            return SetParametersResult(
                successful=False,
                reason=str(ConfigError(name, err.value, err.allowed, _SOURCE)),
            )
        self._values = values
        self._pending = settings
        self._pending_names.update(changed)
        return SetParametersResult(successful=True)

    def take(self) -> Any:
        """The settings accepted since the last call, or None (call at a period boundary)."""
        settings, self._pending = self._pending, None
        if settings is None:
            return None
        self._settings = settings
        self.applied += 1
        self.last_update = ', '.join(f'{n}={v!r}' for n, v in self._pending_names.items())
        self._pending_names = {}
        self._node.get_logger().info(f'parameters applied: {self.last_update}')
        return settings

    def diagnostics(self) -> dict[str, Any]:
        """``parameter_updates`` and ``last_update`` for the node's diagnostics."""
        return {'parameter_updates': self.applied, 'last_update': self.last_update or 'none'}


def retune_controller(controller: Any, settings: Any, inputs: Any, live: Any) -> None:
    """Swap ``settings`` (from :meth:`LiveParameters.take`) into a running controller node.

    ``controller``: its :class:`~collidability_ros.core.control.controller.RedundancyController`
    (the config is read at each step; the live trajectory, if any, is kept), ``inputs``: its
    :class:`~collidability_ros.core.control.control_inputs.ControlInputs` (the timeouts),
    ``live``: its
    :class:`.live_input.LiveInput` or None (the shaping bounds of the live trajectory and of
    its motion in progress). The safety filter reads its ``config`` at each call.
    """
    controller.config = replace(settings.controller, trajectory=controller.config.trajectory)
    safety_filter = controller.safety_filter
    if safety_filter is not None and settings.controller.safety is not None:
        safety_filter.config = settings.controller.safety
    inputs.joint_state_timeout_s = settings.joint_state_timeout_s
    inputs.obstacle_timeout_s = settings.obstacle_timeout_s
    if live is not None:
        trajectory = live.trajectory
        trajectory.limits = settings.live
        if getattr(trajectory, 'motion', None) is not None:
            trajectory.motion.limits = settings.live
