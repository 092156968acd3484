"""SocketCAN error frames (``can.Message.is_error_frame``) -> a bus event with python-can's ``BusState``.

Linux ``include/uapi/linux/can/error.h``: the error class is in the identifier (python-can strips the
CAN_ERR_FLAG), controller details in data[1].  Error passive (rx or tx) -> ``BusState.PASSIVE``, bus-off
-> ``BusState.ERROR``, "back to error active" / restarted -> ``BusState.ACTIVE``; other classes (lost
arbitration, protocol violations, no ACK) leave the state as it was and are counted.
"""
from __future__ import annotations

import can

CAN_ERR_CRTL, CAN_ERR_BUSOFF, CAN_ERR_RESTARTED = 0x004, 0x040, 0x100
CAN_ERR_CRTL_RX_PASSIVE, CAN_ERR_CRTL_TX_PASSIVE, CAN_ERR_CRTL_ACTIVE = 0x10, 0x20, 0x40
CAN_ERR_CRTL_RX_WARNING, CAN_ERR_CRTL_TX_WARNING = 0x04, 0x08


def classify_error_frame(msg, previous: str = "ACTIVE") -> dict:
    """{"bus_state": BusState name, "bus_off": bool, "detail": text, "error_class": hex} of one error frame."""
    cls = msg.arbitration_id
    ctrl = msg.data[1] if len(msg.data) > 1 else 0
    state, parts = can.BusState[previous], []
    if cls & CAN_ERR_BUSOFF:
        state = can.BusState.ERROR
        parts.append("bus-off")
    elif cls & CAN_ERR_RESTARTED:
        state = can.BusState.ACTIVE
        parts.append("controller restarted")
    elif cls & CAN_ERR_CRTL:
        if ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE):
            state = can.BusState.PASSIVE
            parts.append("error passive (" + "/".join(n for b, n in ((CAN_ERR_CRTL_RX_PASSIVE, "rx"),
                                                                    (CAN_ERR_CRTL_TX_PASSIVE, "tx")) if ctrl & b) + ")")
        elif ctrl & CAN_ERR_CRTL_ACTIVE:
            state = can.BusState.ACTIVE
            parts.append("back to error active")
        elif ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING):
            parts.append("error warning")
    if not parts:
        parts.append(f"error frame class 0x{cls:03X}")
    return {"bus_state": state.name, "bus_off": state is can.BusState.ERROR, "detail": ", ".join(parts),
            "error_class": f"0x{cls:03X}"}
