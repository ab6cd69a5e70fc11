"""The ctypes mirrors against the layout tables generated from the Rust types into
docs/api.md (``UPDATE_API_DOC=1 cargo test -p schemas --lib layout``)."""

from __future__ import annotations

import ctypes
import re

import pytest

from conftest import REPO
from gripper_planner import _exec_wire as xw
from gripper_planner import _wire as w

CTYPE_NAMES = {
    ctypes.c_uint32: "u32",
    ctypes.c_uint64: "u64",
    ctypes.c_double: "f64",
    ctypes.c_uint8: "u8",
}


def rust_type(t) -> str:
    """The Rust spelling of a ctypes field type, as the doc's tables write it."""
    if t in CTYPE_NAMES:
        return CTYPE_NAMES[t]
    if issubclass(t, ctypes.Array):
        return f"[{rust_type(t._type_)}; {t._length_}]"
    return t.__name__ if t is not w.PinState else "PinState"


def doc_tables() -> dict:
    text = (REPO / "docs" / "api.md").read_text()
    tables = {}
    heading = re.compile(
        r"^#### `(\w+)` — type name `([^`]+)`, (\d+) bytes, aligned to (\d+)$", re.M
    )
    row = re.compile(r"^\| (\d+) \| (\d+) \| `([^`]+)` \| `(\w+)` \|$")
    matches = list(heading.finditer(text))
    for i, m in enumerate(matches):
        end = matches[i + 1].start() if i + 1 < len(matches) else len(text)
        rows = [row.match(line) for line in text[m.end():end].splitlines()]
        fields = [(r[4], int(r[1]), int(r[2]), r[3]) for r in rows if r]
        tables[m[1]] = (m[2], int(m[3]), int(m[4]), fields)
    return tables


MIRRORS = {
    "WireRequest": w.WireRequest,
    "ReplyHeader": w.ReplyHeader,
    "PlanStep": w.PlanStep,
    "PinState": w.PinState,
    "State": w.ControllerState,
    "WakeHeader": w.WakeHeader,
    "ExecRequest": xw.ExecRequest,
    "ExecReply": xw.ExecReply,
    "ExecProgress": xw.ExecProgress,
}


@pytest.mark.parametrize("name", sorted(MIRRORS))
def test_mirror_matches_the_generated_layout(name):
    tables = doc_tables()
    if name not in tables:
        # WakeHeader lives in planner-server, outside the generated tables; its layout
        # is checked by hand: 24 bytes, u32 u32 u64 u64.
        assert name == "WakeHeader"
        t = w.WakeHeader
        assert (ctypes.sizeof(t), ctypes.alignment(t)) == (24, 8)
        assert [(f, getattr(t, f).offset) for f, _ in t._fields_] == [
            ("flags", 0), ("cpu", 4), ("listener_hi", 8), ("listener_lo", 16)]
        return
    type_name, size, align, fields = tables[name]
    t = MIRRORS[name]
    assert t.type_name() == type_name
    assert ctypes.sizeof(t) == size
    assert ctypes.alignment(t) == align
    mine = [(f, getattr(t, f).offset, getattr(t, f).size, rust_type(ft)) for f, ft in t._fields_]
    assert mine == fields


def test_the_doc_has_the_planner_tables():
    assert {"WireRequest", "ReplyHeader", "PlanStep", "State", "ExecRequest", "ExecReply",
            "ExecProgress"} <= set(doc_tables())


def test_statuses_are_the_rust_sides():
    # Codes and names as schemas/src/ipc/reply.rs defines them (`N => Status::X` and
    # `Status::X => "name"`): the names the CLI's JSON and docs/api.md use.
    src = (REPO / "schemas" / "src" / "ipc" / "reply.rs").read_text()
    codes = {v: int(k) for k, v in re.findall(r"(\d+) => Status::(\w+),", src)}
    names = dict(re.findall(r'Status::(\w+) => "(\w+)",', src))
    assert len(codes) == len(names) == len(w.Status)
    rust = sorted((codes[v], names[v]) for v in codes)
    assert rust == [(int(s), s.wire_name) for s in w.Status]


def test_field_codes_are_the_rust_sides():
    src = (REPO / "schemas" / "src" / "ipc" / "request.rs").read_text()
    variants = dict(re.findall(r"^    (\w+) = (\d+),$", src, re.M))
    names = dict(re.findall(r'Field::(\w+) => "(\w+)",', src))
    assert {int(code): names[v] for v, code in variants.items() if v in names} == w.FIELD_NAMES


def test_angles_wrap_into_the_half_open_interval():
    from gripper_planner import wrap_angle
    import math
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert abs(wrap_angle(3.403) - (3.403 - math.tau)) < 1e-15
    for a in [-20.0, -7.0, -3.5, 0.0, 3.5, 7.0, 100.0]:
        r = wrap_angle(a)
        assert -math.pi < r <= math.pi
        assert abs(math.remainder(a - r, math.tau)) < 1e-9


def rust_consts(text: str) -> dict:
    return {k: int(v) for k, v in re.findall(r"pub const (\w+): \w+ = (\d+);", text)}


def test_tags_and_limits_are_the_rust_sides():
    src = (REPO / "schemas" / "src" / "ipc" / "request.rs").read_text()
    modules = dict(re.findall(r"pub mod (\w+) \{(.*?)\n\}", src, re.S))
    assert rust_consts(modules["kind"]) == {k.name: int(k) for k in w.Kind}
    assert rust_consts(modules["start_kind"]) == {k.name: int(k) for k in w.StartKind}
    assert rust_consts(modules["goal_kind"]) == {k.name: int(k) for k in w.GoalKind}
    assert rust_consts(modules["flags"])["ROBUST"] == w.FLAG_ROBUST
    top = rust_consts((REPO / "schemas" / "src" / "ipc" / "mod.rs").read_text())
    assert top["PROTOCOL_VERSION"] == w.PROTOCOL_VERSION
    assert top["MAX_REPLY_CONFIGS"] == w.MAX_REPLY_CONFIGS
    assert top["REPLY_TEXT_LEN"] == w.REPLY_TEXT_LEN
    wake = rust_consts((REPO / "planner-server" / "src" / "wake.rs").read_text())
    assert wake["WAKE_ME"] == w.WAKE_ME
    flags = (REPO / "schemas" / "src" / "controller.rs").read_text()
    state = rust_consts(dict(re.findall(r"pub mod (\w+) \{(.*?)\n\}", flags, re.S))["flags"])
    for name in ["POSE_KNOWN", "SIMULATED", "ESTOP", "BUSY", "LATCHED", "HAS_OBJECT"]:
        assert state[name] == getattr(w, f"STATE_{name}"), name


def rust_code_enums(text: str) -> dict:
    """Every ``code_enum!`` of schemas/src/executor.rs: {enum: {variant: (code, name)}}."""
    enums = {}
    for m in re.finditer(r"code_enum! \{.*?\n    (\w+) \{(.*?)\n    \}\n\}", text, re.S):
        body = m[2]
        enums[m[1]] = {v: (int(c), n) for v, c, n in re.findall(r"(\w+) = (\d+) => \"(\w+)\"", body)}
    return enums


def test_executor_codes_are_the_rust_sides():
    src = (REPO / "schemas" / "src" / "executor.rs").read_text()
    enums = rust_code_enums(src)
    assert set(enums) == {"RequestKind", "StartKind", "GoalKind", "ReplyStatus", "ExecState",
                          "Outcome", "Reason", "ProgressKind"}
    # Names as the command line's JSON spells them, codes as the wire carries them.
    for rust, mine in [("ReplyStatus", xw.ReplyStatus), ("ExecState", xw.ExecState),
                       ("Outcome", xw.Outcome), ("Reason", xw.Reason),
                       ("ProgressKind", xw.ProgressKind)]:
        assert sorted(enums[rust].values()) == [(int(k), k.wire_name) for k in mine], rust
    for rust, mine in [("RequestKind", xw.RequestKind), ("StartKind", xw.StartKind),
                       ("GoalKind", xw.GoalKind)]:
        assert sorted(enums[rust].values()) == [(int(k), k.name.lower()) for k in mine], rust
    mods = dict(re.findall(r"pub mod (\w+) \{(.*?)\n\}", src, re.S))
    reply = rust_consts(mods["reply_flags"])
    for name in ["CONFIG_KNOWN", "RESUMABLE", "INTERRUPTED", "CONTROLLER_ALIVE", "POSE_KNOWN"]:
        assert reply[name] == getattr(xw, f"REPLY_{name}"), name
    progress = rust_consts(mods["progress_flags"])
    assert (progress["POSE_KNOWN"], progress["FAULT"]) == (xw.PROGRESS_POSE_KNOWN, xw.PROGRESS_FAULT)
    assert rust_consts(mods["request_flags"])["ROBUST"] == xw.REQUEST_ROBUST
    top = {k: int(v) for k, v in re.findall(r"pub const (\w+): \w+ = (\d+);", src)}
    assert top["EXECUTOR_PROTOCOL_VERSION"] == xw.EXECUTOR_PROTOCOL_VERSION
    assert top["REPLY_TEXT_LEN"] == xw.REPLY_TEXT_LEN
    assert top["PROGRESS_TEXT_LEN"] == xw.PROGRESS_TEXT_LEN
    assert "pub const NO_CONFIG: u32 = u32::MAX;" in src and xw.NO_CONFIG == 2**32 - 1


def test_executor_service_limits_are_the_rust_sides():
    # A service both sides may create must be created with the same limits.
    src = (REPO / "gripper-bridge" / "src" / "exec_ipc.rs").read_text()
    consts = {k: int(v) for k, v in re.findall(r"const (\w+): usize = (\d+);", src)}
    assert consts == {"PROGRESS_BUFFER": xw.PROGRESS_BUFFER, "MAX_CLIENTS": xw.MAX_CLIENTS,
                      "MAX_WATCHERS": xw.MAX_WATCHERS, "MAX_NODES": xw.MAX_NODES}
    assert 'event_service(node, name, "wake", 2, MAX_CLIENTS)' in src
    assert 'event_service(node, name, "notify", MAX_WATCHERS, 2)' in src
    assert ".max_publishers(2)" in src and ".history_size(0)" in src
