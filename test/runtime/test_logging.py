"""Tests of collidability_ros.runtime.dds.logging: rcutils console format and rclpy filters."""

from __future__ import annotations

import re

import pytest

from collidability_ros.runtime.dds import logging as rlog
from collidability_ros.runtime.dds.arguments import parse_ros_args
from collidability_ros.runtime.dds.logging import LoggingSeverity, get_logger

LINE = re.compile(r'^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[(\d+)\.(\d{9})\] \[([^\]]*)\]: (.*)$')


@pytest.fixture(autouse=True)
def _clean(monkeypatch):
    rlog.clear_config()
    for var in ('RCUTILS_CONSOLE_OUTPUT_FORMAT', 'RCUTILS_LOGGING_USE_STDOUT'):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv('RCUTILS_COLORIZED_OUTPUT', '0')
    yield
    rlog.clear_config()


def _lines(capsys) -> list[str]:
    return capsys.readouterr().err.splitlines()


def test_default_format_on_stderr(capsys):
    assert get_logger('robot.controller').info('started at 100 Hz')
    (line,) = _lines(capsys)
    m = LINE.match(line)
    assert m, line
    assert m.group(1) == 'INFO' and m.group(4) == 'robot.controller'
    assert m.group(5) == 'started at 100 Hz'


def test_every_severity_label(capsys):
    log = get_logger('n')
    log.set_level(LoggingSeverity.DEBUG)
    log.debug('d')
    log.info('i')
    log.warn('w1')
    log.warning('w2')
    log.error('e')
    log.fatal('f')
    labels = [LINE.match(line).group(1) for line in _lines(capsys)]
    assert labels == ['DEBUG', 'INFO', 'WARN', 'WARN', 'ERROR', 'FATAL']


def test_format_env_var_and_stdout(monkeypatch, capsys):
    monkeypatch.setenv('RCUTILS_CONSOLE_OUTPUT_FORMAT', '{severity}|{name}|{message}|{unknown}')
    monkeypatch.setenv('RCUTILS_LOGGING_USE_STDOUT', '1')
    get_logger('n').error('boom')
    out = capsys.readouterr()
    assert out.out == 'ERROR|n|boom|{unknown}\n' and out.err == ''


def test_time_token_is_epoch_seconds_with_nanoseconds():
    line = rlog.format_message(LoggingSeverity.INFO, 'n', 'm', time_ns=1_700_000_000_000_000_123)
    assert line == '[INFO] [1700000000.000000123] [n]: m'


def test_colour_when_forced(monkeypatch, capsys):
    monkeypatch.setenv('RCUTILS_COLORIZED_OUTPUT', '1')
    get_logger('n').warning('careful')
    err = capsys.readouterr().err
    assert err.startswith('\033[33m[WARN]') and err.endswith('\033[0m\n')


def test_levels_default_hierarchy_and_children(capsys):
    parent = get_logger('robot')
    child = parent.get_child('arm')
    assert child.name == 'robot.arm'
    assert not child.debug('hidden')  # default INFO
    parent.set_level(LoggingSeverity.DEBUG)
    assert child.get_effective_level() == LoggingSeverity.DEBUG
    assert child.debug('shown')
    child.set_level(LoggingSeverity.ERROR)
    assert not child.warning('hidden') and parent.warning('shown')
    child.set_level(LoggingSeverity.UNSET)
    assert child.get_effective_level() == LoggingSeverity.DEBUG
    assert [LINE.match(x).group(5) for x in _lines(capsys)] == ['shown', 'shown']


def test_levels_from_command_line(capsys):
    args = parse_ros_args(['p', '--ros-args', '--log-level', 'warn', '--log-level', 'a:=debug'])
    rlog.initialize(args.log_level, args.logger_levels)
    assert get_logger('b').get_effective_level() == LoggingSeverity.WARN
    assert get_logger('a.sub').get_effective_level() == LoggingSeverity.DEBUG
    assert not get_logger('b').info('x')


def test_once_skip_first_and_throttle_are_per_call_site(capsys):
    log = get_logger('n')
    for _ in range(3):
        log.info('once', once=True)
    for _ in range(3):
        log.info('skip', skip_first=True)

    class FakeClock:
        t = 0

        def now(self):
            return type('T', (), {'nanoseconds': self.t})()

    clock = FakeClock()
    printed = []
    for t_ns in (0, 400_000_000, 999_999_999, 1_000_000_000, 1_500_000_000, 2_100_000_000):
        clock.t = t_ns
        printed.append(log.info('thr', throttle_duration_sec=1.0, throttle_time_source_type=clock))
    assert printed == [True, False, False, True, False, True]
    messages = [LINE.match(x).group(5) for x in _lines(capsys)]
    assert messages == ['once', 'skip', 'skip', 'thr', 'thr', 'thr']


def test_filter_misuse_raises():
    log = get_logger('n')
    with pytest.raises(TypeError, match='not one of the recognized'):
        log.info('x', bogus=1)
    with pytest.raises(ValueError, match='severity cannot be changed'):
        for severity in (LoggingSeverity.INFO, LoggingSeverity.WARN):
            log.log('x', severity)
    with pytest.raises(ValueError):
        get_logger('')
    with pytest.raises(ValueError):
        log.get_child('')


@pytest.mark.parametrize(
    ('text', 'level'),
    [('debug', 10), ('INFO', 20), ('Warn', 30), ('warning', 30), ('error', 40), ('FATAL', 50),
     ('unset', 0)],
)  # fmt: skip
def test_severity_from_string(text, level):
    assert rlog.severity_from_string(text) == level


def test_invalid_severity_string():
    with pytest.raises(ValueError, match='allowed'):
        rlog.severity_from_string('verbose')


def test_rosout_sink_gets_the_nodes_records_and_its_childrens(capsys):
    """As rcl's rosout output handler: the node's logger and its subloggers, above the level."""
    got = []

    def sink(stamp_ns, level, name, msg, file, function, line):
        got.append((level, name, msg, function))

    rlog.add_rosout_sink('node', sink)
    try:
        get_logger('node').info('one')
        get_logger('node').get_child('child').warning('two')
        get_logger('node').debug('hidden')  # below INFO: neither printed nor sent
        get_logger('other').error('elsewhere')
        get_logger('nodeling').error('not a child')
    finally:
        rlog.remove_rosout_sink('node', sink)
    get_logger('node').info('after removal')
    fn = 'test_rosout_sink_gets_the_nodes_records_and_its_childrens'
    assert got == [(20, 'node', 'one', fn), (30, 'node.child', 'two', fn)]


def test_a_failing_rosout_sink_does_not_break_logging(capsys):
    def sink(*args):
        get_logger('node').info('logged from the sink')  # not sent again (no recursion)
        raise RuntimeError('publisher gone')

    rlog.add_rosout_sink('node', sink)
    try:
        assert get_logger('node').info('still printed')
    finally:
        rlog.remove_rosout_sink('node', sink)
    assert [line.endswith('still printed') for line in _lines(capsys)][0]
