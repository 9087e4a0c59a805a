"""rclpy-compatible loggers printing in the ROS 2 console format (pure Python, no DDS).

Mirrors ``rclpy.logging`` / ``rclpy.impl.rcutils_logger.RcutilsLogger``: hierarchical dotted
logger names whose effective level is the nearest set level up the hierarchy (then the default,
INFO), the ``debug``/``info``/``warn``/``warning``/``error``/``fatal`` methods with the
``once=``, ``skip_first=`` and ``throttle_duration_sec=`` filters (per call site, as rclpy), and
the output of rcutils' console handler:

* format from ``RCUTILS_CONSOLE_OUTPUT_FORMAT`` (default ``[{severity}] [{time}] [{name}]:
  {message}``) with the tokens ``{severity} {name} {message} {function_name} {file_name}
  {line_number} {time} {time_as_nanoseconds} {date_time_with_ms}``; ``{time}`` is epoch
  seconds with 9 decimals;
* to stderr, or stdout when ``RCUTILS_LOGGING_USE_STDOUT=1``;
* coloured when ``RCUTILS_COLORIZED_OUTPUT=1``, or unset and the stream is a terminal.

Levels come from ``--log-level`` through :func:`initialize` (the node runtime calls it with
:attr:`RosArgs.log_level` and :attr:`RosArgs.logger_levels`).

``/rosout`` (as ``rcl/src/rcl/logging_rosout.c``): a node registers a sink for its logger name
(:func:`add_rosout_sink`); every record that passes the level and is logged under that name or
a child of it (``name.child``, rcl's subloggers) is handed to the sink with rcl's fields
(system time stamp, severity, logger name, message, file, function, line), which publishes an
``rcl_interfaces/msg/Log``. A sink that fails is skipped; a record logged while a sink runs
(on the same thread) is not sent again.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import datetime
from enum import IntEnum
import inspect
import os
import sys
import threading
import time
from typing import Any, NamedTuple

__all__ = [
    'LoggingSeverity',
    'RcutilsLogger',
    'get_logger',
    'initialize',
    'set_logger_level',
    'get_logger_effective_level',
    'get_logging_severity_from_string',
    'severity_from_string',
    'clear_config',
    'format_message',
    'DEFAULT_OUTPUT_FORMAT',
    'RosoutSink',
    'add_rosout_sink',
    'remove_rosout_sink',
]

DEFAULT_OUTPUT_FORMAT = '[{severity}] [{time}] [{name}]: {message}'


class LoggingSeverity(IntEnum):
    """Logging severity levels (values of rcutils' ``RCUTILS_LOG_SEVERITY``)."""

    UNSET = 0
    DEBUG = 10
    INFO = 20
    WARN = 30
    ERROR = 40
    FATAL = 50


_DEFAULT_LEVEL = LoggingSeverity.INFO
_COLORS = {
    LoggingSeverity.DEBUG: '\033[32m',
    LoggingSeverity.INFO: '\033[0m',
    LoggingSeverity.WARN: '\033[33m',
    LoggingSeverity.ERROR: '\033[31m',
    LoggingSeverity.FATAL: '\033[31m',
}
_RESET = '\033[0m'

_lock = threading.RLock()
_levels: dict[str, LoggingSeverity] = {}
_default_level: LoggingSeverity = _DEFAULT_LEVEL

#: ``sink(stamp_ns, severity, name, message, file, function, line)``.
RosoutSink = Callable[[int, int, str, str, str, str, int], None]
_sinks: dict[str, list[RosoutSink]] = {}
_in_sink = threading.local()


def add_rosout_sink(logger_name: str, sink: RosoutSink) -> None:
    """Send the records of ``logger_name`` and its children to ``sink`` (a node's /rosout)."""
    with _lock:
        _sinks.setdefault(logger_name, []).append(sink)


def remove_rosout_sink(logger_name: str, sink: RosoutSink) -> None:
    """Stop sending to ``sink`` (no error if it was not added)."""
    with _lock:
        sinks = _sinks.get(logger_name, [])
        if sink in sinks:
            sinks.remove(sink)
        if not sinks:
            _sinks.pop(logger_name, None)


def _sinks_of(name: str) -> list[RosoutSink]:
    """Sinks of the logger ``name``: its own, else its nearest registered ancestor's."""
    with _lock:
        while True:
            if name in _sinks:
                return list(_sinks[name])
            if '.' not in name:
                return []
            name = name.rsplit('.', 1)[0]


def _to_rosout(severity: LoggingSeverity, name: str, message: str, caller: CallerId) -> None:
    if getattr(_in_sink, 'active', False) or not _sinks:
        return
    sinks = _sinks_of(name)
    if not sinks:
        return
    stamp_ns = time.time_ns()  # rcutils_system_time_now, as rcl's output handler
    _in_sink.active = True
    try:
        for sink in sinks:
            try:
                sink(
                    stamp_ns,
                    int(severity),
                    name,
                    message,
                    caller.file_path,
                    caller.function_name,
                    caller.line_number,
                )
            except Exception:  # noqa: BLE001 - a failed /rosout publish never breaks logging
                continue
    finally:
        _in_sink.active = False


def severity_from_string(text: str) -> LoggingSeverity:
    """Severity from its name, case-insensitive (``warning`` is accepted for WARN).

    Raises:
        ValueError: not one of unset, debug, info, warn, warning, error, fatal.
    """
    key = text.strip().upper()
    if key == 'WARNING':
        key = 'WARN'
    try:
        return LoggingSeverity[key]
    except KeyError:
        raise ValueError(
            f'invalid log level {text!r}; allowed: unset, debug, info, warn, error, fatal'
        ) from None


def get_logging_severity_from_string(log_severity: str) -> LoggingSeverity:
    """Rclpy name of :func:`severity_from_string`."""
    return severity_from_string(log_severity)


def initialize(
    default_level: LoggingSeverity | int | None = None,
    logger_levels: Iterable[tuple[str, LoggingSeverity | int]] = (),
) -> None:
    """Apply ``--log-level`` settings: the default level and per-logger levels."""
    global _default_level
    with _lock:
        if default_level is not None and LoggingSeverity(default_level) != 0:
            _default_level = LoggingSeverity(default_level)
        for name, level in logger_levels:
            _levels[name] = LoggingSeverity(level)


def clear_config() -> None:
    """Forget all levels (default back to INFO), as ``rclpy.logging.clear_config``."""
    global _default_level
    with _lock:
        _levels.clear()
        _default_level = _DEFAULT_LEVEL


def set_logger_level(name: str, level: LoggingSeverity | int) -> None:
    """Set a logger's level; ``UNSET`` makes it inherit again. ``''`` sets the default."""
    global _default_level
    level = LoggingSeverity(level)
    with _lock:
        if not name:
            _default_level = _DEFAULT_LEVEL if level == LoggingSeverity.UNSET else level
        elif level == LoggingSeverity.UNSET:
            _levels.pop(name, None)
        else:
            _levels[name] = level


def get_logger_effective_level(name: str) -> LoggingSeverity:
    """Level of the logger or of its nearest dotted ancestor that has one, else the default."""
    with _lock:
        while name:
            if name in _levels:
                return _levels[name]
            name = name.rpartition('.')[0]
        return _default_level


def format_message(
    severity: LoggingSeverity,
    name: str,
    message: str,
    *,
    function_name: str = '',
    file_name: str = '',
    line_number: int = 0,
    time_ns: int | None = None,
    output_format: str | None = None,
) -> str:
    """One console line (without newline) in rcutils' format (env var or default)."""
    fmt = output_format
    if fmt is None:
        fmt = os.environ.get('RCUTILS_CONSOLE_OUTPUT_FORMAT') or DEFAULT_OUTPUT_FORMAT
    ns = time.time_ns() if time_ns is None else time_ns
    tokens = {
        'severity': severity.name,
        'name': name,
        'message': message,
        'function_name': function_name,
        'file_name': file_name,
        'line_number': str(line_number),
        'time': f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}',
        'time_as_nanoseconds': str(ns),
    }
    out: list[str] = []
    i = 0
    while i < len(fmt):
        start = fmt.find('{', i)
        if start < 0:
            out.append(fmt[i:])
            break
        end = fmt.find('}', start)
        if end < 0:
            out.append(fmt[i:])
            break
        out.append(fmt[i:start])
        token = fmt[start + 1 : end]
        if token == 'date_time_with_ms':
            dt = datetime.datetime.fromtimestamp(ns / 1e9)
            out.append(dt.strftime('%Y-%m-%d %H:%M:%S.') + f'{(ns // 1_000_000) % 1000:03d}')
        elif token in tokens:
            out.append(tokens[token])
        else:
            out.append(fmt[start : end + 1])
        i = end + 1
    return ''.join(out)


def _emit(severity: LoggingSeverity, name: str, message: str, caller: CallerId) -> None:
    line = format_message(
        severity,
        name,
        message,
        function_name=caller.function_name,
        file_name=caller.file_path,
        line_number=caller.line_number,
    )
    stream = sys.stdout if os.environ.get('RCUTILS_LOGGING_USE_STDOUT') == '1' else sys.stderr
    colorize = os.environ.get('RCUTILS_COLORIZED_OUTPUT')
    if colorize == '1' or (colorize is None and _isatty(stream)):
        line = f'{_COLORS[severity]}{line}{_RESET}'
    with _lock:
        stream.write(line + '\n')
        stream.flush()
    _to_rosout(severity, name, message, caller)


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class CallerId(NamedTuple):
    """A logging call site (filters keep their state per call site, as rclpy)."""

    function_name: str
    file_path: str
    line_number: int
    last_index: int


_THIS_FILE = os.path.abspath(__file__)


def _caller() -> CallerId:
    frame = inspect.currentframe()
    while frame is not None and os.path.abspath(frame.f_code.co_filename) == _THIS_FILE:
        frame = frame.f_back
    if frame is None:
        return CallerId('', '', 0, 0)
    return CallerId(
        frame.f_code.co_name,
        os.path.abspath(frame.f_code.co_filename),
        frame.f_lineno,
        frame.f_lasti,
    )


_FILTER_PARAMS = ('throttle_duration_sec', 'throttle_time_source_type', 'skip_first', 'once')


def _now_ns(clock: Any) -> int:
    if clock is None:
        return time.monotonic_ns()
    return int(clock.now().nanoseconds)


class RcutilsLogger:
    """A named logger with rclpy's API (``rclpy.impl.rcutils_logger.RcutilsLogger``)."""

    def __init__(self, name: str = ''):
        self.name = name
        self.contexts: dict[CallerId, dict[str, Any]] = {}

    def get_child(self, name: str) -> RcutilsLogger:
        """Child logger ``<self.name>.<name>``."""
        if not name:
            raise ValueError('Child logger name must not be empty.')
        return RcutilsLogger(f'{self.name}.{name}' if self.name else name)

    def set_level(self, level: LoggingSeverity | int) -> None:
        """Set this logger's level (``UNSET`` inherits from the parent again)."""
        set_logger_level(self.name, level)

    def get_effective_level(self) -> LoggingSeverity:
        """Effective level of this logger."""
        return get_logger_effective_level(self.name)

    def is_enabled_for(self, severity: LoggingSeverity | int) -> bool:
        """True if a message of this severity would be printed."""
        return LoggingSeverity(severity) >= self.get_effective_level()

    def log(self, message: Any, severity: LoggingSeverity | int, **kwargs: Any) -> bool:
        """Log a message; returns False if the level or a filter suppressed it.

        Args:
            message: Text (``str()`` is applied).
            severity: Message severity.
            **kwargs: The filters and the logger name below.

        Keyword Args:
            name: Logger name to print instead of this logger's.
            once: Log only the first call from this call site.
            skip_first: Skip the first call from this call site.
            throttle_duration_sec: Log at most once per this period [s] per call site.
            throttle_time_source_type: Clock (``.now().nanoseconds``) for the throttle; default
                a steady clock.

        Raises:
            TypeError: an unknown keyword.
            ValueError: severity, name or filters changed between calls from one call site.
        """
        severity = LoggingSeverity(severity)
        if not self.is_enabled_for(severity):
            return False
        name = kwargs.pop('name', self.name)
        for key in kwargs:
            if key not in _FILTER_PARAMS:
                raise TypeError(
                    f'parameter "{key}" is not one of the recognized logging options '
                    f'"{list(_FILTER_PARAMS)}"'
                )
        if kwargs.get('throttle_time_source_type') is not None and not kwargs.get(
            'throttle_duration_sec'
        ):
            raise TypeError('required parameter "throttle_duration_sec" not specified')
        params = {
            'throttle_duration_sec': kwargs.get('throttle_duration_sec'),
            'throttle_time_source_type': kwargs.get('throttle_time_source_type'),
            'skip_first': bool(kwargs.get('skip_first')),
            'once': bool(kwargs.get('once')),
        }
        caller = _caller()
        context = self.contexts.get(caller)
        if context is None:
            context = {'name': name, 'severity': severity, 'params': params}
            context.update(throttle_last_logged=None, skipped=False, logged_once=False)
            self.contexts[caller] = context
        else:
            if severity != context['severity']:
                raise ValueError('Logger severity cannot be changed between calls.')
            if name != context['name']:
                raise ValueError('Logger name cannot be changed between calls.')
            if params != context['params']:
                raise ValueError('Logging filter parameters cannot be changed between calls.')
        if not self._should_log(context):
            return False
        _emit(severity, name, str(message), caller)
        return True

    @staticmethod
    def _should_log(context: dict[str, Any]) -> bool:
        """Apply throttle, skip_first, once in rclpy's order (state updates even if skipped)."""
        params = context['params']
        if params['throttle_duration_sec']:
            now = _now_ns(params['throttle_time_source_type'])
            last = context['throttle_last_logged']
            period = params['throttle_duration_sec'] * 1e9
            if last is not None and now < last + period:
                return False
            context['throttle_last_logged'] = now
        if params['skip_first'] and not context['skipped']:
            context['skipped'] = True
            return False
        if params['once']:
            if context['logged_once']:
                return False
            context['logged_once'] = True
        return True

    def debug(self, message: Any, **kwargs: Any) -> bool:
        """Log with DEBUG severity."""
        return self.log(message, LoggingSeverity.DEBUG, **kwargs)

    def info(self, message: Any, **kwargs: Any) -> bool:
        """Log with INFO severity."""
        return self.log(message, LoggingSeverity.INFO, **kwargs)

    def warning(self, message: Any, **kwargs: Any) -> bool:
        """Log with WARN severity."""
        return self.log(message, LoggingSeverity.WARN, **kwargs)

    def warn(self, message: Any, **kwargs: Any) -> bool:
        """Log with WARN severity (rclpy's deprecated alias of :meth:`warning`)."""
        return self.log(message, LoggingSeverity.WARN, **kwargs)

    def error(self, message: Any, **kwargs: Any) -> bool:
        """Log with ERROR severity."""
        return self.log(message, LoggingSeverity.ERROR, **kwargs)

    def fatal(self, message: Any, **kwargs: Any) -> bool:
        """Log with FATAL severity."""
        return self.log(message, LoggingSeverity.FATAL, **kwargs)


def get_logger(name: str) -> RcutilsLogger:
    """Logger of that name (``rclpy.logging.get_logger``).

    Raises:
        ValueError: empty name.
    """
    if not name:
        raise ValueError('Logger name must not be empty.')
    return RcutilsLogger(name)
