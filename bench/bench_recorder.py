"""Benchmark of the MCAP recorder in the shape of the whole system at 1 kHz.

Writes N seconds of data (log time) as fast as possible with :class:`McapWriter`, topics and
rates as the running system publishes them, and measures for each writer configuration:

* messages/s and MB/s sustained (wall clock),
* core share = process CPU time / recorded data duration (1.0 = one full core to keep up in
  real time; the budget is 0.20),
* file size, and the time to read the file back with :func:`read_recording`.

Messages are serialised once beforehand (a pool of variants per topic): the recorder receives
CDR bytes from DDS, so serialisation is not part of its cost. Run::

    python bench/bench_recorder.py --seconds 20

Writes ``bench/results_recorder.json`` and prints a table. Not a test: no pass/fail.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import tempfile
import time

import numpy as np

from collidability_ros.recording import McapWriter, jazzy_typestore, read_recording

TS = jazzy_typestore()
T = TS.types
HERE = Path(__file__).resolve().parent


def _header(t_ns: int):
    stamp = T['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return T['std_msgs/msg/Header'](stamp=stamp, frame_id='world')


def _array(n: int, x: float):
    dim = T['std_msgs/msg/MultiArrayDimension'](label='x', size=n, stride=n)
    layout = T['std_msgs/msg/MultiArrayLayout'](dim=[dim], data_offset=0)
    return T['std_msgs/msg/Float64MultiArray'](layout=layout, data=np.full(n, x))


def _markers(n: int, t_ns: int):
    m, g = T['visualization_msgs/msg/Marker'], T
    empty = np.zeros(0, np.uint8)
    return T['visualization_msgs/msg/MarkerArray'](
        markers=[
            m(
                header=_header(t_ns),
                ns='bench',
                id=k,
                type=m.SPHERE,
                action=m.ADD,
                pose=g['geometry_msgs/msg/Pose'](
                    position=g['geometry_msgs/msg/Point'](x=0.1 * k, y=0.2, z=0.3),
                    orientation=g['geometry_msgs/msg/Quaternion'](x=0, y=0, z=0, w=1),
                ),
                scale=g['geometry_msgs/msg/Vector3'](x=0.1, y=0.1, z=0.1),
                color=g['std_msgs/msg/ColorRGBA'](r=1.0, g=0.5, b=0.0, a=1.0),
                lifetime=g['builtin_interfaces/msg/Duration'](sec=0, nanosec=0),
                frame_locked=False,
                points=[],
                colors=[],
                texture_resource='',
                texture=g['sensor_msgs/msg/CompressedImage'](
                    header=_header(t_ns), format='', data=empty
                ),
                uv_coordinates=[],
                text='',
                mesh_resource='',
                mesh_file=g['visualization_msgs/msg/MeshFile'](filename='', data=empty),
                mesh_use_embedded_materials=False,
            )
            for k in range(n)
        ]
    )


def _message(topic: str, i: int, t_ns: int):
    x = 0.001 * i
    if topic == '/joint_states':
        return T['sensor_msgs/msg/JointState'](
            header=_header(t_ns),
            name=[f'panda_joint{k}' for k in range(1, 8)],
            position=np.full(7, x),
            velocity=np.full(7, -x),
            effort=np.full(7, 2 * x),
        )
    if topic == '/joint_command':
        return _array(7, x)
    if topic == '/telemetry':
        return _array(45, x)  # ~400 B
    if topic == '/ee_target':
        point = T['geometry_msgs/msg/Point'](x=x, y=0.0, z=0.5)
        return T['geometry_msgs/msg/PointStamped'](header=_header(t_ns), point=point)
    if topic == '/obstacles':
        return _markers(5, t_ns)
    if topic == '/robot_markers':
        return _markers(10, t_ns)
    if topic == '/clock':
        stamp = T['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        return T['rosgraph_msgs/msg/Clock'](clock=stamp)
    if topic == '/diagnostics':
        kv = T['diagnostic_msgs/msg/KeyValue'](key='loop_rate_hz', value='1000.0')
        status = T['diagnostic_msgs/msg/DiagnosticStatus'](
            level=0, name='controller', message='ok', hardware_id='sim', values=[kv] * 8
        )
        return T['diagnostic_msgs/msg/DiagnosticArray'](header=_header(t_ns), status=[status])
    raise KeyError(topic)


# topic, type, rate [Hz]
TOPICS = (
    ('/joint_states', 'sensor_msgs/msg/JointState', 1000),
    ('/joint_command', 'std_msgs/msg/Float64MultiArray', 1000),
    ('/telemetry', 'std_msgs/msg/Float64MultiArray', 1000),
    ('/ee_target', 'geometry_msgs/msg/PointStamped', 1000),
    ('/clock', 'rosgraph_msgs/msg/Clock', 1000),
    ('/obstacles', 'visualization_msgs/msg/MarkerArray', 100),
    ('/robot_markers', 'visualization_msgs/msg/MarkerArray', 50),
    ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 1),
)


def _schedule(seconds: float):
    """(t_ns, topic index) of every message of ``seconds`` of data, in time order."""
    events = []
    for k, (_, _, rate) in enumerate(TOPICS):
        period = 10**9 // rate
        events += [(n * period, k) for n in range(int(seconds * rate))]
    events.sort()
    return events


def run(config: dict, seconds: float, pool: list[list[bytes]], tmp: Path) -> dict:
    path = tmp / f'bench_{config["name"]}.mcap'
    events = _schedule(seconds)
    t0 = 1_700_000_000 * 10**9
    cpu0, wall0 = time.process_time(), time.perf_counter()
    with McapWriter(path, **config['kwargs']) as writer:
        for n, (dt, k) in enumerate(events):
            topic, type_name, _ = TOPICS[k]
            variants = pool[k]
            writer.write(topic, type_name, variants[n % len(variants)], t0 + dt)
        payload = writer.payload_bytes
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    size = path.stat().st_size
    r0 = time.perf_counter()
    count = sum(1 for _ in read_recording(path))
    read_s = time.perf_counter() - r0
    path.unlink()
    return {
        'config': config['name'],
        'data_s': seconds,
        'messages': len(events),
        'messages_read_back': count,
        'wall_s': wall,
        'cpu_s': cpu,
        'messages_per_s': len(events) / wall,
        'payload_MB_per_s': payload / wall / 1e6,
        'data_payload_MB_per_data_s': payload / seconds / 1e6,
        'file_MB': size / 1e6,
        'compression_ratio': payload / size,
        'core_share': cpu / seconds,
        'read_s': read_s,
    }


CONFIGS = (
    {'name': 'zstd', 'kwargs': {'compression': 'zstd'}},
    {'name': 'zstd+fsync', 'kwargs': {'compression': 'zstd', 'fsync': True}},
    {'name': 'lz4', 'kwargs': {'compression': 'lz4'}},
    {'name': 'none', 'kwargs': {'compression': 'none'}},
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='data duration [s]')
    parser.add_argument('--out', type=Path, default=HERE / 'results_recorder.json')
    args = parser.parse_args()
    pool = [
        [bytes(TS.serialize_cdr(_message(topic, i, i * 10**6), type_name)) for i in range(64)]
        for topic, type_name, _ in TOPICS
    ]
    sizes = {topic: len(p[0]) for (topic, _, _), p in zip(TOPICS, pool, strict=True)}
    with tempfile.TemporaryDirectory() as tmp:
        results = [run(c, args.seconds, pool, Path(tmp)) for c in CONFIGS]
    out = {
        'machine': {'python': platform.python_version(), 'cpus': os.cpu_count()},
        'topics': [
            {'topic': t, 'type': ty, 'rate_hz': r, 'bytes': sizes[t]} for t, ty, r in TOPICS
        ],
        'results': results,
    }
    args.out.write_text(json.dumps(out, indent=2) + '\n')
    print(f'{len(TOPICS)} topics, {sum(r for *_, r in TOPICS)} msg/s, {args.seconds:g} s of data')
    cols = ('config', 'msg/s', 'MB/s', 'core share', 'file MB', 'ratio', 'read s')
    print('{:<12} {:>10} {:>8} {:>11} {:>9} {:>7} {:>7}'.format(*cols))
    for r in results:
        print(
            f'{r["config"]:<12} {r["messages_per_s"]:>10.0f} {r["payload_MB_per_s"]:>8.2f} '
            f'{r["core_share"]:>11.3f} {r["file_MB"]:>9.2f} {r["compression_ratio"]:>7.1f} '
            f'{r["read_s"]:>7.2f}'
        )
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
