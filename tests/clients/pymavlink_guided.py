#!/usr/bin/env python3
"""GUIDED flight with pymavlink against an ArduPlane autopilot, as ArduPilot's
guided-mode examples do it: switch to GUIDED, send the vehicle to a point with
MAV_CMD_DO_REPOSITION (COMMAND_INT), then to another with
SET_POSITION_TARGET_GLOBAL_INT, and watch it go there.

    pymavlink_guided.py RS400 BAUD MAVLINK

Prints `check guided-...: ...` lines; a failed step prints `FAIL: ...`.
"""

import math
import time

from common import RangeFinder, fail, local_m, log, parser, stay_up
from pymavlink import mavutil

# Position only (ignore velocity, acceleration, yaw and yaw rate).
POSITION_ONLY = (
    mavutil.mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavutil.mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def offset(lat, lon, north_m, east_m):
    return (
        lat + north_m / 111_320.0,
        lon + east_m / (111_320.0 * math.cos(math.radians(lat))),
    )


def watch(master, target, seconds):
    """Distances to `target` (lat, lon) from GLOBAL_POSITION_INT over `seconds`."""
    distances = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        m = master.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
        if m is None:
            continue
        n, e = local_m(target, m.lat / 1e7, m.lon / 1e7)
        distances.append(math.hypot(n, e))
    if not distances:
        fail("no GLOBAL_POSITION_INT while watching")
    return distances


def main():
    args = parser(__doc__.splitlines()[0]).parse_args()
    finder = RangeFinder(args.rs400, args.baud)
    master = mavutil.mavlink_connection(args.mavlink, source_system=255)
    # On udpout the autopilot learns our address from our first packet.
    master.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = master.wait_heartbeat(timeout=10)
    if hb is None:
        fail("no HEARTBEAT within 10 s")
    log(f"check guided-heartbeat: autopilot={hb.autopilot} type={hb.type} mode={master.flightmode}")
    if hb.autopilot != mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        fail(f"autopilot {hb.autopilot} is not ArduPilot ({mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA})")

    mapping = master.mode_mapping() or {}
    if "GUIDED" not in mapping:
        fail(f"no GUIDED in the mode mapping {sorted(mapping)}")
    master.set_mode(mapping["GUIDED"])
    ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    log(f"check guided-mode-ack: {ack.result if ack else 'none'}")
    deadline = time.monotonic() + 5
    while master.flightmode != "GUIDED":
        if time.monotonic() > deadline:
            fail(f"mode is {master.flightmode} 5 s after asking for GUIDED")
        master.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
    log("check guided-mode: GUIDED")

    pos = master.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
    if pos is None:
        fail("no GLOBAL_POSITION_INT")
    lat, lon, rel_alt = pos.lat / 1e7, pos.lon / 1e7, pos.relative_alt / 1000.0

    # 1. DO_REPOSITION: 250 m east of here, same altitude (relative to home).
    a = offset(lat, lon, 0.0, 250.0)
    master.mav.command_int_send(
        master.target_system,
        master.target_component,
        mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavutil.mavlink.MAV_CMD_DO_REPOSITION,
        0,
        0,
        -1,  # ground speed: unchanged
        mavutil.mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
        0,
        float("nan"),
        int(a[0] * 1e7),
        int(a[1] * 1e7),
        rel_alt,
    )
    ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    if ack is None or ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
        fail(f"DO_REPOSITION not accepted: {ack}")
    d = watch(master, a, 25.0)
    log(f"check guided-reposition: {d[0]:.0f} m -> min {min(d):.0f} m")

    # 2. SET_POSITION_TARGET_GLOBAL_INT: 250 m north of that point.
    b = offset(a[0], a[1], 250.0, 0.0)
    sent_until = time.monotonic() + 25.0
    distances = []
    while time.monotonic() < sent_until:
        master.mav.set_position_target_global_int_send(
            0,
            master.target_system,
            master.target_component,
            mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            POSITION_ONLY,
            int(b[0] * 1e7),
            int(b[1] * 1e7),
            rel_alt,
            0, 0, 0, 0, 0, 0, 0, 0,
        )
        distances += watch(master, b, 1.0)
    log(f"check guided-position-target: {distances[0]:.0f} m -> min {min(distances):.0f} m")
    log(f"check done: guided ({finder.frames} range frames read)")
    stay_up()


if __name__ == "__main__":
    main()
