"""Discovery settings as ROS 2 Jazzy applies them to Cyclone DDS (pure: no DDS calls).

Two steps, each following the upstream code line by line:

1. :func:`discovery_options_from_env` reads ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and
   ``ROS_STATIC_PEERS`` as rcl does (``rcl/src/rcl/discovery_options.c``,
   ``rcl_get_automatic_discovery_range`` and ``rcl_get_discovery_static_peers``; their use in
   ``rcl/src/rcl/init.c``, ``rcl_init``): unset or empty range is SUBNET; ``OFF``,
   ``LOCALHOST``, ``SUBNET``, ``SYSTEM_DEFAULT`` are taken as such; any other value warns and is
   LOCALHOST ("assuming localhost only"). Static peers are split at ``;`` (empty items dropped,
   as ``rcutils_split``) and are not read at all with OFF. The deprecated
   ``ROS_LOCALHOST_ONLY=1`` still wins (LOCALHOST, no static peers), as in Jazzy's ``rcl_init``.
2. :func:`rmw_cyclonedds_config` builds the XML fragment that rmw_cyclonedds_cpp's
   ``check_create_domain()`` (``rmw_cyclonedds_cpp/src/rmw_node.cpp``, Jazzy) prepends to
   ``CYCLONEDDS_URI`` before ``dds_create_domain``:

   ==============  ==============  ==================  ================
   range           AllowMulticast  peers               ParticipantIndex
   ==============  ==============  ==================  ================
   SUBNET          (default)       ROS_STATIC_PEERS    auto, max 32
   LOCALHOST       false           localhost + static  auto, max 32
   OFF             false           none                none + Tag (*)
   SYSTEM_DEFAULT  (nothing is generated; static peers ignored with a warning)
   ==============  ==============  ==================  ================

   SUBNET keeps Cyclone's multicast on its default interface. (*)
   ``<Tag>ros_discovery_off_<pid>``: no other process has the same tag, so nothing is
   discovered.

   :func:`domain_config` appends ``CYCLONEDDS_URI`` after a comma: Cyclone reads the fragments
   in order and later settings override earlier ones, so ``CYCLONEDDS_URI`` still overrides
   everything, exactly as with rmw_cyclonedds.

Note on LOCALHOST (as upstream): it disables multicast and adds ``localhost`` as a peer, but
Cyclone still selects the machine's best interface (e.g. ``eth0``), advertises that address and
also sends to it (its own address); the traffic stays on the host, not on ``lo``. Processes that
must use the loopback interface only (our tests and demos) add :data:`LOOPBACK_CONFIG` through
``CYCLONEDDS_URI`` (see :func:`loopback_environment`), which a stock ``ros2`` CLI honours the
same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
import logging
import os

__all__ = [
    'DiscoveryRange',
    'DiscoveryOptions',
    'discovery_options_from_env',
    'rmw_cyclonedds_config',
    'domain_config',
    'LOOPBACK_CONFIG',
    'loopback_environment',
    'MAX_AUTO_PARTICIPANT_INDEX',
]

_log = logging.getLogger('collidability_ros.runtime.dds.discovery')

#: rmw_cyclonedds_cpp's ``<MaxAutoParticipantIndex>`` ("picked arbitrarily" upstream).
MAX_AUTO_PARTICIPANT_INDEX = 32

#: ``CYCLONEDDS_URI`` that keeps a process on the loopback interface: the ``lo`` address plus
#: what the LOCALHOST fragment holds (no multicast, auto participant index, peer localhost), so
#: that plain Cyclone DDS programs (which do not read the ROS variables) take part too. It
#: merges with the generated fragment, as ``CYCLONEDDS_URI`` does for rmw_cyclonedds.
LOOPBACK_CONFIG = (
    '<CycloneDDS><Domain><General><Interfaces><NetworkInterface address="127.0.0.1"/>'
    '</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>'
    '<ParticipantIndex>auto</ParticipantIndex>'
    f'<MaxAutoParticipantIndex>{MAX_AUTO_PARTICIPANT_INDEX}</MaxAutoParticipantIndex>'
    '<Peers><Peer address="localhost"/></Peers></Discovery></Domain></CycloneDDS>'
)

# rmw/discovery_options.h: RMW_DISCOVERY_OPTIONS_STATIC_PEERS_MAX_LENGTH (with the NUL byte).
_STATIC_PEER_MAX_LENGTH = 256


class DiscoveryRange(IntEnum):
    """``rmw_automatic_discovery_range_t`` (values as ``rmw/discovery_options.h``)."""

    NOT_SET = 0
    OFF = 1
    LOCALHOST = 2
    SUBNET = 3
    SYSTEM_DEFAULT = 4


@dataclass(frozen=True)
class DiscoveryOptions:
    """``rmw_discovery_options_t``: the automatic discovery range and the static peers."""

    automatic_discovery_range: DiscoveryRange = DiscoveryRange.SUBNET
    static_peers: tuple[str, ...] = ()


def _range_from_text(raw: str) -> DiscoveryRange:
    """``rcl_get_automatic_discovery_range`` on the variable's text."""
    if raw == '':
        return DiscoveryRange.SUBNET  # RCL_DEFAULT_DISCOVERY_RANGE unset at build: SUBNET
    if raw in ('OFF', 'LOCALHOST', 'SUBNET', 'SYSTEM_DEFAULT'):
        return DiscoveryRange[raw]
    _log.warning(
        "Invalid value '%s' specified for 'ROS_AUTOMATIC_DISCOVERY_RANGE', assuming localhost "
        'only',
        raw,
    )
    return DiscoveryRange.LOCALHOST


def _static_peers_from_text(raw: str) -> tuple[str, ...]:
    """``rcl_get_discovery_static_peers``: split at ';', skip empty and too long entries."""
    peers = []
    for item in raw.split(';'):
        if not item:
            continue
        if len(item) > _STATIC_PEER_MAX_LENGTH - 1:
            _log.warning(
                "Static peer %s specified to 'ROS_STATIC_PEERS' is too long (maximum of %d); "
                'skipping',
                item,
                _STATIC_PEER_MAX_LENGTH - 1,
            )
            continue
        peers.append(item)
    return tuple(peers)


def discovery_options_from_env(environ: Mapping[str, str] | None = None) -> DiscoveryOptions:
    """The discovery options rcl derives from the environment (see the module docstring)."""
    env = os.environ if environ is None else environ
    if env.get('ROS_LOCALHOST_ONLY', '') == '1':
        # rcl_init: "'localhost_only' is enabled, 'automatic_discovery_range' and
        # 'static_peers' will be ignored."
        return DiscoveryOptions(DiscoveryRange.LOCALHOST, ())
    rng = _range_from_text(env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', ''))
    peers: tuple[str, ...] = ()
    if rng != DiscoveryRange.OFF:  # rcl_init: "If off is set, it makes sense to not get any"
        peers = _static_peers_from_text(env.get('ROS_STATIC_PEERS', ''))
    return DiscoveryOptions(rng, peers)


def rmw_cyclonedds_config(options: DiscoveryOptions, pid: int | None = None) -> str:
    """The fragment ``check_create_domain()`` generates, trailing comma included ('' if none).

    ``pid`` names the OFF tag (default: this process).
    """
    rng = options.automatic_discovery_range
    if rng == DiscoveryRange.NOT_SET:
        raise ValueError('automatic discovery range must be set')
    add_localhost = rng == DiscoveryRange.LOCALHOST
    add_static_peers = rng in (DiscoveryRange.SUBNET, DiscoveryRange.LOCALHOST)
    disable_multicast = rng in (DiscoveryRange.LOCALHOST, DiscoveryRange.OFF)
    if options.static_peers and rng == DiscoveryRange.SYSTEM_DEFAULT:
        _log.warning(
            'check_create_domain: %d static peers were specified, but discovery is set to use '
            'the RMW implementation default, so these static peers will be ignored.',
            len(options.static_peers),
        )
    if options.static_peers and rng == DiscoveryRange.OFF:
        _log.warning(
            'check_create_domain: %d static peers were specified, but discovery is turned off, '
            'so these static peers will be ignored.',
            len(options.static_peers),
        )
    if not (add_localhost or add_static_peers or disable_multicast):
        return ''
    config = '<CycloneDDS><Domain>'
    if disable_multicast:
        config += '<General><AllowMulticast>false</AllowMulticast></General>'
    if disable_multicast and not add_localhost and not add_static_peers:
        tag = os.getpid() if pid is None else int(pid)
        config += '<Discovery><ParticipantIndex>none</ParticipantIndex>'
        config += f'<Tag>ros_discovery_off_{tag}</Tag>'
    else:
        config += '<Discovery><ParticipantIndex>auto</ParticipantIndex>'
        limit = MAX_AUTO_PARTICIPANT_INDEX
        config += f'<MaxAutoParticipantIndex>{limit}</MaxAutoParticipantIndex>'
    if (add_static_peers and options.static_peers) or add_localhost:
        config += '<Peers>'
        if add_localhost:
            config += '<Peer address="localhost"/>'
        for peer in options.static_peers if add_static_peers else ():
            config += f'<Peer address="{peer}"/>'
        config += '</Peers>'
    return config + '</Discovery></Domain></CycloneDDS>,'


def domain_config(
    options: DiscoveryOptions | None = None,
    environ: Mapping[str, str] | None = None,
    pid: int | None = None,
) -> str:
    """The configuration string rmw_cyclonedds passes to ``dds_create_domain``.

    The generated fragment followed by ``CYCLONEDDS_URI`` (empty if unset), as upstream.
    """
    env = os.environ if environ is None else environ
    if options is None:
        options = discovery_options_from_env(env)
    return rmw_cyclonedds_config(options, pid) + env.get('CYCLONEDDS_URI', '')


def loopback_environment(
    domain_id: int | None = None, environ: Mapping[str, str] | None = None
) -> dict[str, str]:
    """A copy of the environment for processes that must stay on this machine's loopback.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (the ROS 2 way of staying on this host), and,
    unless ``CYCLONEDDS_URI`` is already set, :data:`LOOPBACK_CONFIG` so that Cyclone also uses
    the ``lo`` interface rather than the machine's network address. ``domain_id``
    sets ``ROS_DOMAIN_ID``.
    """
    env = dict(os.environ if environ is None else environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    if not env.get('CYCLONEDDS_URI'):
        env['CYCLONEDDS_URI'] = LOOPBACK_CONFIG
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    return env
