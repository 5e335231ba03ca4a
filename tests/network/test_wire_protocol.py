"""Wire protocol: exact byte layout, round trips, and fuzzing (anything malformed -> ProtocolError)."""

from __future__ import annotations

import math
import struct
import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynid_env.errors import ProtocolError
from dynid_env.backends.network import protocol as P

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def test_header_layout_is_the_documented_one():
    data = P.encode(P.MsgType.COMMAND, P.Command(P.CommandMode.TORQUE, tau=(1.5, -2.0)),
                    seq=7, ack=6, n_dof=2, t_send_ns=123456789, t_echo_ns=42, session=0x0102030405060708)
    # Built by hand from the table in docs/real-robot.md, independently of HEADER.
    payload = bytes([0, 0, 0, 0]) + struct.pack("<d", 1.5) + struct.pack("<d", -2.0)
    head = (b"DYID" + bytes([2, 6, 2, 0]) + bytes([8, 7, 6, 5, 4, 3, 2, 1]) + (7).to_bytes(4, "little")
            + (6).to_bytes(4, "little")
            + (123456789).to_bytes(8, "little", signed=True) + (42).to_bytes(8, "little", signed=True)
            + len(payload).to_bytes(2, "little"))
    assert len(head) == P.HEADER_SIZE == 42
    body = head + payload
    assert data == body + zlib.crc32(body).to_bytes(4, "little")


def test_authenticated_layout_is_the_documented_one():
    import hashlib
    import hmac

    key = b"k" * 32
    data = P.encode(P.MsgType.HEARTBEAT, seq=3, session=9, t_send_ns=1, key=key)
    head = (b"DYID" + bytes([2, 8, 0, 4]) + (9).to_bytes(8, "little") + (3).to_bytes(4, "little") + bytes(4)
            + (1).to_bytes(8, "little") + bytes(8) + bytes(2))
    tag = hmac.new(key, head, hashlib.sha256).digest()[:16]
    assert data == head + tag + zlib.crc32(head + tag).to_bytes(4, "little")
    msg = P.decode(data, key=key)
    assert msg.authenticated and msg.session == 9
    with pytest.raises(P.AuthenticationFailure, match="bad authentication tag"):
        P.decode(data, key=b"x" * 32)
    with pytest.raises(P.AuthenticationFailure, match="has no key"):
        P.decode(data)
    with pytest.raises(P.AuthenticationFailure, match="unauthenticated"):
        P.decode(P.encode(P.MsgType.HEARTBEAT, seq=3), key=key)


def test_a_version_1_peer_gets_a_clear_error():
    old = (b"DYID" + bytes([1, 1, 0, 0]) + (1).to_bytes(4, "little") + bytes(4 + 8 + 8 + 2))
    old += zlib.crc32(old).to_bytes(4, "little")
    with pytest.raises(P.VersionMismatch, match="unsupported protocol version 1; this side speaks version 2"):
        P.decode(old)


def test_state_payload_layout():
    data = P.encode(P.MsgType.STATE, P.State(0.25, 0x21, (1.0, 2.0), None, (5.0, 6.0)), seq=3, ack=2, n_dof=2,
                    t_send_ns=0)
    assert data[7] == 0  # no dq flag
    payload = data[P.HEADER_SIZE:-4]
    assert payload[:8] == struct.pack("<d", 0.25)
    assert payload[8:12] == (0x21).to_bytes(4, "little") and payload[12:16] == bytes(4)
    assert struct.unpack("<6d", payload[16:]) == (1.0, 2.0, 0.0, 0.0, 5.0, 6.0)


MESSAGES = [
    (P.MsgType.HELLO, None, 0),
    (P.MsgType.HELLO_ACK, P.HelloAck(0.001, 1.0, "planar2", (15.0, 6.0)), 2),
    (P.MsgType.RESET, P.Reset((0.1, -0.2), (0.0, 0.5), seed=-3), 2),
    (P.MsgType.RESET, P.Reset((0.1, -0.2, 0.3), (0.0, 0.5, 0.0), seed=None), 3),
    (P.MsgType.ENABLE, None, 0),
    (P.MsgType.DISABLE, None, 0),
    (P.MsgType.COMMAND, P.Command(P.CommandMode.TORQUE, tau=(1.0, 2.0)), 2),
    (P.MsgType.COMMAND, P.Command(P.CommandMode.REFERENCE, q=(1.0,), dq=(2.0,), ddq=(3.0,)), 1),
    (P.MsgType.STATE, P.State(1.5, 3, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0)), 2),
    (P.MsgType.STATE, P.State(1.5, 0, (1.0, 2.0), None, (5.0, 6.0)), 2),
    (P.MsgType.HEARTBEAT, None, 0),
    (P.MsgType.ERROR, P.Error(P.ErrorCode.WATCHDOG, "no message for 1 s – drives off"), 0),
    (P.MsgType.BYE, None, 0),
]


@pytest.mark.parametrize(("msg_type", "body", "n"), MESSAGES, ids=[f"{m[0].name}-{i}" for i, m in enumerate(MESSAGES)])
def test_round_trip_every_type(msg_type, body, n):
    data = P.encode(msg_type, body, seq=11, ack=10, n_dof=n, t_send_ns=5, t_echo_ns=4)
    msg = P.decode(data)
    assert (msg.type, msg.seq, msg.ack, msg.n_dof, msg.t_send_ns, msg.t_echo_ns) == (msg_type, 11, 10, n, 5, 4)
    assert msg.body == body
    assert len(data) <= P.MAX_DATAGRAM


@given(n=st.integers(1, P.MAX_DOF), data=st.data(), seq=st.integers(1, 2**32 - 1), t=finite,
       status=st.integers(0, 2**32 - 1), has_dq=st.booleans())
@settings(max_examples=60, deadline=None)
def test_state_round_trip_property(n, data, seq, t, status, has_dq):
    vec = st.lists(finite, min_size=n, max_size=n).map(tuple)
    q, dq, tau = data.draw(vec), data.draw(vec), data.draw(vec)
    body = P.State(t, status, q, dq if has_dq else None, tau)
    assert P.decode(P.encode(P.MsgType.STATE, body, seq=seq, n_dof=n)).body == body


def test_nan_travels_as_data():
    # The protocol carries IEEE doubles; deciding that NaN is a fault is the backend's job.
    msg = P.decode(P.encode(P.MsgType.STATE, P.State(0.0, 0, (math.nan,), None, (0.0,)), seq=1, n_dof=1))
    assert math.isnan(msg.body.q[0])


def _valid() -> bytes:
    return P.encode(P.MsgType.STATE, P.State(1.0, 0, (1.0, 2.0), (0.0, 0.0), (0.5, 0.5)), seq=9, ack=8, n_dof=2)


def _recrc(data: bytes) -> bytes:
    return data[:-4] + zlib.crc32(data[:-4]).to_bytes(4, "little")


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda d: d[:10], "shorter than"),
    (lambda d: _recrc(b"XXXX" + d[4:]), "bad magic"),
    (lambda d: _recrc(d[:4] + bytes([1]) + d[5:]), "unsupported protocol version 1"),
    (lambda d: d[:-1], "payload bytes"),
    (lambda d: d[:-4] + bytes(4), "CRC mismatch"),
    (lambda d: _recrc(d[:5] + bytes([77]) + d[6:]), "unknown message type 77"),
    (lambda d: _recrc(d[:7] + bytes([0x80]) + d[8:]), "unknown flag bits"),
    (lambda d: _recrc(d[:6] + bytes([3]) + d[7:]), "needs a 88-byte payload"),
    (lambda d: _recrc(d[:6] + bytes([200]) + d[7:]), "exceeds the maximum"),
    (lambda d: _recrc(d[:16] + bytes(4) + d[20:]), "seq 0"),
])
def test_each_malformation_is_named(mutate, match):
    with pytest.raises(ProtocolError, match=match):
        P.decode(mutate(_valid()))


def test_every_single_bit_flip_is_detected():
    data = _valid()
    for i in range(len(data)):
        for bit in range(8):
            bad = data[:i] + bytes([data[i] ^ (1 << bit)]) + data[i + 1:]
            with pytest.raises(ProtocolError):
                P.decode(bad)


@given(st.binary(max_size=400))
@settings(max_examples=300, deadline=None)
def test_fuzz_random_bytes_never_crash_the_decoder(blob):
    try:
        P.decode(blob)
    except ProtocolError:
        pass


@given(st.binary(min_size=0, max_size=120), st.sampled_from(list(P.MsgType)), st.integers(0, 4))
@settings(max_examples=300, deadline=None)
def test_fuzz_well_framed_garbage_payloads(payload, msg_type, n):
    # Valid magic, version and CRC around arbitrary payloads: exercises the per-type checks.
    head = P.HEADER.pack(P.MAGIC, P.VERSION, msg_type, n, 0, 0, 1, 0, 0, 0, len(payload))
    data = head + payload
    data += zlib.crc32(data).to_bytes(4, "little")
    try:
        msg = P.decode(data)
    except ProtocolError:
        return
    assert msg.type is msg_type


def test_encode_rejects_inconsistent_bodies():
    with pytest.raises(ProtocolError, match="tau must have n_dof=3 values, got 2"):
        P.encode(P.MsgType.COMMAND, P.Command(P.CommandMode.TORQUE, tau=(1.0, 2.0)), seq=1, n_dof=3)
    with pytest.raises(ProtocolError, match="seq must be in 1"):
        P.encode(P.MsgType.HELLO, seq=0)
    with pytest.raises(ProtocolError, match="has no payload"):
        P.encode(P.MsgType.HELLO, P.Error(1, "x"), seq=1)
    with pytest.raises(ProtocolError, match="n_dof must be in"):
        P.encode(P.MsgType.HELLO, seq=1, n_dof=P.MAX_DOF + 1)


def test_error_text_is_bounded_and_names_are_readable():
    msg = P.decode(P.encode(P.MsgType.ERROR, P.Error(P.ErrorCode.BUSY, "é" * 400), seq=1))
    assert len(msg.body.text.encode("utf-8")) <= P.MAX_ERROR_TEXT + 3
    assert P.error_name(6) == "BUSY" and P.error_name(999) == "code 999"
