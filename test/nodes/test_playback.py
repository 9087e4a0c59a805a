"""Replay's playback helpers without DDS: which channels are played, with which QoS profile."""

from types import SimpleNamespace

import pytest

from collidability_ros.core.exceptions import CollidabilityError
from collidability_ros.nodes.playback import played_channels, qos_profile
from collidability_ros.recording.qos import QosProfile
from collidability_ros.runtime import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

TOPICS = ('/clock', '/joint_states', '/ns/obstacles')


def info():
    channels = tuple(SimpleNamespace(topic=t) for t in TOPICS)
    return SimpleNamespace(channels=channels, topics={c.topic: c for c in channels})


def topics_of(channels):
    return [c.topic for c in channels]


def test_all_channels_but_the_recorded_clock_when_the_clock_is_published_from_log_times():
    assert topics_of(played_channels(info(), None, clock=True, path='a.mcap')) == list(TOPICS[1:])
    assert topics_of(played_channels(info(), [], clock=False, path='a.mcap')) == list(TOPICS)


def test_requested_topics_are_taken_from_the_root_and_kept_in_channel_order():
    chosen = played_channels(info(), ['ns/obstacles', '/joint_states'], True, 'a.mcap')
    assert topics_of(chosen) == ['/joint_states', '/ns/obstacles']
    assert topics_of(played_channels(info(), ['clock'], clock=False, path='a.mcap')) == ['/clock']
    assert played_channels(info(), ['clock'], clock=True, path='a.mcap') == []


def test_an_unknown_topic_names_the_file_and_the_recorded_topics():
    with pytest.raises(CollidabilityError) as err:
        played_channels(info(), ['/tf', 'joint_states', 'odom'], True, 'a.mcap')
    assert str(err.value) == (
        'a.mcap: no topic /odom, /tf in the recording '
        '(it has /clock, /joint_states, /ns/obstacles)'
    )


def test_the_first_offered_profile_sets_the_publishers_policies():
    offered = QosProfile('keep_all', 0, 'best_effort', 'transient_local')
    profile = qos_profile((offered, QosProfile()))
    assert profile.history == HistoryPolicy.KEEP_ALL
    assert profile.depth == 1  # at least one
    assert profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_without_a_recorded_profile_the_defaults_are_reliable_volatile_keep_last_10():
    profile = qos_profile(())
    assert profile.history == HistoryPolicy.KEEP_LAST and profile.depth == 10
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.VOLATILE
