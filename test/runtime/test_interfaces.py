"""CDR of our Jazzy message bindings equals rosbags' reference serializer; defaults as rclpy."""

import array
import struct

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from collidability_ros.core.exceptions import InputError
from collidability_ros.runtime.dds import interfaces as itf
from collidability_ros.runtime.dds.interfaces import get_message

STORE = get_typestore(Stores.ROS2_JAZZY)
M = get_message


def to_rosbags(value, ros_type=None):
    """Convert one of our messages into the rosbags class instance (numpy primitive arrays)."""
    if itf.is_message(value):
        ros_type = value.__ros_type__
        cls = STORE.types[ros_type]
        _, fields = STORE.fielddefs[ros_type]
        kwargs = {}
        for name, (nodetype, rest) in fields:
            v = getattr(value, name)
            kind = int(nodetype)
            if kind in (3, 4) and int(rest[0][0]) == 1 and rest[0][1][0] != 'string':
                if isinstance(v, bytes):
                    v = list(v)
                kwargs[name] = np.asarray(v, dtype=STORE_DTYPES[rest[0][1][0]])
            elif kind in (3, 4):
                kwargs[name] = [to_rosbags(e) for e in v]
            elif kind == 1 and rest[0] == 'byte':
                kwargs[name] = v[0]
            else:
                kwargs[name] = to_rosbags(v)
        return cls(**kwargs)
    return value


STORE_DTYPES = {
    'bool': np.bool_,
    'byte': np.uint8,
    'char': np.uint8,
    'int8': np.int8,
    'uint8': np.uint8,
    'int16': np.int16,
    'uint16': np.uint16,
    'int32': np.int32,
    'uint32': np.uint32,
    'int64': np.int64,
    'uint64': np.uint64,
    'float32': np.float32,
    'float64': np.float64,
}


def header(frame='base_link', sec=17, nanosec=123456789):
    return M('std_msgs/Header')(
        stamp=M('builtin_interfaces/Time')(sec=sec, nanosec=nanosec), frame_id=frame
    )


def samples():
    """One non-trivial instance of every used type (floats exactly representable in float32)."""
    point = M('geometry_msgs/Point')(x=1.5, y=-2.25, z=3.0)
    quat = M('geometry_msgs/Quaternion')(x=0.0, y=0.5, z=-0.5, w=0.7071)
    pose = M('geometry_msgs/Pose')(position=point, orientation=quat)
    vec = M('geometry_msgs/Vector3')(x=0.1, y=0.2, z=0.3)
    color = M('std_msgs/ColorRGBA')(r=1.0, g=0.5, b=0.25, a=0.75)
    image = M('sensor_msgs/CompressedImage')(header=header('cam'), format='png', data=[1, 2, 3])
    marker = M('visualization_msgs/Marker')(
        header=header('world'),
        ns='obstacles',
        id=7,
        type=M('visualization_msgs/Marker').SPHERE_LIST,
        action=M('visualization_msgs/Marker').ADD,
        pose=pose,
        scale=vec,
        color=color,
        lifetime=M('builtin_interfaces/Duration')(sec=1, nanosec=5),
        frame_locked=True,
        points=[point, M('geometry_msgs/Point')(x=4.0)],
        colors=[color],
        texture_resource='package://tex.png',
        texture=image,
        uv_coordinates=[M('visualization_msgs/UVCoordinate')(u=0.5, v=0.25)],
        text='hello é',
        mesh_resource='package://mesh.dae',
        mesh_file=M('visualization_msgs/MeshFile')(filename='m.stl', data=b'\x00\x01\xff'),
        mesh_use_embedded_materials=True,
    )
    status = M('diagnostic_msgs/DiagnosticStatus')(
        level=M('diagnostic_msgs/DiagnosticStatus').WARN,
        name='controller',
        message='slow',
        hardware_id='arm',
        values=[M('diagnostic_msgs/KeyValue')(key='loop_ms', value='1.2')],
    )
    layout = M('std_msgs/MultiArrayLayout')(
        dim=[M('std_msgs/MultiArrayDimension')(label='rows', size=2, stride=6)], data_offset=1
    )
    return [
        M('builtin_interfaces/Time')(sec=-3, nanosec=999),
        M('builtin_interfaces/Duration')(sec=2, nanosec=1),
        header(),
        color,
        M('std_msgs/String')(data='collidability'),
        M('std_msgs/Float64MultiArray')(layout=layout, data=np.array([1.0, -2.0, 3.5])),
        layout,
        M('std_msgs/MultiArrayDimension')(label='x', size=3, stride=3),
        M('sensor_msgs/JointState')(
            header=header(),
            name=['panda_joint1', 'panda_joint2', 'j3'],
            position=[0.1, -0.2, 0.3],
            velocity=array.array('d', [1.0, 2.0, 3.0]),
            effort=[],
        ),
        image,
        point,
        M('geometry_msgs/PointStamped')(header=header('tip'), point=point),
        vec,
        quat,
        pose,
        M('geometry_msgs/Wrench')(force=vec, torque=point),
        M('geometry_msgs/WrenchStamped')(
            header=header(), wrench=M('geometry_msgs/Wrench')(force=vec)
        ),
        marker,
        M('visualization_msgs/MarkerArray')(markers=[marker, M('visualization_msgs/Marker')()]),
        M('visualization_msgs/UVCoordinate')(u=1.0, v=2.0),
        M('visualization_msgs/MeshFile')(filename='a', data=[]),
        M('diagnostic_msgs/DiagnosticArray')(header=header(), status=[status, status]),
        status,
        M('diagnostic_msgs/KeyValue')(key='k', value='v'),
        M('rosgraph_msgs/Clock')(clock=M('builtin_interfaces/Time')(sec=12, nanosec=500)),
        M('std_msgs/Int8')(data=-7),
        M('geometry_msgs/TwistStamped')(
            header=header('panda_link0'),
            twist=M('geometry_msgs/Twist')(linear=vec, angular=M('geometry_msgs/Vector3')(z=-1.5)),
        ),
        M('geometry_msgs/PoseStamped')(header=header('world'), pose=pose),
        M('trajectory_msgs/JointTrajectory')(
            header=header(),
            joint_names=['panda_joint1', 'panda_joint2'],
            points=[
                M('trajectory_msgs/JointTrajectoryPoint')(
                    positions=[0.5, -0.25],
                    velocities=[1.0, 0.0],
                    accelerations=[],
                    effort=[],
                    time_from_start=M('builtin_interfaces/Duration')(sec=0, nanosec=4000000),
                ),
                M('trajectory_msgs/JointTrajectoryPoint')(positions=[0.75, 2.0]),
            ],
        ),
    ]


def test_every_used_type_has_a_sample():
    assert {m.__ros_type__ for m in samples()} == set(itf.USED_TYPES)


@pytest.mark.parametrize('msg', samples(), ids=lambda m: m.__ros_type__)
def test_cdr_equals_rosbags_and_round_trips(msg):
    ros_type = msg.__ros_type__
    ours = itf.serialize_message(msg)
    reference = bytes(STORE.serialize_cdr(to_rosbags(msg), ros_type))
    assert ours == reference
    back = itf.deserialize_message(ours, type(msg))
    assert itf.serialize_message(back) == ours
    # rosbags decodes our bytes to the same values
    assert bytes(STORE.serialize_cdr(STORE.deserialize_cdr(ours, ros_type), ros_type)) == ours


@pytest.mark.parametrize('ros_type', itf.USED_TYPES)
def test_defaults_serialize_like_rosbags_defaults(ros_type):
    msg = get_message(ros_type)()
    assert itf.deserialize_message(itf.serialize_message(msg), type(msg)) == msg
    assert bytes(STORE.serialize_cdr(to_rosbags(msg), ros_type)) == itf.serialize_message(msg)


def test_defaults_and_names_follow_rclpy():
    js = M('sensor_msgs/msg/JointState')()
    assert (js.name, js.position, js.header.frame_id, js.header.stamp.sec) == ([], [], '', 0)
    assert M('geometry_msgs/Quaternion')().w == 1.0
    marker = M('visualization_msgs/Marker')()
    assert (
        marker.texture.format == '' and marker.mesh_file.data == [] and marker.uv_coordinates == []
    )
    assert M('visualization_msgs/Marker').DELETEALL == 3
    assert M('diagnostic_msgs/DiagnosticStatus').ERROR == b'\x02'
    assert M('diagnostic_msgs/DiagnosticStatus')().level == b'\x00'
    assert M('sensor_msgs/JointState').__ros_type__ == 'sensor_msgs/msg/JointState'
    assert M('sensor_msgs/JointState').__idl_typename__ == 'sensor_msgs::msg::dds_::JointState_'
    assert itf.get_module('sensor_msgs').JointState is M('sensor_msgs/msg/JointState')
    fields = M('sensor_msgs/JointState').get_fields_and_field_types()
    assert fields['position'] == 'sequence<double>' or fields['position'].startswith('sequence')


def test_big_endian_payload_decodes():
    msg = M('geometry_msgs/PointStamped')(
        header=header('x'), point=M('geometry_msgs/Point')(x=2.0)
    )

    be = b'\x00\x00\x00\x00' + struct.pack('>iII', 17, 123456789, 2) + b'x\x00' + bytes(2)
    be += struct.pack('>ddd', 2.0, 0.0, 0.0)
    assert itf.deserialize_message(be, type(msg)) == msg


def test_garbage_raises_input_error():
    with pytest.raises(InputError):
        itf.deserialize_message(b'\x00\x01\x00\x00\xff', M('sensor_msgs/JointState'))
    with pytest.raises(InputError):
        itf.deserialize_message(b'\x00\x07\x00\x00', M('std_msgs/String'))


def test_facade_serialization_helpers():
    from collidability_ros.runtime import deserialize_message, serialize_message
    from collidability_ros.runtime.msgs import JointState

    msg = JointState(name=['a'], position=[1.0])
    assert deserialize_message(serialize_message(msg), JointState) == msg
