"""``collidability_system``: several of the nodes in one process, on one executor.

The manual composition of ROS 2 (``composition/src/manual_composition.cpp`` of ros2/demos: make
the nodes, ``executor.add_node`` each, spin the executor) for the node classes of this package::

    collidability_system [NODE ...] [--intra-process] --ros-args --params-file FILE.yaml
                         [-p node:name:=value] [-r node:from:=to] [-r node:__ns:=/ns] ...

``NODE`` is any set of ``obstacle_tracker``, ``redundancy_controller``, ``simulated_plant`` and
``recorder`` (default: the first three). They are built in that order whatever the command line
order (the recorder first, so it sees everything; the plant last, as it publishes its first
state when built) and spun together on one ``SingleThreadedExecutor`` (rclpy's, or the DDS
runtime's with the same API).

Arguments follow the rules of a process holding several nodes: every ``--ros-args`` rule applies
to every node, unless it is prefixed with a node name (``-r talker:__node:=my_talker``, "Passing
remapping arguments to specific nodes", docs.ros.org/en/jazzy/How-To-Guides/Node-arguments.html;
``-p node:name:=value`` likewise), and one params file holds a section per node (``node_name:``,
``/ns/node_name:``, ``/**:``). So ``-p use_sim_time:=true`` would reach the lockstep plant too,
which refuses it: give it as ``-p redundancy_controller:use_sim_time:=true`` etc.

Lockstep needs no thread of its own: no callback blocks. The plant publishes a state and returns;
the controller's answer, delivered by Cyclone DDS to the reader of the same participant when it
is written, is taken by the next ``spin_once``, whose callback integrates and publishes the next
state. The plant's 50 ms re-publication timer is a wall timer of the same executor.

Delivery between the nodes: Cyclone DDS's local delivery (the nodes share the process's
participant: serialised, no network). ``--intra-process`` (DDS runtime only; rclpy has no such
option) hands the message object over instead, as rclcpp's intra-process communication does
(``Context.intra_process`` of :mod:`collidability_ros.runtime.dds.context`); the recorder's raw
subscriptions and other processes still receive everything over DDS.

Busy waiting (``timing.busy_wait`` of any node) spins the whole executor without sleeping; a
``timing.cpu`` (the controller's, else the plant's) pins the process. The run ends as the
separate nodes' runs do: the plant's ``duration_s`` (exit 0), SIGINT/SIGTERM (exit 0), an
invalid configuration (exit 2); then the nodes' last words (``before_exit``), the recorder takes
what is still queued and finishes its file, and the nodes are destroyed in reverse order.
"""

from __future__ import annotations

from collections.abc import Callable
import gc
import signal
import sys

from collidability_ros.core.exceptions import CollidabilityError, ConfigError
from collidability_ros.nodes.common import (
    EXIT_CONFIG,
    RunComplete,
    _before_exit,
    init,
    pin_to_cpu,
)
from collidability_ros.nodes.obstacle_tracker import ObstacleTracker
from collidability_ros.nodes.parameters import FatalConfigError
from collidability_ros.nodes.recorder import Recorder
from collidability_ros.nodes.redundancy_controller import RedundancyControllerNode
from collidability_ros.nodes.simulated_plant import SimulatedPlant
from collidability_ros.runtime import (
    RUNTIME,
    ExternalShutdownException,
    Node,
    SingleThreadedExecutor,
    rclpy,
)

__all__ = [
    'NODE_CLASSES',
    'DEFAULT_NODES',
    'parse_node_names',
    'build_nodes',
    'spin_nodes',
    'main',
]

#: The composable nodes in build order (executable name -> class).
NODE_CLASSES: dict[str, Callable[[], Node]] = {
    'recorder': Recorder,
    'obstacle_tracker': ObstacleTracker,
    'redundancy_controller': RedundancyControllerNode,
    'simulated_plant': SimulatedPlant,
}
DEFAULT_NODES = ('obstacle_tracker', 'redundancy_controller', 'simulated_plant')
#: Whose ``timing.cpu`` pins the process, first found.
_PIN_ORDER = ('redundancy_controller', 'simulated_plant')
_DRAIN_ROUNDS = 1000
INTRA_PROCESS_FLAG = '--intra-process'
#: The longest wait of one spin [s] (how soon a signal ends the loop).
SIGNAL_POLL_S = 0.02


def parse_node_names(words: list[str]) -> tuple[str, ...]:
    """The node executables named on the command line, in build order (default three).

    Raises:
        ConfigError: an unknown or repeated name.
    """
    allowed = ', '.join(NODE_CLASSES)
    for word in words:
        if word not in NODE_CLASSES:
            raise ConfigError('collidability_system NODE', word, f'one of {allowed}')
        if words.count(word) > 1:
            raise ConfigError('collidability_system NODE', word, 'each node at most once')
    chosen = words or list(DEFAULT_NODES)
    return tuple(name for name in NODE_CLASSES if name in chosen)


def build_nodes(names: tuple[str, ...]) -> dict[str, Node]:
    """Construct the named nodes in order (``rclpy.init`` done); destroys them on an error."""
    nodes: dict[str, Node] = {}
    try:
        for name in names:
            nodes[name] = NODE_CLASSES[name]()
    except BaseException:
        for node in reversed(nodes.values()):
            _destroy(node)
        raise
    return nodes


def _destroy(node: Node) -> None:
    if isinstance(node, Recorder):
        node.close()
    node.destroy_node()


def _drain_recorder(executor, recorder: Recorder) -> None:
    """Serve the recorder alone until a round takes nothing (what arrived before the end)."""
    for node in executor.get_nodes():
        if node is not recorder:
            executor.remove_node(node)
    for _ in range(_DRAIN_ROUNDS):
        count = recorder.writer.message_count
        executor.spin_once(timeout_sec=0.0)
        if recorder.writer.message_count == count:
            break


def spin_nodes(nodes: dict[str, Node]) -> None:
    """Spin ``nodes`` on one SingleThreadedExecutor until the run ends (exceptions propagate)."""
    executor = SingleThreadedExecutor()
    for node in nodes.values():
        executor.add_node(node)
    settings = {name: getattr(node, 'settings', None) for name, node in nodes.items()}
    for name in _PIN_ORDER:
        cpu = getattr(settings.get(name), 'cpu', -1)
        if cpu >= 0:
            pin_to_cpu(cpu, f'{nodes[name].get_name()}.timing.cpu')
            break
    busy = any(getattr(s, 'busy_wait', False) for s in settings.values())
    # With the recorder, SIGINT/SIGTERM only end the loop (as the recorder's own spin does):
    # the context stays up, so the recorder can take what is still queued before it closes.
    # The handlers only append to a list (as the recorder's): Event.set() in a handler can
    # deadlock on the Event's own lock when the signal lands inside Event.wait().
    stopped: list[int] = []
    signals = (signal.SIGINT, signal.SIGTERM) if 'recorder' in nodes else ()
    handlers = {sig: signal.signal(sig, lambda sig, _: stopped.append(sig)) for sig in signals}
    gc.collect()
    gc.freeze()  # as common.run: a full collection no longer walks the models mid-run
    try:
        # Always a bounded wait (common.spin_bounded): on rclpy an unbounded rcl_wait keeps a
        # signal's Python handler from running until something is due.
        timeout_s = 0.0 if busy else SIGNAL_POLL_S
        while rclpy.ok() and not stopped:
            executor.spin_once(timeout_sec=timeout_s)
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        gc.unfreeze()
        for node in nodes.values():
            _before_exit(node)
        recorder = nodes.get('recorder')
        if recorder is not None and rclpy.ok():
            _drain_recorder(executor, recorder)
        executor.shutdown()


def main(args: list[str] | None = None) -> int:
    """Build the named nodes, spin them together; the process exit status."""
    argv = list(sys.argv if args is None else args)
    init(argv)
    nodes: dict[str, Node] = {}
    try:
        user = rclpy.utilities.remove_ros_args(argv)[1:]
        if INTRA_PROCESS_FLAG in user:
            user.remove(INTRA_PROCESS_FLAG)
            if RUNTIME != 'dds':
                raise ConfigError(
                    f'collidability_system {INTRA_PROCESS_FLAG}', RUNTIME, 'the dds runtime'
                )
            rclpy.get_default_context().intra_process = True
        nodes = build_nodes(parse_node_names(user))
        spin_nodes(nodes)
    except FatalConfigError:
        return EXIT_CONFIG
    except CollidabilityError as err:  # raised before a node could log it
        rclpy.logging.get_logger('collidability_system').fatal(str(err))
        return EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException, RunComplete):
        pass
    finally:
        for node in reversed(nodes.values()):
            _destroy(node)
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
