"""Message classes the nodes use, from the active runtime (rclpy packages or DDS bindings).

``from collidability_ros.runtime.msgs import JointState, MarkerArray, ...``; on rclpy these are
``sensor_msgs.msg.JointState`` etc., on the DDS runtime the generated Jazzy classes.
"""

from __future__ import annotations

from collidability_ros.runtime import RUNTIME, get_message_class

__all__ = [
    'Time',
    'DurationMsg',
    'Header',
    'ColorRGBA',
    'String',
    'Float64MultiArray',
    'MultiArrayLayout',
    'MultiArrayDimension',
    'JointState',
    'CompressedImage',
    'Point',
    'PointStamped',
    'Vector3',
    'Quaternion',
    'Pose',
    'Wrench',
    'WrenchStamped',
    'Marker',
    'MarkerArray',
    'UVCoordinate',
    'MeshFile',
    'DiagnosticArray',
    'DiagnosticStatus',
    'KeyValue',
    'Clock',
    'Int8',
    'Twist',
    'TwistStamped',
    'PoseStamped',
    'JointTrajectory',
    'JointTrajectoryPoint',
    'RUNTIME',
]

Time = get_message_class('builtin_interfaces/msg/Time')
DurationMsg = get_message_class('builtin_interfaces/msg/Duration')
Header = get_message_class('std_msgs/msg/Header')
ColorRGBA = get_message_class('std_msgs/msg/ColorRGBA')
String = get_message_class('std_msgs/msg/String')
Float64MultiArray = get_message_class('std_msgs/msg/Float64MultiArray')
MultiArrayLayout = get_message_class('std_msgs/msg/MultiArrayLayout')
MultiArrayDimension = get_message_class('std_msgs/msg/MultiArrayDimension')
JointState = get_message_class('sensor_msgs/msg/JointState')
CompressedImage = get_message_class('sensor_msgs/msg/CompressedImage')
Point = get_message_class('geometry_msgs/msg/Point')
PointStamped = get_message_class('geometry_msgs/msg/PointStamped')
Vector3 = get_message_class('geometry_msgs/msg/Vector3')
Quaternion = get_message_class('geometry_msgs/msg/Quaternion')
Pose = get_message_class('geometry_msgs/msg/Pose')
Wrench = get_message_class('geometry_msgs/msg/Wrench')
WrenchStamped = get_message_class('geometry_msgs/msg/WrenchStamped')
Marker = get_message_class('visualization_msgs/msg/Marker')
MarkerArray = get_message_class('visualization_msgs/msg/MarkerArray')
UVCoordinate = get_message_class('visualization_msgs/msg/UVCoordinate')
MeshFile = get_message_class('visualization_msgs/msg/MeshFile')
DiagnosticArray = get_message_class('diagnostic_msgs/msg/DiagnosticArray')
DiagnosticStatus = get_message_class('diagnostic_msgs/msg/DiagnosticStatus')
KeyValue = get_message_class('diagnostic_msgs/msg/KeyValue')
Clock = get_message_class('rosgraph_msgs/msg/Clock')
Int8 = get_message_class('std_msgs/msg/Int8')
Twist = get_message_class('geometry_msgs/msg/Twist')
TwistStamped = get_message_class('geometry_msgs/msg/TwistStamped')
PoseStamped = get_message_class('geometry_msgs/msg/PoseStamped')
JointTrajectory = get_message_class('trajectory_msgs/msg/JointTrajectory')
JointTrajectoryPoint = get_message_class('trajectory_msgs/msg/JointTrajectoryPoint')
