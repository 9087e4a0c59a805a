"""Message layer: ROS messages to and from core types, and the telemetry layout.

Sits above :mod:`collidability_ros.core` (beside :mod:`collidability_ros.runtime`, whose
message classes it fills) and below recording, plots, nodes and cli, which all share these
definitions: :mod:`.conversions` (joint states, commands, obstacle markers, diagnostics,
stamps) and :mod:`.telemetry` (the controller's ``~/telemetry`` layout, pure Python).
"""

__all__: list[str] = []
