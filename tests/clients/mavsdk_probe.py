#!/usr/bin/env python3
"""MAVSDK (the `mavsdk` 4.x package, asyncio API) against an autopilot: one
check per run, written the way MAVSDK's own examples are.

    mavsdk_probe.py CHECK RS400 BAUD MAVLINK

CHECK is one of:
  mission  download the mission (Mission and MissionRaw), upload it with one
           more waypoint, read it back
  health   wait for Telemetry.health_all_ok and print every health field
  hold     Action.hold, then watch the vehicle loiter
  rtl      Action.return_to_launch, then watch it head home
  goto     Action.goto_location to a point 400 m east, 200 m south of here
  param    Param: list all, get one, set it, read it back (--param NAME)

Each prints `check CHECK: ...` lines; a failed check prints `FAIL: ...` and
exits 1. After its checks the program stays connected until it is stopped.
"""

import asyncio
import math
import time

from common import RangeFinder, fail, local_m, log, mavsdk_url, parser, stay_up_async
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionError, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync, MissionRawError
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def connect(address):
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await mavsdk.add_any_connection(mavsdk_url(address))
    log("waiting for the autopilot...")
    drone = await mavsdk.first_autopilot(timeout_s=10.0)
    if drone is None:
        fail("no autopilot found within 10 s")
    log(f"autopilot found: system {await drone.get_system_id()}, autopilot {(await drone.autopilot_type()).name}")
    return mavsdk, drone


def describe(item):
    return (
        f"lat={item.latitude_deg:.7f} lon={item.longitude_deg:.7f} rel_alt={item.relative_altitude_m:.2f}"
        f" radius={item.acceptance_radius_m:.1f}"
    )


async def check_mission(drone):
    mission = MissionAsync(drone)
    try:
        plan = await mission.download_mission()
    except MissionError as e:
        fail(f"Mission.download_mission: {e}")
    items = plan.mission_items
    log(f"check mission-download: {len(items)} items")
    for k, it in enumerate(items):
        log(f"item {k} {describe(it)}")
    try:
        raw = await MissionRawAsync(drone).download_mission()
    except MissionRawError as e:
        fail(f"MissionRaw.download_mission: {e}")
    log(f"check mission-raw: {len(raw)} items")
    for it in raw:
        log(f"raw {it.seq} frame={it.frame} command={it.command} x={it.x} y={it.y} z={it.z:.2f}")
    if not items:
        fail("the mission is empty")

    # Upload it back with one more waypoint 300 m beyond the last one, along the last leg.
    last = items[-1]
    prev = items[-2] if len(items) > 1 else None
    dlat, dlon = (last.latitude_deg - prev.latitude_deg, last.longitude_deg - prev.longitude_deg) if prev else (1e-3, 0.0)
    norm = math.hypot(dlat, dlon * math.cos(math.radians(last.latitude_deg))) * 111_320.0
    extra = MissionItem()
    extra.latitude_deg = last.latitude_deg + dlat * 300.0 / norm
    extra.longitude_deg = last.longitude_deg + dlon * 300.0 / norm
    extra.relative_altitude_m = last.relative_altitude_m + 10.0
    extra.speed_m_s = float("nan")
    extra.is_fly_through = True
    extra.gimbal_pitch_deg = float("nan")
    extra.gimbal_yaw_deg = float("nan")
    extra.camera_action = MissionItem.CameraAction.NONE
    extra.loiter_time_s = float("nan")
    extra.camera_photo_interval_s = 1.0
    extra.acceptance_radius_m = 20.0
    extra.yaw_deg = float("nan")
    extra.camera_photo_distance_m = float("nan")
    extra.vehicle_action = MissionItem.VehicleAction.NONE
    uploaded = list(items) + [extra]
    try:
        await mission.upload_mission(MissionPlan(uploaded))
    except MissionError as e:
        fail(f"Mission.upload_mission: {e}")
    log(f"check mission-upload: {len(uploaded)} items uploaded")
    back = (await mission.download_mission()).mission_items
    for k, it in enumerate(back):
        log(f"back {k} {describe(it)}")
    if len(back) != len(uploaded):
        fail(f"read back {len(back)} items, uploaded {len(uploaded)}")
    for k, (a, b) in enumerate(zip(uploaded, back)):
        same = (
            abs(a.latitude_deg - b.latitude_deg) < 1e-6
            and abs(a.longitude_deg - b.longitude_deg) < 1e-6
            and abs(a.relative_altitude_m - b.relative_altitude_m) < 0.1
        )
        if not same:
            fail(f"item {k} read back as {describe(b)}, uploaded {describe(a)}")
    log(f"check mission-readback: {len(back)} items equal")


HEALTH_FIELDS = (
    "is_gyrometer_calibration_ok",
    "is_accelerometer_calibration_ok",
    "is_magnetometer_calibration_ok",
    "is_local_position_ok",
    "is_global_position_ok",
    "is_home_position_ok",
    "is_armable",
)


async def check_health(drone):
    telemetry = TelemetryAsync(drone)
    deadline = time.monotonic() + 10.0
    ok = False
    while time.monotonic() < deadline:
        ok = await telemetry.health_all_ok()
        if ok:
            break
        await asyncio.sleep(0.25)
    health = await telemetry.health()
    for f in HEALTH_FIELDS:
        log(f"health {f}={getattr(health, f)}")
    if not ok:
        fail("Telemetry.health_all_ok stayed False for 10 s")
    home = await telemetry.home()
    log(f"check health: all ok; home lat={home.latitude_deg:.7f} lon={home.longitude_deg:.7f} alt={home.absolute_altitude_m:.1f}")


async def track(telemetry, seconds, reference):
    """Watch the vehicle for `seconds`: distances from `reference` (lat, lon) and the heading swept."""
    start = time.monotonic()
    distances, swept, prev = [], 0.0, None
    async for p in telemetry.subscribe_position():
        yaw = (await telemetry.attitude_euler()).yaw_deg
        if prev is not None:
            swept += (yaw - prev + 540.0) % 360.0 - 180.0
        prev = yaw
        n, e = local_m(reference, p.latitude_deg, p.longitude_deg)
        distances.append(math.hypot(n, e))
        if time.monotonic() - start >= seconds:
            break
    return distances, swept


async def wait_mode(telemetry, want, seconds=5.0):
    deadline = time.monotonic() + seconds
    mode = None
    while time.monotonic() < deadline:
        mode = await telemetry.flight_mode()
        if mode.name == want:
            return mode
        await asyncio.sleep(0.1)
    fail(f"flight mode is {mode.name if mode is not None else '?'} {seconds:.0f} s after the command, expected {want}")


async def check_hold(drone):
    telemetry, action = TelemetryAsync(drone), ActionAsync(drone)
    await asyncio.sleep(3.0)  # let it fly the mission for a moment
    p = await telemetry.position()
    try:
        await action.hold()
    except ActionError as e:
        fail(f"Action.hold: {e}")
    await wait_mode(telemetry, "HOLD")
    log("check hold: mode HOLD")
    distances, swept = await track(telemetry, 20.0, (p.latitude_deg, p.longitude_deg))
    log(f"check hold-track: max distance {max(distances):.0f} m from the hold point, heading swept {swept:.0f} deg in 20 s")


async def check_rtl(drone):
    telemetry, action = TelemetryAsync(drone), ActionAsync(drone)
    await asyncio.sleep(3.0)
    home = await telemetry.home()
    try:
        await action.return_to_launch()
    except ActionError as e:
        fail(f"Action.return_to_launch: {e}")
    await wait_mode(telemetry, "RETURN_TO_LAUNCH")
    log("check rtl: mode RETURN_TO_LAUNCH")
    distances, _ = await track(telemetry, 20.0, (home.latitude_deg, home.longitude_deg))
    log(f"check rtl-track: distance to home {distances[0]:.0f} m -> {distances[-1]:.0f} m in 20 s (min {min(distances):.0f} m)")


async def check_goto(drone):
    telemetry, action = TelemetryAsync(drone), ActionAsync(drone)
    await asyncio.sleep(3.0)
    p = await telemetry.position()
    lat = p.latitude_deg - 200.0 / 111_320.0
    lon = p.longitude_deg + 400.0 / (111_320.0 * math.cos(math.radians(p.latitude_deg)))
    try:
        await action.goto_location(lat, lon, p.absolute_altitude_m, float("nan"))
    except ActionError as e:
        fail(f"Action.goto_location: {e}")
    log(f"check goto: going to lat={lat:.7f} lon={lon:.7f} alt={p.absolute_altitude_m:.1f}")
    distances, _ = await track(telemetry, 35.0, (lat, lon))
    log(f"check goto-track: distance to the point {distances[0]:.0f} m -> min {min(distances):.0f} m in 35 s")


async def check_param(drone, name):
    param = ParamAsync(drone)
    try:
        every = await param.get_all_params()
    except ParamError as e:
        fail(f"Param.get_all_params: {e}")
    names = [p.name for p in every.int_params] + [p.name for p in every.float_params]
    log(f"check param-list: {len(names)} params ({len(every.int_params)} int, {len(every.float_params)} float)")
    for p in every.float_params:
        log(f"param {p.name}={p.value}")
    for p in every.int_params:
        log(f"param {p.name}={p.value}")
    try:
        value = await param.get_param_float(name)
    except ParamError as e:
        fail(f"Param.get_param_float({name}): {e}")
    new = round(value + 0.5, 3)
    try:
        await param.set_param_float(name, new)
    except ParamError as e:
        fail(f"Param.set_param_float({name}, {new}): {e}")
    back = await param.get_param_float(name)
    log(f"check param-set: {name} {value} -> set {new} -> read {back}")
    if abs(back - new) > 1e-4:
        fail(f"{name} read back {back} after setting {new}")


async def main():
    checks = ["mission", "health", "hold", "rtl", "goto", "param"]
    ap = parser(__doc__.splitlines()[0], first=("check", {"choices": checks}))
    ap.add_argument("--param", default="COM_OF_LOSS_T", help="the parameter the param check sets")
    args = ap.parse_args()
    finder = RangeFinder(args.rs400, args.baud)
    _mavsdk, drone = await connect(args.mavlink)
    if args.check == "mission":
        await check_mission(drone)
    elif args.check == "health":
        await check_health(drone)
    elif args.check == "hold":
        await check_hold(drone)
    elif args.check == "rtl":
        await check_rtl(drone)
    elif args.check == "goto":
        await check_goto(drone)
    else:
        await check_param(drone, args.param)
    log(f"check done: {args.check} ({finder.frames} range frames read)")
    await stay_up_async()


if __name__ == "__main__":
    asyncio.run(main())
