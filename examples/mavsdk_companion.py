#!/usr/bin/env python3
"""A sense-and-avoid companion computer on MAVSDK (the `mavsdk` 4.x package).

It reads an Opti-Logic RS400 laser range finder on a serial port, downloads the
autopilot's mission, flies it in offboard mode and steps around an obstacle the
range finder sees ahead: a simple, reactive avoider.

    python3 mavsdk_companion.py /dev/ttyUSB0 9600 udpout:127.0.0.1:14540 \
        [--control velocity-ned|velocity-body|attitude-rate]

Nothing here knows about a simulator: on skybench the same program is started
as the flight software, `--fsw "python3 mavsdk_companion.py {rs400} {baud} {mavlink}"`.

How it avoids: when the range drops below --detect-m it places the obstacle
where the beam hit (own position + range along the heading), and flies to a
bypass point --clearance-m to the side of it; once the obstacle is abeam it
goes back to the mission waypoint. Three ways of commanding the autopilot:

- velocity-ned:  Offboard.set_velocity_ned (course and climb as a NED velocity)
- velocity-body: Offboard.set_velocity_body (forward speed, yaw rate toward the course)
- attitude-rate: Offboard.set_attitude_rate (body yaw rate toward the course,
                 pitch rate for the altitude, thrust for the speed)
"""

import argparse
import asyncio
import math
import re
import sys
import threading
import time

import serial
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionError
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.offboard import (
    AttitudeRate,
    OffboardAsync,
    OffboardError,
    VelocityBodyYawspeed,
    VelocityNedYaw,
)
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

# Metres per degree of latitude (WGS-84 mean); enough for a few kilometres.
M_PER_DEG = 111_320.0
UNIT_M = {"M": 1.0, "F": 0.3048, "Y": 0.9144}
FRAME = re.compile(rb"DIST:\s*([0-9.]+|-+\.-+)\s*([MFY])")


def log(*args):
    print(*args, flush=True)


class RangeFinder:
    """The RS400 on its serial line: `DIST:0123.45M` frames, newest kept."""

    def __init__(self, port, baud):
        self.port = serial.Serial(port, baudrate=baud, timeout=0.2)
        self.range_m = None  # None: no target in the last frame
        self.stamp = 0.0  # time.monotonic() of the last frame
        self.frames = 0
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        while True:
            line = self.port.readline()
            m = FRAME.search(line)
            if not m:
                continue
            value, unit = m.groups()
            self.range_m = None if value.startswith(b"-") else float(value) * UNIT_M[unit.decode()]
            self.stamp = time.monotonic()
            self.frames += 1

    def fresh_range(self, max_age_s=0.5):
        """The last range, if the last frame is recent and saw a target."""
        if time.monotonic() - self.stamp > max_age_s:
            return None
        return self.range_m


class Vehicle:
    """Latest telemetry, kept by MAVSDK subscriptions."""

    def __init__(self):
        self.position = None
        self.yaw_deg = None
        self.velocity = None

    async def follow(self, telemetry):
        async def position():
            async for p in telemetry.subscribe_position():
                self.position = p

        async def attitude():
            async for a in telemetry.subscribe_attitude_euler():
                self.yaw_deg = a.yaw_deg

        async def velocity():
            async for v in telemetry.subscribe_velocity_ned():
                self.velocity = v

        return [asyncio.create_task(f()) for f in (position, attitude, velocity)]


async def download_waypoints(system):
    """The mission as (lat, lon, altitude, relative?, acceptance radius) tuples."""
    try:
        plan = await MissionAsync(system).download_mission()
        log(f"mission: {len(plan.mission_items)} items (Mission plugin)")
        return [
            (i.latitude_deg, i.longitude_deg, i.relative_altitude_m, True, i.acceptance_radius_m)
            for i in plan.mission_items
        ]
    except MissionError as e:
        # The Mission plugin takes relative-altitude waypoints only; MissionRaw takes any.
        log(f"mission: Mission plugin failed ({e}); using MissionRaw")
    items = await MissionRawAsync(system).download_mission()
    waypoints = []
    for i in items:
        if i.command != 16:  # MAV_CMD_NAV_WAYPOINT
            continue
        relative = i.frame in (3, 6)  # GLOBAL_RELATIVE_ALT(_INT)
        radius = i.param2 if i.param2 > 0 else 15.0
        waypoints.append((i.x / 1e7, i.y / 1e7, i.z, relative, radius))
    log(f"mission: {len(waypoints)} waypoints (MissionRaw)")
    return waypoints


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


class Avoider:
    """Course to the mission waypoint, or around an obstacle the range finder saw."""

    def __init__(self, waypoints, origin, detect_m, clearance_m):
        lat0, lon0 = origin
        self.cos0 = math.cos(math.radians(lat0))
        self.origin = origin
        self.waypoints = [(self.local(w[0], w[1]), w[2], w[3], w[4]) for w in waypoints]
        self.current = 0
        self.detect_m = detect_m
        self.clearance_m = clearance_m
        self.obstacle = None  # (north, east) of the obstacle being bypassed
        self.bypass = None  # the point beside it we fly to
        self.detect_dir = None

    def local(self, lat, lon):
        return ((lat - self.origin[0]) * M_PER_DEG, (lon - self.origin[1]) * M_PER_DEG * self.cos0)

    def target(self, pos, yaw_deg, range_m):
        """(north, east) to fly toward, the waypoint's altitude and relative flag, or None at the end."""
        while self.current < len(self.waypoints):
            (n, e), alt, rel, radius = self.waypoints[self.current]
            if math.hypot(n - pos[0], e - pos[1]) > radius:
                break
            log(f"waypoint {self.current} reached at ({pos[0]:.0f}, {pos[1]:.0f})")
            self.current += 1
        if self.current >= len(self.waypoints):
            return None
        wp, alt, rel, _ = self.waypoints[self.current]
        if range_m is not None and range_m < self.detect_m and self.obstacle is None:
            yaw = math.radians(yaw_deg)
            u = (math.cos(yaw), math.sin(yaw))
            self.obstacle = (pos[0] + range_m * u[0], pos[1] + range_m * u[1])
            self.detect_dir = u
            # Pass on the side of the waypoint (right if it lies straight behind the obstacle).
            to_wp = (wp[0] - self.obstacle[0], wp[1] - self.obstacle[1])
            side = -1.0 if u[0] * to_wp[1] - u[1] * to_wp[0] < -1e-6 else 1.0
            right = (-u[1] * side, u[0] * side)
            self.bypass = (
                self.obstacle[0] + self.clearance_m * right[0],
                self.obstacle[1] + self.clearance_m * right[1],
            )
            log(
                f"obstacle at {range_m:.1f} m: at ({self.obstacle[0]:.0f}, {self.obstacle[1]:.0f}),"
                f" bypassing by ({self.bypass[0]:.0f}, {self.bypass[1]:.0f})"
            )
        if self.obstacle is not None:
            ahead = (self.obstacle[0] - pos[0]) * self.detect_dir[0] + (self.obstacle[1] - pos[1]) * self.detect_dir[1]
            if ahead > 0.0:
                return self.bypass, alt, rel
            log(f"obstacle abeam at ({pos[0]:.0f}, {pos[1]:.0f}): back to waypoint {self.current}")
            self.obstacle = None
        return wp, alt, rel


def setpoint(control, course_deg, yaw_deg, speed, climb_err_m, speed_err):
    """The offboard setpoint of the chosen form for a course, speed and altitude error."""
    down = max(-3.0, min(3.0, -0.4 * climb_err_m))
    turn = max(-18.0, min(18.0, 1.0 * wrap_deg(course_deg - yaw_deg)))
    if control == "velocity-ned":
        c = math.radians(course_deg)
        return VelocityNedYaw(speed * math.cos(c), speed * math.sin(c), down, course_deg)
    if control == "velocity-body":
        return VelocityBodyYawspeed(speed, 0.0, down, turn)
    # attitude-rate: body rates and thrust; pitch up to climb, thrust around cruise.
    pitch_rate = max(-5.0, min(5.0, 0.5 * climb_err_m))
    thrust = max(0.0, min(1.0, 0.5 + 0.05 * speed_err))
    return AttitudeRate(0.0, pitch_rate, turn, thrust)


async def send(offboard, control, sp):
    if control == "velocity-ned":
        await offboard.set_velocity_ned(sp)
    elif control == "velocity-body":
        await offboard.set_velocity_body(sp)
    else:
        await offboard.set_attitude_rate(sp)


async def run(args):
    url = args.mavlink if "://" in args.mavlink else args.mavlink.replace(":", "://", 1)
    finder = RangeFinder(args.rs400, args.baud)
    log(f"rs400: {args.rs400} at {args.baud} baud; mavlink: {url}; control: {args.control}")

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
    await mavsdk.add_any_connection(url)
    log("waiting for the autopilot...")
    drone = await mavsdk.first_autopilot(timeout_s=args.connect_timeout)
    if drone is None:
        log("no autopilot found")
        return 1
    log(f"autopilot found: system {await drone.get_system_id()}")

    telemetry = TelemetryAsync(drone)
    offboard = OffboardAsync(drone)
    vehicle = Vehicle()
    tasks = await vehicle.follow(telemetry)

    log("waiting for a global position estimate and home...")
    deadline = time.monotonic() + args.health_timeout
    while True:
        health = await telemetry.health()
        if health.is_global_position_ok and health.is_home_position_ok:
            log("vehicle health: global position and home OK")
            break
        if time.monotonic() > deadline:
            log(f"vehicle not ready after {args.health_timeout:.0f} s: {health}")
            return 1
        await asyncio.sleep(0.2)
    while vehicle.position is None or vehicle.yaw_deg is None or vehicle.velocity is None:
        await asyncio.sleep(0.05)

    waypoints = await download_waypoints(drone)
    if not waypoints:
        log("the mission has no waypoints")
        return 1
    p = vehicle.position
    avoider = Avoider(waypoints, (p.latitude_deg, p.longitude_deg), args.detect_m, args.clearance_m)
    speed = args.speed or math.hypot(vehicle.velocity.north_m_s, vehicle.velocity.east_m_s)
    log(f"cruise speed {speed:.1f} m/s")

    # Offboard needs a setpoint before it starts (MAVSDK's offboard examples do the same).
    await send(offboard, args.control, setpoint(args.control, vehicle.yaw_deg, vehicle.yaw_deg, speed, 0.0, 0.0))
    try:
        await offboard.start()
    except OffboardError as e:
        log(f"starting offboard failed: {e}")
        return 1
    log("offboard started")

    last_log, done = 0.0, None
    while True:
        p, v = vehicle.position, vehicle.velocity
        pos = avoider.local(p.latitude_deg, p.longitude_deg)
        r = finder.fresh_range()
        goal = avoider.target(pos, vehicle.yaw_deg, r)
        if goal is None:
            # Past the last waypoint: keep the last course and altitude, as a mission's end would.
            if not done:
                log("mission done: holding the last course")
                done = (vehicle.yaw_deg, p.relative_altitude_m)
            course, alt_err = done[0], done[1] - p.relative_altitude_m
        else:
            (n, e), alt, rel = goal
            course = math.degrees(math.atan2(e - pos[1], n - pos[0]))
            alt_err = alt - (p.relative_altitude_m if rel else p.absolute_altitude_m)
        ground = math.hypot(v.north_m_s, v.east_m_s)
        await send(offboard, args.control, setpoint(args.control, course, vehicle.yaw_deg, speed, alt_err, speed - ground))
        now = time.monotonic()
        if now - last_log >= 1.0:
            last_log = now
            rng = "none" if r is None else f"{r:.1f}"
            log(
                f"pos ({pos[0]:.0f}, {pos[1]:.0f}) alt {p.relative_altitude_m:.1f} yaw {vehicle.yaw_deg:.0f}"
                f" course {course:.0f} range {rng} frames {finder.frames}"
            )
        await asyncio.sleep(1.0 / args.rate_hz)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rs400", help="serial port of the range finder")
    ap.add_argument("baud", type=int, help="its baud")
    ap.add_argument("mavlink", help="the autopilot: udpout:HOST:PORT, udpin:HOST:PORT, serial:DEV:BAUD or a MAVSDK URL")
    ap.add_argument("--control", choices=["velocity-ned", "velocity-body", "attitude-rate"], default="velocity-ned")
    ap.add_argument("--detect-m", type=float, default=250.0, help="range that starts an avoidance (m)")
    ap.add_argument("--clearance-m", type=float, default=60.0, help="how far beside the obstacle to pass (m)")
    ap.add_argument("--speed", type=float, default=0.0, help="cruise speed (m/s; default: the speed when offboard starts)")
    ap.add_argument("--rate-hz", type=float, default=20.0, help="setpoint rate")
    ap.add_argument("--connect-timeout", type=float, default=10.0)
    ap.add_argument("--health-timeout", type=float, default=10.0)
    sys.exit(asyncio.run(run(ap.parse_args())))


if __name__ == "__main__":
    main()
