"""What the client programs in tests/clients share: the command line a flight
software is started with (`RS400 BAUD MAVLINK`), the range finder on its
serial port, and a MAVSDK connection to the autopilot.

These are ordinary user programs: they know the vehicle only through MAVLink
and the range finder only through its serial line. Each prints what it saw
as `check NAME: ...` lines, and a failed check as `FAIL: ...` before exiting
with status 1.
"""

import argparse
import re
import sys
import threading
import time

import serial

UNIT_M = {"M": 1.0, "F": 0.3048, "Y": 0.9144}
FRAME = re.compile(rb"DIST:\s*([0-9.]+|-+\.-+)\s*([MFY])")
M_PER_DEG = 111_320.0


def log(*args):
    print(*args, flush=True)


def fail(why):
    log(f"FAIL: {why}")
    sys.exit(1)


def parser(description, first=None):
    """The flight-software command line: the range finder's port and baud, the
    autopilot's address; `first` (name, argparse keywords) goes before them."""
    ap = argparse.ArgumentParser(description=description)
    if first is not None:
        ap.add_argument(first[0], **first[1])
    ap.add_argument("rs400", help="serial port of the RS400 range finder")
    ap.add_argument("baud", type=int, help="its baud")
    ap.add_argument("mavlink", help="autopilot address, e.g. udpout:127.0.0.1:14540")
    return ap


def mavsdk_url(address):
    """`udpout:127.0.0.1:14540` (pymavlink/MAVProxy form) as a MAVSDK URL, `udpout://127.0.0.1:14540`."""
    return address if "://" in address else address.replace(":", "://", 1)


class RangeFinder:
    """The RS400 on its serial line, read on a thread: newest range and a frame count."""

    def __init__(self, port, baud):
        self.port = serial.Serial(port, baudrate=baud, timeout=0.2)
        self.range_m = None
        self.frames = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        while True:
            try:
                line = self.port.readline()
            except serial.SerialException:
                return
            m = FRAME.search(line)
            if m:
                value, unit = m.groups()
                self.range_m = None if value.startswith(b"-") else float(value) * UNIT_M[unit.decode()]
                self.frames += 1


def local_m(origin, lat, lon):
    """(north, east) metres of (lat, lon) from origin (lat, lon): flat earth, fine for a few km."""
    import math

    return (
        (lat - origin[0]) * M_PER_DEG,
        (lon - origin[1]) * M_PER_DEG * math.cos(math.radians(origin[0])),
    )


def stay_up():
    """Keep the program (and its links) up until the bench stops it: a flight
    software that exits before the end of the run ends the run."""
    while True:
        time.sleep(1.0)


async def stay_up_async():
    """`stay_up` for asyncio programs (MAVSDK's subscriptions keep running)."""
    import asyncio

    while True:
        await asyncio.sleep(1.0)
