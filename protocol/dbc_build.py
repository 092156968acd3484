"""The cantools database of ``bench.dbc`` built from ``dbc_layout`` and ``devices.toml``, without parsing text.

``generate_dbc`` renders the layout into ``bench.dbc``; this module makes, from the same layout, the database
that cantools' DBC loader makes of that text: the same messages, signals, conversions, limits, units, choices,
comments, senders, receivers, nodes, cycle times and attribute definition (``tests/protocol/test_dbc_build.py``
compares the two object by object).  Parsing the text costs about 0.5-0.9 s (cantools' tokenizer); building
costs a fraction of it.  Numbers are given the types the loader gives them: a value written as an integer in
the DBC is an ``int`` (``3.4e38`` is written, and read, as the integer ``int(3.4e38)``), any other a ``float``.
"""
from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator
from typing import NamedTuple

from protocol import dbc_layout as L
from protocol.spec import DeviceSpec, load_spec

DBC_VERSION = "vsbench-bench-1"       # the VERSION line of bench.dbc
CYCLE_TIME_ATTRIBUTE = "GenMsgCycleTime"


class MessagePlan(NamedTuple):
    """One message of the bench DBC: what the text and the built database both carry."""

    frame_id: int
    name: str
    dlc: int
    sender: str
    receivers: tuple[str, ...]
    signals: list          # of dbc_layout.Sig
    kind: str              # the kind the value tables are keyed on (``HOST_HEARTBEAT`` for the host's)
    period_s: float | None


def node_names(spec: DeviceSpec) -> list[str]:
    """The DBC's nodes, in the order of its ``BU_`` line: HOST, then every node of every class."""
    nodes = ["HOST"]
    for cname in spec.classes:
        nodes += [f"{cname.upper()}{n}" for n in range(spec.max_nodes)]
    return nodes


def message_plans(spec: DeviceSpec) -> Iterator[MessagePlan]:
    """Every message of the bench DBC in file order (what ``render`` writes and ``build_database`` builds)."""
    every_device = tuple(n for n in node_names(spec) if n != "HOST")
    yield MessagePlan(spec.host_ids["NMT"], "HOST_NMT", L.HOST["NMT"][0], "HOST", every_device,
                      L.HOST["NMT"][1], "NMT", None)
    yield MessagePlan(spec.host_ids["HEARTBEAT"], "HOST_HEARTBEAT", L.HOST["HEARTBEAT"][0], "HOST", every_device,
                      L.HOST["HEARTBEAT"][1], "HOST_HEARTBEAT", spec.host_heartbeat_period_s)
    for cname, cls in spec.classes.items():
        kinds = {"EMCY": L.COMMON["EMCY"], **L.CLASSES[cname], "CONFIG_REQ": L.COMMON["CONFIG_REQ"],
                 "CONFIG_RESP": L.COMMON["CONFIG_RESP"], "HEARTBEAT": L.COMMON["HEARTBEAT"]}
        for node in range(spec.max_nodes):
            dev = f"{cname.upper()}{node}"
            for kind, (dlc, sigs) in kinds.items():
                to_device = spec.kind_directions[kind] == "host_to_device"
                period = {"STATUS": cls.status_period_s, "STATUS2": cls.status_period_s,
                          "HEARTBEAT": cls.heartbeat_period_s}.get(kind)
                yield MessagePlan(spec.frame_id(cname, kind, node), f"{dev}_{kind}", dlc,
                                  "HOST" if to_device else dev, (dev,) if to_device else ("HOST",), sigs, kind, period)


def value_table(spec: DeviceSpec, plan: MessagePlan, sig: L.Sig) -> dict[int, str] | None:
    """The VAL_ table of a signal (raw value -> label), or None (used by ``generate_dbc`` and ``build_database``)."""
    table_name = L.VALUE_TABLES.get((plan.kind, sig.name))
    table = None
    if table_name:
        raw = getattr(spec, table_name)
        table = {(v.code if hasattr(v, "code") else v): k for k, v in raw.items()}
    elif plan.kind in ("COMMAND", "STATUS2") and sig.name == "mode":
        table = L.MOTOR_MODES
    elif plan.name == "HOST_HEARTBEAT" and sig.name == "state":
        table = L.HOST_STATES
    elif plan.name == "HOST_NMT" and sig.name == "command":
        table = {v: k for k, v in spec.nmt_commands.items()}
    return table or None


def as_written(x: float) -> int | float:
    """A number as the DBC text carries it and cantools reads it back: integral values as ``int``."""
    return int(x) if float(x).is_integer() else float(x)


def cycle_time_ms(period_s: float | None) -> int | None:
    """The ``GenMsgCycleTime`` of a period (ms), None when the message has none (or it rounds to 0)."""
    return int(round(period_s * 1000)) or None if period_s else None


def build_database(spec: DeviceSpec | None = None, *, strict: bool = True):
    """The ``cantools.database.can.Database`` of the bench DBC, built from the layout (no text parsed)."""
    from cantools.database.can import Database, Message, Node, Signal
    from cantools.database.can.formats.dbc import DbcSpecifics
    from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
    from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition
    from cantools.database.conversion import BaseConversion
    from cantools.database.namedsignalvalue import NamedSignalValue

    spec = spec or load_spec()
    cycle_def = DbcAttributeDefinition(CYCLE_TIME_ATTRIBUTE, default_value=0, kind="BO_", type_name="INT",
                                       minimum=0, maximum=65535)
    definitions = OrderedDict([(CYCLE_TIME_ATTRIBUTE, cycle_def)])
    messages = []
    for plan in message_plans(spec):
        mux_name = next((s.name for s in plan.signals if s.mux == "M"), None)
        signals = []
        for s in plan.signals:
            table = value_table(spec, plan, s)
            choices = (OrderedDict((v, NamedSignalValue(v, label)) for v, label in sorted(table.items()))
                       if table else None)
            multiplexed = s.mux is not None and s.mux != "M"
            signals.append(Signal(
                name=s.name, start=s.start, length=s.length, byte_order="little_endian", is_signed=s.signed,
                conversion=BaseConversion.factory(scale=as_written(s.factor), offset=0, choices=choices,
                                                  is_float=s.is_float),
                minimum=as_written(s.minimum), maximum=as_written(s.maximum), unit=s.unit or None,
                dbc_specifics=DbcSpecifics(attributes=OrderedDict(), attribute_definitions=definitions),
                comment=s.comment or None, receivers=list(plan.receivers),
                is_multiplexer=s.mux == "M",
                multiplexer_ids=[int(s.mux)] if multiplexed else None,
                multiplexer_signal=mux_name if multiplexed else None))
        cycle = cycle_time_ms(plan.period_s)
        attributes = OrderedDict([(CYCLE_TIME_ATTRIBUTE, DbcAttribute[int](cycle, cycle_def))]) if cycle else None
        messages.append(Message(
            frame_id=plan.frame_id, name=plan.name, length=plan.dlc, signals=signals, senders=[plan.sender],
            cycle_time=cycle, dbc_specifics=DbcSpecifics(attributes=attributes, attribute_definitions=definitions),
            strict=strict, unused_bit_pattern=0xFF))
    nodes = [Node(name, dbc_specifics=DbcSpecifics(attribute_definitions=definitions)) for name in node_names(spec)]
    db = Database(nodes=nodes, version=DBC_VERSION, dbc_specifics=_database_specifics(definitions), strict=strict)
    # as cantools' DBC loader does (Database.add_dbc_string): each message was refreshed by its constructor, and
    # passing them to Database() would refresh all 706 again (a third of the build)
    db._add_messages(messages)
    return db


def _database_specifics(definitions):
    from cantools.database.can.formats.dbc import DbcSpecifics
    from cantools.database.can.formats.dbc.dbc_loader import DbcRelationAttributes

    return DbcSpecifics(attribute_definitions=definitions, relation_attributes=DbcRelationAttributes())
