#!/usr/bin/env python3
"""MAVLink 2 signing with pymavlink against an ArduPlane autopilot: with a key
(`--key FILE`), set up pymavlink's signing (it then drops what is not signed
with the key), check the vehicle's telemetry arrives signed and verified, send
one unsigned mode change that must change nothing, then a signed one that must
take effect. Without `--key` the same program speaks unsigned MAVLink 2.

    pymavlink_signing.py [--key FILE] [--wait S] RS400 BAUD MAVLINK

FILE holds the key as 64 hex digits, or a passphrase whose SHA-256 is the key
(MAVProxy's `signing setup PASSPHRASE`). Prints `check signing-...: ...` lines;
a failed step prints `FAIL: ...`.
"""

import hashlib
import os
import time

# pymavlink speaks MAVLink 1 unless told otherwise, and signing is MAVLink 2 only.
os.environ["MAVLINK20"] = "1"

from common import RangeFinder, fail, log, parser, stay_up  # noqa: E402
from pymavlink import mavutil  # noqa: E402


def read_key(path):
    text = open(path, encoding="utf-8").read().strip()
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def wait_mode(master, mode, seconds):
    deadline = time.monotonic() + seconds
    while master.flightmode != mode and time.monotonic() < deadline:
        master.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
    return master.flightmode == mode


def main():
    ap = parser(__doc__.splitlines()[0])
    ap.add_argument("--key", help="signing key file (hex key or passphrase)")
    ap.add_argument("--wait", type=float, default=10.0, help="seconds to wait for the vehicle")
    args = ap.parse_args()
    finder = RangeFinder(args.rs400, args.baud)
    master = mavutil.mavlink_connection(args.mavlink, source_system=255)
    if args.key:
        master.setup_signing(read_key(args.key), sign_outgoing=True, allow_unsigned_callback=None)
    # On udpout the autopilot learns our address from our first packet.
    master.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = master.wait_heartbeat(timeout=args.wait)
    if hb is None:
        fail(f"no HEARTBEAT within {args.wait:.0f} s")
    log(f"check signing-heartbeat: autopilot={hb.autopilot} signed={hb._signed} mode={master.flightmode}")
    if not args.key:
        log("check done: unsigned")
        stay_up()

    # Telemetry for two seconds: every message pymavlink accepted was verified by it.
    deadline = time.monotonic() + 2.0
    n = signed = 0
    while time.monotonic() < deadline:
        m = master.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
        if m is not None:
            n += 1
            signed += int(bool(m._signed))
    s = master.mav.signing
    log(f"check signing-telemetry: positions={n} signed={signed} goodsig={s.goodsig_count} badsig={s.badsig_count}")
    if n == 0:
        fail("no GLOBAL_POSITION_INT")

    mapping = master.mode_mapping() or {}
    for mode in ("RTL", "LOITER"):
        if mode not in mapping:
            fail(f"no {mode} in the mode mapping {sorted(mapping)}")
    first = master.flightmode

    # One unsigned mode change inside the signed session: the autopilot must ignore it.
    s.sign_outgoing = False
    master.set_mode(mapping["RTL"])
    s.sign_outgoing = True
    changed = wait_mode(master, "RTL", 3.0)
    log(f"check signing-unsigned-ignored: mode={master.flightmode} (was {first}, asked RTL unsigned)")
    if changed:
        fail("an unsigned mode change took effect")

    # The same kind of request, signed: it takes effect.
    master.set_mode(mapping["LOITER"])
    ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    log(f"check signing-mode-ack: {ack.result if ack else 'none'}")
    if not wait_mode(master, "LOITER", 5.0):
        fail(f"mode is {master.flightmode} 5 s after a signed request for LOITER")
    log("check signing-mode: LOITER")
    log(f"check signing-counts: goodsig={s.goodsig_count} badsig={s.badsig_count}")
    log(f"check done: signing ({finder.frames} range frames read)")
    stay_up()


if __name__ == "__main__":
    main()
