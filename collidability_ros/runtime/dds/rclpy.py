"""rclpy-shaped namespace of the DDS runtime: ``rclpy.init/spin/...`` plus submodules.

``rclpy.qos``, ``rclpy.time``, ``rclpy.duration``, ``rclpy.clock``, ``rclpy.executors``,
``rclpy.node``, ``rclpy.parameter``, ``rclpy.logging`` and ``rclpy.serialization`` are available
as attributes, with the rclpy names nodes use.
"""

from __future__ import annotations

import types as _pytypes

from collidability_ros.runtime.dds import clock, interfaces, logging, node, qos
from collidability_ros.runtime.dds import executor as executors
from collidability_ros.runtime.dds import parameters as parameter
from collidability_ros.runtime.dds.arguments import remove_ros_args
from collidability_ros.runtime.dds.context import (
    Context,
    get_default_context,
    install_signal_handlers,
)
from collidability_ros.runtime.dds.executor import SingleThreadedExecutor
from collidability_ros.runtime.dds.node import Node

__all__ = [
    'init',
    'ok',
    'shutdown',
    'try_shutdown',
    'create_node',
    'spin',
    'spin_once',
    'get_global_executor',
    'get_default_context',
    'remove_ros_args',
    'Context',
    'clock',
    'time',
    'duration',
    'qos',
    'executors',
    'node',
    'parameter',
    'logging',
    'serialization',
    'utilities',
]

time = clock
duration = clock
serialization = _pytypes.SimpleNamespace(
    serialize_message=interfaces.serialize_message,
    deserialize_message=lambda serialized_message, message_type: interfaces.deserialize_message(
        serialized_message, message_type
    ),
)
utilities = _pytypes.SimpleNamespace(remove_ros_args=remove_ros_args)


class InitContextManager:
    """Returned by :func:`init`; ``with rclpy.init(): ...`` shuts down on exit (Jazzy)."""

    def __init__(self, context: Context):
        self.context = context

    def __enter__(self) -> InitContextManager:
        return self

    def __exit__(self, *exc_info) -> None:
        self.context.try_shutdown()


def init(*, args=None, context=None, domain_id=None, signal_handler_options=None):
    """Initialize the runtime: parse ``--ros-args`` and install SIGINT/SIGTERM handlers."""
    context = get_default_context() if context is None else context
    context.init(args, domain_id=domain_id)
    if context is get_default_context() and signal_handler_options in (None, True):
        install_signal_handlers()
    return InitContextManager(context)


def ok(*, context=None) -> bool:
    """True while the context is initialized and not shut down."""
    return (context or get_default_context()).ok()


def shutdown(*, context=None, uninstall_handlers=None) -> None:
    """Shut down (RuntimeError if not initialized); wakes every spinning executor."""
    (context or get_default_context()).shutdown()


def try_shutdown(*, context=None) -> None:
    """Shut down if initialized, else do nothing."""
    (context or get_default_context()).try_shutdown()


def create_node(node_name: str, *, context=None, cli_args=None, namespace=None, **kwargs) -> Node:
    """Same as ``Node(node_name, ...)``."""
    return Node(node_name, context=context, cli_args=cli_args, namespace=namespace, **kwargs)


_executor: SingleThreadedExecutor | None = None


def get_global_executor() -> SingleThreadedExecutor:
    """The process-wide executor used by :func:`spin` and :func:`spin_once`."""
    global _executor
    if _executor is None:
        _executor = SingleThreadedExecutor()
    return _executor


def spin_once(node: Node, *, executor=None, timeout_sec: float | None = None) -> None:
    """Wait up to ``timeout_sec`` [s] for work of ``node`` and execute it."""
    executor = get_global_executor() if executor is None else executor
    executor.add_node(node)
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    finally:
        executor.remove_node(node)


def spin(node: Node, executor=None) -> None:
    """Execute ``node``'s callbacks until shutdown (SIGTERM: ExternalShutdownException)."""
    executor = get_global_executor() if executor is None else executor
    executor.add_node(node)
    try:
        executor.spin()
    finally:
        executor.remove_node(node)
