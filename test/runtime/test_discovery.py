"""Discovery settings: read as rcl reads them, turned into the XML rmw_cyclonedds_cpp generates.

The expected XML strings are transcribed from rmw_cyclonedds_cpp's ``check_create_domain()``
(``rmw_cyclonedds_cpp/src/rmw_node.cpp``, Jazzy; the same code is mirrored by
zenoh-plugin-ros2dds' ``create_cyclonedds_config``, which cites it): per range the flags
``add_localhost_as_static_peer`` / ``add_static_peers`` / ``disable_multicast``, then
``<General><AllowMulticast>false</AllowMulticast></General>`` if multicast is disabled,
``<ParticipantIndex>none</ParticipantIndex><Tag>ros_discovery_off_<pid></Tag>`` for OFF, else
``<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</...>``, the peers, and
a trailing comma before ``CYCLONEDDS_URI``. The environment rules are rcl's
(``rcl/src/rcl/discovery_options.c``, ``rcl/src/rcl/init.c``; ``rcl/test/rcl/
test_discovery_options.cpp``: an unexpected value means LOCALHOST).

The process tests run real node processes; every one of them stays on ``lo`` (``CYCLONEDDS_URI``
pins the interface; ``lo`` cannot multicast). SUBNET behaviour beyond that is only checked on
the generated configuration, never by sending traffic.
"""

from __future__ import annotations

import os
from pathlib import Path

from cyclonedds.domain import Domain
from dds_helpers import LO_ONLY, Proc, new_domain
import pytest

from collidability_ros.runtime.dds.discovery import (
    LOOPBACK_CONFIG,
    DiscoveryOptions,
    DiscoveryRange,
    discovery_options_from_env,
    domain_config,
    loopback_environment,
    rmw_cyclonedds_config,
)

R = DiscoveryRange
AUTO = (
    '<Discovery><ParticipantIndex>auto</ParticipantIndex>'
    '<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>'
)
NO_MULTICAST = '<General><AllowMulticast>false</AllowMulticast></General>'
END = '</Discovery></Domain></CycloneDDS>,'


@pytest.mark.parametrize(
    ('rng', 'peers', 'expected'),
    [
        # SUBNET: add_static_peers only; the fragment is generated even without peers
        (R.SUBNET, (), f'<CycloneDDS><Domain>{AUTO}{END}'),
        (
            R.SUBNET,
            ('192.168.0.7', 'robot.example'),
            f'<CycloneDDS><Domain>{AUTO}<Peers><Peer address="192.168.0.7"/>'
            f'<Peer address="robot.example"/></Peers>{END}',
        ),
        # LOCALHOST: all three flags; localhost comes first, then the static peers
        (
            R.LOCALHOST,
            (),
            f'<CycloneDDS><Domain>{NO_MULTICAST}{AUTO}<Peers><Peer address="localhost"/>'
            f'</Peers>{END}',
        ),
        (
            R.LOCALHOST,
            ('10.0.0.2',),
            f'<CycloneDDS><Domain>{NO_MULTICAST}{AUTO}<Peers><Peer address="localhost"/>'
            f'<Peer address="10.0.0.2"/></Peers>{END}',
        ),
        # OFF: multicast off, no peers, a tag nobody else has (pid 4242 here)
        (
            R.OFF,
            ('10.0.0.2',),
            f'<CycloneDDS><Domain>{NO_MULTICAST}<Discovery><ParticipantIndex>none'
            f'</ParticipantIndex><Tag>ros_discovery_off_4242</Tag>{END}',
        ),
        # SYSTEM_DEFAULT: nothing at all (static peers ignored)
        (R.SYSTEM_DEFAULT, ('10.0.0.2',), ''),
    ],
    ids=['subnet', 'subnet-peers', 'localhost', 'localhost-peers', 'off', 'system-default'],
)
def test_generated_config_is_rmw_cyclonedds(rng, peers, expected):
    assert rmw_cyclonedds_config(DiscoveryOptions(rng, peers), pid=4242) == expected


@pytest.mark.parametrize(
    ('env', 'expected'),
    [
        ({}, DiscoveryOptions(R.SUBNET, ())),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': ''}, DiscoveryOptions(R.SUBNET, ())),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}, DiscoveryOptions(R.LOCALHOST, ())),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'}, DiscoveryOptions(R.SYSTEM_DEFAULT)),
        # an unexpected value is LOCALHOST (rcl's test uses "0"); names are case sensitive
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': '0'}, DiscoveryOptions(R.LOCALHOST, ())),
        ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost'}, DiscoveryOptions(R.LOCALHOST, ())),
        # peers split at ';' (empty items dropped), not read at all with OFF
        (
            {'ROS_STATIC_PEERS': 'a.example;;192.168.0.1;'},
            DiscoveryOptions(R.SUBNET, ('a.example', '192.168.0.1')),
        ),  # noqa: E501
        (
            {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF', 'ROS_STATIC_PEERS': '127.0.0.1'},
            DiscoveryOptions(R.OFF, ()),
        ),
        # the deprecated ROS_LOCALHOST_ONLY=1 still wins and drops the static peers
        (
            {
                'ROS_LOCALHOST_ONLY': '1',
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                'ROS_STATIC_PEERS': '10.0.0.2',
            },
            DiscoveryOptions(R.LOCALHOST, ()),
        ),
        ({'ROS_LOCALHOST_ONLY': '0'}, DiscoveryOptions(R.SUBNET, ())),
    ],
)
def test_environment_is_read_as_rcl(env, expected):
    assert discovery_options_from_env(env) == expected


def test_cyclonedds_uri_follows_the_fragment_and_cyclone_accepts_every_config():
    uri = LO_ONLY  # keeps even the SUBNET case off the network, should anything start
    for rng in (R.SUBNET, R.LOCALHOST, R.OFF, R.SYSTEM_DEFAULT):
        options = DiscoveryOptions(rng, ('127.0.0.1',))
        config = domain_config(options, {'CYCLONEDDS_URI': uri}, pid=7)
        assert config == rmw_cyclonedds_config(options, pid=7) + uri
        # Cyclone parses the merged configuration (a domain without participants sends nothing)
        domain = Domain(new_domain(), config)
        del domain


def test_loopback_environment_is_localhost_on_lo():
    env = loopback_environment(123, {'ROS_LOCALHOST_ONLY': '1', 'PATH': '/bin'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '123' and env['PATH'] == '/bin'
    assert 'ROS_LOCALHOST_ONLY' not in env
    assert '<NetworkInterface address="127.0.0.1"/>' in env['CYCLONEDDS_URI']
    assert env['CYCLONEDDS_URI'] == LOOPBACK_CONFIG
    # a URI of the user's is kept
    assert loopback_environment(1, {'CYCLONEDDS_URI': 'file:///x.xml'})['CYCLONEDDS_URI'] == (
        'file:///x.xml'
    )


def test_the_suites_conftest_uses_the_loopback_config():
    conftest = Path(__file__).resolve().parents[1] / 'conftest.py'
    namespace: dict = {}
    text = conftest.read_text(encoding='utf-8')
    exec(text[text.index('LOOPBACK_CONFIG = (') : text.index('os.environ[')], namespace)  # noqa: S102
    assert namespace['LOOPBACK_CONFIG'] == LOOPBACK_CONFIG


# -- two node processes -----------------------------------------------------------------------


def _env(domain: int, **settings: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(('ROS_', 'CYCLONEDDS'))}
    return {**env, 'ROS_DOMAIN_ID': str(domain), 'CYCLONEDDS_URI': LO_ONLY, **settings}


@pytest.fixture
def pair():
    """``start(env) -> (talker, listener)``; all stopped at teardown."""
    started: list[Proc] = []

    def start(env: dict[str, str]) -> tuple[Proc, Proc]:
        # the talker is named after its domain: a stray talker of another suite on the same
        # domain (they run concurrently on this machine) is heard under another name
        talker = Proc.node('talker', env, '-r', f'__node:=talker_{env["ROS_DOMAIN_ID"]}')
        listener = Proc.node('listener', env, '-r', '__node:=listener')
        started.extend((talker, listener))
        for proc in (talker, listener):
            assert proc.wait_line('READY') is not None, proc.text
        return talker, listener

    yield start
    for proc in started:
        proc.stop()


def heard(listener: Proc, domain: int, timeout: float = 30.0) -> bool:
    """Whether ``listener`` hears the talker of ``domain`` within ``timeout`` [s]."""
    return listener.wait_line(f'HEARD /talker_{domain}', timeout) is not None


def test_two_processes_with_localhost_find_each_other(pair):
    # only the generated LOCALHOST fragment gives them a peer (LO_ONLY has none)
    domain = new_domain()
    _, listener = pair(_env(domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))
    assert heard(listener, domain), listener.text


def test_processes_with_discovery_off_do_not_find_each_other(pair):
    # a LOCALHOST pair started alongside shows how soon discovery happens on this machine
    control_domain, domain = new_domain(), new_domain()
    _, control = pair(_env(control_domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))
    _, listener = pair(_env(domain, ROS_AUTOMATIC_DISCOVERY_RANGE='OFF'))
    assert heard(control, control_domain), control.text
    # ... and the OFF pair, started at the same time, still has not met a few seconds later
    assert not heard(listener, domain, timeout=3.0), listener.text


def test_static_peer_reaches_a_peer_and_nothing_else_does(pair):
    # SUBNET with multicast impossible (lo), and without the localhost peer Cyclone adds by
    # itself when multicast is off (Peers/@AddLocalhost): the static peer is the only way to meet
    no_auto_localhost = (
        '<CycloneDDS><Domain><Discovery><Peers AddLocalhost="false"/></Discovery></Domain>'
        '</CycloneDDS>'
    )
    uri = f'{LO_ONLY},{no_auto_localhost}'
    domain, alone_domain = new_domain(), new_domain()
    _, listener = pair(
        _env(
            domain,
            ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
            ROS_STATIC_PEERS='127.0.0.1',
            CYCLONEDDS_URI=uri,
        )
    )
    _, alone = pair(_env(alone_domain, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', CYCLONEDDS_URI=uri))
    assert heard(listener, domain), listener.text
    assert not heard(alone, alone_domain, timeout=3.0), alone.text
