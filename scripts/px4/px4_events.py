"""PX4's events (libevents) for the Python test tools: the EVENT message
(MAVLink id 410), which this pymavlink's common dialect lacks, registered
with pymavlink so that connections send and parse it, and PX4's event ids.

An id is PX4's component (1) in the top byte over the low 24 bits of the
FNV-1a hash of the event's name (`events::ID` in PX4's
`px4_platform_common/events.h`). GUARD's adapter computes the same in Rust
(`adapters/src/px4/events.rs`); this is the independent implementation the
tests compare it with.
"""
import struct

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

MSG_ID = 410
FIELDS = [("id", "uint32_t", 0), ("event_time_boot_ms", "uint32_t", 0), ("sequence", "uint16_t", 0),
          ("destination_component", "uint8_t", 0), ("destination_system", "uint8_t", 0),
          ("log_levels", "uint8_t", 0), ("arguments", "uint8_t", 40)]


def px4_event_id(name):
    """PX4's events::ID(name)."""
    h = 0x811C9DC5
    for b in name.encode():
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return (h & 0xFFFFFF) | (1 << 24)


def _crc_extra():
    """MAVLink's CRC_EXTRA of EVENT, from its definition (wire order)."""
    crc = mavutil.x25crc(b"EVENT ")
    for name, typ, n in FIELDS:
        crc.accumulate_str(typ + " ")
        crc.accumulate_str(name + " ")
        if n:
            crc.accumulate(bytes([n]))
    return (crc.crc & 0xFF) ^ (crc.crc >> 8)


class MAVLink_event_message(mav.MAVLink_message):
    """EVENT: an event of a component's libevents protocol."""

    msgname = "EVENT"
    fieldnames = [f for f, _, _ in FIELDS]
    ordered_fieldnames = fieldnames
    fieldtypes = [t for _, t, _ in FIELDS]
    fielddisplays_by_name = {}
    fieldenums_by_name = {}
    fieldunits_by_name = {}
    native_format = bytearray(b"<IIHBBBB")
    orders = list(range(len(FIELDS)))
    lengths = [1, 1, 1, 1, 1, 1, 40]
    array_lengths = [0, 0, 0, 0, 0, 0, 40]
    crc_extra = _crc_extra()
    unpacker = struct.Struct("<IIHBBB40s")
    instance_field = None
    instance_offset = -1

    def __init__(self, id, event_time_boot_ms, sequence, destination_component, destination_system, log_levels,
                 arguments):
        mav.MAVLink_message.__init__(self, MSG_ID, "EVENT")
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.id = id
        self.event_time_boot_ms = event_time_boot_ms
        self.sequence = sequence
        self.destination_component = destination_component
        self.destination_system = destination_system
        self.log_levels = log_levels
        self.arguments = bytes(arguments).ljust(40, b"\0")[:40]

    def pack(self, m, force_mavlink1=False):
        body = self.unpacker.pack(self.id, self.event_time_boot_ms, self.sequence, self.destination_component,
                                  self.destination_system, self.log_levels, self.arguments)
        return self._pack(m, self.crc_extra, body, force_mavlink1=force_mavlink1)

    @classmethod
    def _from_fields(cls, id, t, seq, dc, ds, ll, args):
        return cls(id, t, seq, dc, ds, ll, args)


def register():
    """Teaches pymavlink the EVENT message: the common dialect and the one
    mavutil's connections use (ardupilotmega by default)."""
    for d in {mav, mavutil.mavlink}:
        d.mavlink_map[MSG_ID] = MAVLink_event_message
        d.MAVLINK_MSG_ID_EVENT = MSG_ID


def send_event(conn, name, args=b"", time_ms=0, sequence=0):
    """Sends PX4's event `name` with its packed arguments on `conn`."""
    msg = MAVLink_event_message(px4_event_id(name), time_ms & 0xFFFFFFFF, sequence & 0xFFFF, 0, 0, 0x24, args)
    conn.mav.send(msg)


register()
