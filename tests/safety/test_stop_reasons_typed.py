"""Stop reasons are typed: the supervisor reads ``BackendError.reason``, never the message text.

Every scenario runs twice over a loopback bridge: once as shipped, once with *every* error
message reworded (``_Reasoned.__init__`` monkeypatched to replace the text by one full of the
phrases the old substring matching looked for).  The stop reason must be the same.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from safety_helpers import ScriptedController, bounded

from dynid_env import errors
from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.errors import BackendError, SafetyStop, StopReason
from dynid_env.experiment.safety import STOP_REASONS, SafetySupervisor
from dynid_env.trajectory.fourier import TrajectoryLimits

# what a substring matcher would have misread: a generic error would look like a lost
# connection, a protocol error like reordered data
MISLEADING = "nothing listens; time went from 1 to 0; out-of-order; malformed datagram"


def _silent(k, msg, reply):
    return [] if k == 3 else [reply]


def _backwards(ctrl):
    return lambda k, msg, reply: [ctrl.state_reply(msg, t=ctrl.t - 0.05)] if k == 3 else [reply]


def _older(ctrl):
    def script(k, msg, reply):
        if k == 3:
            ctrl.seq += 1
            return [ctrl.encode_state_for(msg, ack=msg.seq - 1)]
        return [reply]
    return script


def _garbage(k, msg, reply):
    return [b"\x00" * 40] if k == 3 else [reply]


def _refusal(ctrl):
    def script(k, msg, reply):
        if k == 3:
            ctrl.seq += 1
            return [P.encode(P.MsgType.ERROR, P.Error(int(P.ErrorCode.INTERNAL), "drive fault"), seq=ctrl.seq,
                             ack=msg.seq, t_echo_ns=msg.t_send_ns, **ctrl.wire)]
        return [reply]
    return script


SCENARIOS = {  # name: (script factory taking the controller, net options, expected reason)
    "timeout": (lambda c: _silent, {"timeout": 0.3}, StopReason.TIMEOUT),
    "time_backwards": (_backwards, {}, StopReason.OUT_OF_ORDER),
    "older_reply": (_older, {"on_stale": "raise"}, StopReason.OUT_OF_ORDER),
    "garbage": (lambda c: _garbage, {}, StopReason.PROTOCOL_ERROR),
    "refused": (_refusal, {}, StopReason.BACKEND_ERROR),
    "controller_gone": (None, {}, StopReason.CONNECTION_LOST),
}


def _run(name):
    make_script, options, _ = SCENARIOS[name]
    with ScriptedController() as ctrl:
        if make_script is not None:
            ctrl.on_command = make_script(ctrl)
        net = NetworkBackend(address=ctrl.address, retries=0, stale_after=1.0,
                             **{"timeout": 1.0, **options, **ctrl.client_options})
        sup = SafetySupervisor(net, limits=TrajectoryLimits.symmetric(1, 2.0, 5.0, 50.0))
        try:
            sup.reset([0.0])
            with bounded(5.0), pytest.raises(SafetyStop) as info:
                for k in range(6):
                    if make_script is None and k == 2:
                        ctrl.close()  # nothing listens any more: ICMP port unreachable
                    sup.step([0.1])
        finally:
            sup.close()
    return info.value


@pytest.mark.parametrize("reworded", [False, True], ids=["as-shipped", "reworded"])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_rewording_the_messages_does_not_change_the_stop_reason(name, reworded, monkeypatch):
    if reworded:
        original = errors._Reasoned.__init__

        def reword(self, *args, reason=None):
            original(self, MISLEADING, reason=reason)

        monkeypatch.setattr(errors._Reasoned, "__init__", reword)
    exc = _run(name)
    assert exc.reason is SCENARIOS[name][2]
    assert (MISLEADING in str(exc.__cause__)) is reworded  # the text really was reworded


def test_stop_reasons_are_one_enum_with_the_documented_values():
    assert set(STOP_REASONS) == set(StopReason) - {StopReason.UNKNOWN}
    assert all(reason == reason.value and isinstance(reason, str) for reason in StopReason)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "real-robot.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"`([a-z_]+)`", doc))
    missing = {r.value for r in STOP_REASONS} - documented
    assert not missing, f"docs/real-robot.md does not list {sorted(missing)}"


def test_a_reason_survives_pickling_and_defaults_by_class():
    import pickle

    exc = pickle.loads(pickle.dumps(BackendError("x", reason=StopReason.CONNECTION_LOST)))
    assert exc.reason is StopReason.CONNECTION_LOST and str(exc) == "x"
    assert errors.ProtocolError("y").reason is StopReason.PROTOCOL_ERROR
    assert errors.BackendTimeoutError("z").reason is StopReason.TIMEOUT
    with pytest.raises(ValueError):
        BackendError("x", reason="no_such_reason")
