"""ROS 2 service servers over Cyclone DDS with rmw_cyclonedds_cpp's wire conventions.

A service ``/arm/ctl/get_parameters`` of type ``rcl_interfaces/srv/GetParameters`` is
(``rmw_cyclonedds_cpp/src/rmw_node.cpp``, ``rmw_init_cs``; ``namespace_prefix.hpp``):

* a DDS reader on ``rq/arm/ctl/get_parametersRequest`` (type
  ``rcl_interfaces::srv::dds_::GetParameters_Request_``) and a DDS writer on
  ``rr/arm/ctl/get_parametersReply`` (``..._Response_``), with the service QoS (by default
  ``rmw_qos_profile_services_default``: reliable, volatile, keep last 10); both carry
  ``serviceid=<id>;`` in their user data, which ``rmw_service_server_is_available`` of a
  Cyclone client pairs (``check_for_service_reader_writer``);
* each request and reply sample is the request header ``cdds_request_header_t``
  (``serdata.hpp``: ``uint64_t guid``, ``int64_t seq``, serialized as CDR fields) followed by
  the request/response fields. ``guid`` is the client's request-writer instance handle and
  ``seq`` its request counter (``rmw_send_request``); the reply repeats both
  (``rmw_send_response``), and a client keeps only replies whose ``guid`` is its own. The header
  is 16 bytes, so the fields keep the alignment they have in a plain message.

Before replying, the server waits (at most 100 ms, as upstream ``rmw_send_response``) until its
reply writer has matched a reader of the requesting participant: a fresh client (``ros2 param
get`` makes one per call) may send its request before that match exists, and a reply written
earlier would be lost (``check_for_response_reader``, ``client_present_t``).
"""

from __future__ import annotations

from collections.abc import Callable
import itertools
import os
import struct
import threading
import time
from typing import Any

from cyclonedds._clayer import ddspy_take, ddspy_write
from cyclonedds.core import (
    DDSException,
    InstanceState,
    Listener,
    ReadCondition,
    SampleState,
    ViewState,
)
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from collidability_ros.core.exceptions import InputError
from collidability_ros.runtime.dds import interfaces
from collidability_ros.runtime.dds.qos import QoSProfile, qos_profile_services_default, to_dds_qos

__all__ = [
    'Service',
    'request_topic_name',
    'reply_topic_name',
    'encode_request',
    'decode_request',
    'encode_reply',
    'decode_reply',
    'REQUEST_HEADER',
    'CLIENT_WAIT_S',
]

_ANY = SampleState.Any | ViewState.Any | InstanceState.Any
_TAKE_MAX = 64
#: ``cdds_request_header_t``: guid (uint64), seq (int64), little endian after ``00 01 00 00``.
REQUEST_HEADER = struct.Struct('<Qq')
_REQUEST_HEADER_BE = struct.Struct('>Qq')
#: How long a reply waits for the client's reply reader to be matched [s] (upstream: 100 ms).
CLIENT_WAIT_S = 0.1
_ids = itertools.count(1)


def request_topic_name(fq_service: str) -> str:
    """``'/n/get_parameters'`` -> ``'rq/n/get_parametersRequest'`` (rmw_cyclonedds)."""
    return f'rq{fq_service}Request'


def reply_topic_name(fq_service: str) -> str:
    """``'/n/get_parameters'`` -> ``'rr/n/get_parametersReply'`` (rmw_cyclonedds)."""
    return f'rr{fq_service}Reply'


def _pad(data: bytes) -> bytes:
    pad = -len(data) % 4
    if not pad:
        return data
    return data[:3] + bytes([pad]) + data[4:] + bytes(pad)


def _encode(guid: int, seq: int, msg: Any) -> bytes:
    body = interfaces.serialize_message(msg)
    return _pad(body[:4] + REQUEST_HEADER.pack(guid, seq) + body[4:])


def _decode(data: bytes | bytearray | memoryview, msg_type: type) -> tuple[int, int, Any]:
    if len(data) < 4 + REQUEST_HEADER.size or data[0] != 0 or data[1] not in (0, 1):
        raise InputError('data', bytes(data[:4]), 'not a request/reply of rmw_cyclonedds')
    little = data[1] == 1
    guid, seq = (REQUEST_HEADER if little else _REQUEST_HEADER_BE).unpack_from(data, 4)
    decode = interfaces._codec(interfaces.ros_type_of(msg_type), '<' if little else '>')[1]
    try:
        msg = decode(data, 4 + REQUEST_HEADER.size)[0]
    except (IndexError, ValueError, UnicodeDecodeError, TypeError, struct.error) as exc:
        raise InputError('data', f'{len(data)} bytes', f'cannot decode {msg_type}: {exc}') from exc
    return guid, seq, msg


def encode_request(guid: int, seq: int, request: Any) -> bytes:
    """CDR bytes of a request sample: header (client ``guid``, ``seq``) and the request."""
    return _encode(guid, seq, request)


def decode_request(data, request_type: type) -> tuple[int, int, Any]:
    """``(guid, seq, request)`` of a request sample."""
    return _decode(data, request_type)


def encode_reply(guid: int, seq: int, response: Any) -> bytes:
    """CDR bytes of a reply sample: the request's header, then the response."""
    return _encode(guid, seq, response)


def decode_reply(data, response_type: type) -> tuple[int, int, Any]:
    """``(guid, seq, response)`` of a reply sample."""
    return _decode(data, response_type)


class Service:
    """A service server (``rclpy.service.Service`` subset): ``callback(request, response)``.

    The executor takes requests (``read_condition``) and runs the callback in its thread; the
    returned response is written back with the request's header. ``pending`` is set by the
    reader's data-available listener, so that the executor only takes from a service with a
    request waiting (a flag test instead of a DDS call per service and spin).
    """

    def __init__(
        self,
        node,
        srv_type: interfaces.ServiceTypes,
        fq_name: str,
        callback: Callable[[Any, Any], Any],
        qos: QoSProfile = qos_profile_services_default,
    ):
        participant = node._participant
        self.srv_type = srv_type
        self.service_name = fq_name
        self.callback = callback
        self.qos_profile = qos
        self._node = node
        # rmw_cyclonedds' client/service id: unique per process and service (as get_unique_csid)
        sid = f'{participant.guid.hex}.{os.getpid():x}.{next(_ids):x}'
        user_data = f'serviceid={sid};'.encode()
        dds_qos = to_dds_qos(qos, user_data)
        self._request_topic = Topic(
            participant, request_topic_name(fq_name), srv_type.request_wire
        )
        self._reply_topic = Topic(participant, reply_topic_name(fq_name), srv_type.response_wire)
        self._matched = threading.Condition()
        self.pending = False
        self._reader = DataReader(
            participant,
            self._request_topic,
            dds_qos,
            listener=Listener(on_data_available=self._on_data_available),
        )
        self._writer = DataWriter(
            participant,
            self._reply_topic,
            dds_qos,
            listener=Listener(on_publication_matched=self._on_matched),
        )
        self._reader_ref = self._reader._ref
        self._writer_ref = self._writer._ref
        self.read_condition = ReadCondition(self._reader, _ANY)

    @property
    def reader(self) -> DataReader:
        """The request reader (its GID is the service's reader in the ROS graph)."""
        return self._reader

    @property
    def writer(self) -> DataWriter:
        """The reply writer."""
        return self._writer

    def _on_data_available(self, reader) -> None:
        self.pending = True

    def _on_matched(self, writer, status) -> None:
        with self._matched:
            self._matched.notify_all()

    def _client_reader_matched(self, participant_key) -> bool:
        try:
            for handle in self._writer.get_matched_subscriptions():
                data = self._writer.get_matched_subscription_data(handle)
                if data is not None and data.participant_key == participant_key:
                    return True
        except DDSException:
            return False
        return False

    def _wait_for_client(self, publication_handle: int) -> None:
        """Wait up to :data:`CLIENT_WAIT_S` for the requester's reply reader to match."""
        try:
            request_writer = self._reader.get_matched_publication_data(publication_handle)
        except DDSException:
            request_writer = None
        if request_writer is None:  # the client is gone (or local): write without waiting
            return
        key = request_writer.participant_key
        deadline = time.monotonic() + CLIENT_WAIT_S
        with self._matched:
            while not self._client_reader_matched(key):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return
                self._matched.wait(remaining)

    def _take_and_dispatch(self) -> int:
        self.pending = False  # before the take: a request arriving after it sets it again
        samples = ddspy_take(self._reader_ref, _ANY, _TAKE_MAX)
        if isinstance(samples, int):
            raise RuntimeError(f'DDS take failed on {self.service_name} (code {samples})')
        for data, info in samples:
            if not info.valid_data:
                continue
            try:
                guid, seq, request = decode_request(data, self.srv_type.Request)
            except InputError as exc:
                self._node.get_logger().warning(f'{self.service_name}: bad request ignored: {exc}')
                continue
            response = self.callback(request, self.srv_type.Response())
            self._wait_for_client(info.publication_handle)
            ret = ddspy_write(self._writer_ref, encode_reply(guid, seq, response))
            if ret < 0:
                raise RuntimeError(f'DDS write failed on {self.service_name} (code {ret})')
        return len(samples)

    def destroy(self) -> None:
        """Delete the service's DDS reader and writer (via its node)."""
        self._node.destroy_service(self)
