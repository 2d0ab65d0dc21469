#!/usr/bin/env python3
"""A MAVProxy session against an autopilot, driven over MAVProxy's stdin as an
operator would type it: connect, read the mode, list the modes, change the
mode, `param fetch`, `wp list`.

    mavproxy_session.py RS400 BAUD MAVLINK [--mode LOITER]

MAVProxy itself opens MAVLINK (`--master`). This program also holds the
range finder's serial port, as the companion computer beside the ground
station would (the bench waits for someone to open it). Every MAVProxy line is
echoed as `mavproxy| ...`; the findings are `check mavproxy-...: ...` lines.
"""

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

from common import RangeFinder, fail, log, parser, stay_up

PROMPT = re.compile(r"^(\S+> )+")
# PX4 custom main/sub modes (px4_custom_mode.h) of the modes this session may ask for.
PX4_MODES = {"LOITER": (4, 3), "MISSION": (4, 4), "RTL": (4, 5), "OFFBOARD": (6, 0)}


class Session:
    """mavproxy.py as a child process: lines out through a queue, commands in on stdin."""

    def __init__(self, master):
        exe = shutil.which("mavproxy.py", path=os.path.dirname(sys.executable)) or shutil.which("mavproxy.py")
        if exe is None:
            fail("mavproxy.py not found (pip install MAVProxy)")
        self.state = tempfile.mkdtemp(prefix="mavproxy-")
        cmd = [sys.executable, "-u", exe, f"--master={master}", "--no-state"]
        log("starting: " + " ".join(cmd))
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            cwd=self.state,
        )
        self.lines = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        signal.signal(signal.SIGTERM, self._stop)

    def _stop(self, *_):
        """Stopped by the bench: stop MAVProxy too and leave nothing behind."""
        self.proc.terminate()
        try:
            self.proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        shutil.rmtree(self.state, ignore_errors=True)
        os._exit(0)

    def _read(self):
        for line in self.proc.stdout:
            # Reading its stdin, MAVProxy prints a prompt ("MISSION> ") without a newline.
            line = PROMPT.sub("", line.rstrip("\n"))
            log(f"mavproxy| {line}")
            self.lines.put(line)
        self.lines.put(None)

    def send(self, command):
        log(f"mavproxy< {command}")
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern, timeout_s, what):
        """The first match of `pattern` in MAVProxy's output within `timeout_s`, else FAIL."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                fail(f"MAVProxy did not show {what} within {timeout_s:.0f} s (waited for /{pattern}/)")
            try:
                line = self.lines.get(timeout=left)
            except queue.Empty:
                continue
            if line is None:
                fail(f"MAVProxy exited (code {self.proc.wait()}) before showing {what}")
            m = rx.search(line)
            if m:
                return m


def main():
    ap = parser(__doc__.splitlines()[0])
    ap.add_argument("--mode", default="LOITER", help="the mode to change to")
    args = ap.parse_args()
    finder = RangeFinder(args.rs400, args.baud)
    mp = Session(args.mavlink)

    mp.expect(r"Detected vehicle (\d+):(\d+)", 15, "the vehicle")
    mode = mp.expect(r"^Mode (\S+)", 10, "the mode").group(1)
    log(f"check mavproxy-mode: {mode}")

    mp.send("mode")
    modes = mp.expect(r"Available modes:\s+(.*)", 5, "the available modes").group(1)
    log(f"check mavproxy-modes: {modes}")

    mp.send(f"mode {args.mode}")
    pattern = (
        rf"^Mode (?P<now>{re.escape(args.mode)})\b|Unknown mode (?P<unknown>\S+)"
        rf"|ERROR in command \['(?P<error>[^']*)'\]|Got COMMAND_ACK: DO_SET_MODE: (?P<refused>(?!ACCEPTED)\S+)"
    )
    changed = mp.expect(pattern, 10, f"mode {args.mode}")
    if changed.group("refused"):
        fail(f"the vehicle answered `mode {args.mode}` (DO_SET_MODE) with {changed.group('refused')}")
    if changed.group("unknown"):
        fail(f"MAVProxy does not know mode {args.mode} for this vehicle")
    if changed.group("error") is not None:
        # MAVProxy 1.8's `mode NAME` hands pymavlink's PX4 mode tuple to
        # set_mode(), which packs it as a float and fails; PX4 users then send
        # the mode command themselves: DO_SET_MODE with PX4's main/sub mode.
        if args.mode not in PX4_MODES:
            fail(f"`mode {args.mode}` failed in MAVProxy")
        log(f"check mavproxy-mode-command: `mode {args.mode}` failed in MAVProxy; sending DO_SET_MODE")
        main_mode, sub_mode = PX4_MODES[args.mode]
        mp.send(f"long DO_SET_MODE 1 {main_mode} {sub_mode}")
        changed = mp.expect(rf"^Mode (?P<now>{re.escape(args.mode)})\b", 10, f"mode {args.mode}")
    log(f"check mavproxy-mode-changed: {changed.group('now')}")

    mp.send("param fetch")
    n = int(mp.expect(r"Received (\d+) parameters", 30, "the parameters").group(1))
    log(f"check mavproxy-params: {n}")

    mp.send("wp list")
    count = int(mp.expect(r"Requesting (\d+) waypoints", 10, "the mission count").group(1))
    items = []
    while len(items) < count:
        m = mp.expect(r"^(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=", 10, f"waypoint {len(items)}")
        items.append(m.groups())
    log(f"check mavproxy-wp: {count} waypoints")
    for k, (command, frame, lat, lon, alt) in enumerate(items):
        log(f"wp {k} command={command} frame={frame} lat={lat} lon={lon} alt={alt}")
    log(f"check done: mavproxy ({finder.frames} range frames read)")
    stay_up()


if __name__ == "__main__":
    main()
