"""``ros2 param dump`` of each node restarts it unchanged (issue 20, item 3).

Every parameter is declared with a typed value (an optional one with its documented sentinel,
``core.config.params.UNSET``), so ``get_parameters`` of all the names ``list_parameters`` gives
answers every one (rclpy's ``ParameterService`` answers nothing if one has no value: the dump
was ``ros__parameters: {}``), and ``describe_parameters`` of all of them too. The dump is made
as ros2cli's ``ros2param/verb/dump.py`` makes it (:class:`param_client.ParamClient`); the node
restarted from that file alone dumps the same text.
"""

from pathlib import Path
import sys

from cyclonedds.domain import DomainParticipant
from dds_helpers import REPO, Proc, new_domain
from param_client import ParamClient
import pytest
import yaml

from collidability_ros.core.config.params import SCHEMAS
from collidability_ros.runtime.dds.discovery import loopback_environment

CONFIG = Path(REPO) / 'config'
MODULES = {
    'obstacle_tracker': 'collidability_ros.nodes.obstacle_tracker',
    'redundancy_controller': 'collidability_ros.nodes.redundancy_controller',
    'simulated_plant': 'collidability_ros.nodes.simulated_plant',
}
READY = {
    'obstacle_tracker': '[INFO]',
    'redundancy_controller': '[INFO]',
    'simulated_plant': '[INFO]',
}


def _start(node: str, domain: int, params_file: Path) -> Proc:
    args = [sys.executable, '-m', MODULES[node], '--ros-args', '--params-file', str(params_file)]
    return Proc(args, loopback_environment(domain))


def _dump(node: str, params_file: Path) -> tuple[str, dict]:
    domain = new_domain()
    proc = _start(node, domain, params_file)
    participant = DomainParticipant(domain)
    try:
        client = ParamClient(participant, f'/{node}')
        names = sorted(client.names())
        values = client.get(names)
        assert len(values) == len(names), 'get_parameters of every name answered nothing'
        assert all(v.type != 0 for v in values)  # no NOT_SET
        descriptors = client.describe(names)
        assert [d.name for d in descriptors] == names
        text = client.dump()
    finally:
        proc.stop()
    assert proc.proc.returncode == 0, proc.text
    return text, {d.name: d for d in descriptors}


@pytest.mark.parametrize(
    ('node', 'config'),
    [
        ('redundancy_controller', 'paper_dynamic.yaml'),
        ('simulated_plant', 'paper_kinematic.yaml'),
        ('obstacle_tracker', 'paper_kinematic.yaml'),
    ],
)
def test_dump_restarts_the_node_with_the_same_parameters(tmp_path, node, config):
    first, descriptors = _dump(node, CONFIG / config)
    params = yaml.safe_load(first)[node]['ros__parameters']
    assert params, first  # not `ros__parameters: {}`
    # the optional parameters are there with their sentinels, documented in the descriptor
    schema = SCHEMAS[node]
    optional = [s for s in schema.params if s.default is None]
    for spec in optional:
        assert 'unset' in descriptors[spec.name].additional_constraints, spec.name
    assert {'use_sim_time', 'start_type_description_service'} <= set(descriptors)
    dump_file = tmp_path / f'{node}.yaml'
    dump_file.write_text(first)
    second, _ = _dump(node, dump_file)
    assert second == first
