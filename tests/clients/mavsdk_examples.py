"""MAVSDK's own Python examples (mission, takeoff and land, offboard position NED) against our fc.

usage: mavsdk_examples.py URL mission|takeoff_and_land|offboard

Each flow follows its MAVSDK example step by step (the same plugins, calls and order: the
mission example's pause and continue, camera and gimbal actions, and RTL after the mission;
takeoff and land's takeoff and RTL altitudes read first); the changes are only these: the
connection URL is an argument, the mission's waypoints lie a few metres from home at 5 m
instead of tens of metres at 10 m (a shorter flight), every wait is bounded (arming is retried
while the autopilot denies it), and the offboard
flow takes its first setpoint at the vehicle's own position (PX4's local origin is where the
vehicle boots; ours is the configured origin, HOME_LAT / HOME_LON, a few metres away).
Prints one JSON object: what each step returned and what telemetry showed.
"""
import asyncio
import json
import math
import os
import sys
import time

from mavsdk import Autopilot
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

out = {"steps": []}
T0 = time.monotonic()


def step(name, **kw):
    out["steps"].append(dict(kw, step=name, t=round(time.monotonic() - T0, 1)))
    print(name, kw, flush=True)


async def connect(url):
    configuration = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    mavsdk = Mavsdk(configuration)
    await mavsdk.add_any_connection(url)
    drone = None
    async for _ in mavsdk.on_new_system():
        for system in await mavsdk.get_systems():
            if await system.has_autopilot() and await system.is_connected():
                drone = system
                break
        if drone is not None:
            break
    out["autopilot_type"] = Autopilot(await drone.autopilot_type()).name
    return mavsdk, drone


async def wait_ready(telemetry):
    while True:
        health = await telemetry.health()
        if (health.is_gyrometer_calibration_ok and health.is_accelerometer_calibration_ok and
                health.is_magnetometer_calibration_ok and health.is_local_position_ok and
                health.is_global_position_ok and health.is_home_position_ok):
            break
        await asyncio.sleep(1)
    step("ready")


async def arm(action, within=90.0):
    """action.arm(), retried while the autopilot denies it (PX4's pre-arm health checks can flap
    for a while after they first pass: its GPS drift checks on a simulated receiver's noise)."""
    t_end = time.monotonic() + within
    while True:
        try:
            return await action.arm()
        except Exception as e:          # MAVSDK's ActionError: COMMAND_DENIED while unhealthy
            if "DENIED" not in str(e).upper() or time.monotonic() > t_end:
                raise
            await asyncio.sleep(2)


async def watch(telemetry):
    """Flight modes, landed states and the highest altitude, as MAVSDK reports them."""
    out["flight_modes"], out["max_rel_alt"] = [], 0.0

    async def modes():
        async for fm in telemetry.subscribe_flight_mode():
            name = FlightMode(fm).name
            if not out["flight_modes"] or out["flight_modes"][-1] != name:
                out["flight_modes"].append(name)

    async def alt():
        async for p in telemetry.subscribe_position():
            out["max_rel_alt"] = max(out["max_rel_alt"], p.relative_altitude_m)
    return [asyncio.create_task(modes()), asyncio.create_task(alt())]


def make_mission_item(latitude_deg, longitude_deg, relative_altitude_m, speed_m_s,
                      is_fly_through, gimbal_pitch_deg, gimbal_yaw_deg, camera_action):
    item = MissionItem()
    item.latitude_deg = latitude_deg
    item.longitude_deg = longitude_deg
    item.relative_altitude_m = relative_altitude_m
    item.speed_m_s = speed_m_s
    item.is_fly_through = is_fly_through
    item.gimbal_pitch_deg = gimbal_pitch_deg
    item.gimbal_yaw_deg = gimbal_yaw_deg
    item.camera_action = camera_action
    item.loiter_time_s = 0.0
    item.camera_photo_interval_s = 1.0
    item.acceptance_radius_m = 1.0
    item.yaw_deg = 0.0
    item.camera_photo_distance_m = 0.0
    item.vehicle_action = MissionItem.VehicleAction.NONE
    return item


async def mission_flow(drone):
    action, mission, telemetry = ActionAsync(drone), MissionAsync(drone), TelemetryAsync(drone)
    await wait_ready(telemetry)
    tasks = await watch(telemetry)
    lat0, lon0 = 47.397742, 8.545594          # the origin (HOME_LAT, HOME_LON); the vehicle is 3.6 m off
    dlat, dlon = 1 / 111195.0, 1 / (111195.0 * math.cos(math.radians(lat0)))   # one metre
    C = MissionItem.CameraAction
    wps = [(6, 2, 5.0, False, 20.0, 60.0, C.NONE), (9, -2, 2.0, True, 0.0, -60.0, C.TAKE_PHOTO),
           (6, -6, 5.0, True, -45.0, 0.0, C.START_VIDEO), (2, -4, 2.0, False, -90.0, 30.0, C.STOP_VIDEO),
           (4, 3, 5.0, False, -45.0, -30.0, C.START_PHOTO_INTERVAL),
           (0, 0, 5.0, False, 0.0, 0.0, C.STOP_PHOTO_INTERVAL)]
    mission_items = [make_mission_item(lat0 + n * dlat, lon0 + e * dlon, 5.0, v, ft, gp, gy, ca)
                     for n, e, v, ft, gp, gy, ca in wps]
    await mission.upload_mission(MissionPlan(mission_items))
    step("uploaded", items=len(mission_items))
    await arm(action)
    step("armed")
    want_to_pause = asyncio.Event()
    progress = []

    async def watch_progress():
        async for p in mission.subscribe_mission_progress():
            progress.append((p.current, p.total))
            if p.current >= 2:
                want_to_pause.set()
    progress_task = asyncio.create_task(watch_progress())
    await mission.start_mission()
    step("started")
    await want_to_pause.wait()
    await mission.pause_mission()
    step("paused", mode=out["flight_modes"][-1:])
    await asyncio.sleep(5)
    await mission.start_mission()
    step("continued")
    while not await mission.is_mission_finished():
        await asyncio.sleep(1)
    step("finished", progress=(await mission.mission_progress()).current)
    await action.return_to_launch()
    step("rtl")
    await asyncio.sleep(2)
    while await telemetry.armed():
        await asyncio.sleep(1)
    step("disarmed", landed_state=LandedState(await telemetry.landed_state()).name)
    progress_task.cancel()
    out["progress"] = progress
    for t in tasks:
        t.cancel()


async def takeoff_and_land_flow(drone):
    action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
    await wait_ready(telemetry)
    tasks = await watch(telemetry)
    await action.set_takeoff_altitude(4.0)
    takeoff_alt = await action.get_takeoff_altitude()
    rtl_alt = await action.get_return_to_launch_altitude()
    step("altitudes", takeoff=takeoff_alt, rtl=rtl_alt)
    await arm(action)
    step("armed")
    await action.takeoff()
    step("takeoff")

    async def settled(off, least, most):
        """The example's wait (least s), and on a loaded machine (the simulated clock behind the
        wall's) up to `most` s until off() is within 4 cm."""
        for k in range(most):
            await asyncio.sleep(1)
            if k + 1 >= least and await off() < 0.04:
                return

    async def alt_off():
        return abs((await telemetry.position()).relative_altitude_m - 4.0)

    async def below_1m():
        return 0.0 if (await telemetry.position()).relative_altitude_m > 1.0 else 1.0
    # a loaded machine: PX4 may leave the ground many wall seconds after the takeoff's ack
    await settled(below_1m, 0, 90)
    await settled(alt_off, 8, 60)          # (bounded: the simulated clock may be far behind on a loaded machine)
    pos = await telemetry.position()
    step("flying", rel_alt=round(pos.relative_altitude_m, 2))
    here = pos
    n0 = (await telemetry.position_velocity_ned()).position.north_m
    await action.goto_location(here.latitude_deg + 3 / 111195.0, here.longitude_deg,
                               here.absolute_altitude_m, 0.0)
    step("goto")

    async def goto_off():
        return abs((await telemetry.position_velocity_ned()).position.north_m - (n0 + 3.0))
    await settled(goto_off, 6, 60)
    pv = await telemetry.position_velocity_ned()
    step("at_goto", ned=[round(pv.position.north_m, 2), round(pv.position.east_m, 2), round(pv.position.down_m, 2)])
    await action.hold()
    step("hold")
    await action.land()
    step("land")
    while await telemetry.armed():
        await asyncio.sleep(1)
    step("disarmed", in_air=await telemetry.in_air())
    for t in tasks:
        t.cancel()


async def offboard_flow(drone):
    action, offboard, telemetry = ActionAsync(drone), OffboardAsync(drone), TelemetryAsync(drone)
    await wait_ready(telemetry)
    tasks = await watch(telemetry)
    pv = await telemetry.position_velocity_ned()
    n0, e0 = pv.position.north_m, pv.position.east_m
    await arm(action)
    step("armed")
    await offboard.set_position_ned(PositionNedYaw(n0, e0, 0.0, 0.0))
    await offboard.start()
    step("offboard", active=await offboard.is_active())
    positions = {}
    for name, (dn, de, d, yaw, wait) in {"up": (0, 0, -5.0, 0.0, 10), "north": (5, 0, -5.0, 90.0, 10),
                                          "east": (5, 10, -5.0, 90.0, 15), "low": (0, 10, -1.0, 180.0, 10)}.items():
        await offboard.set_position_ned(PositionNedYaw(n0 + dn, e0 + de, d, yaw))
        # the example's wait, and on a loaded machine (the simulated clock behind the wall's)
        # up to six times as long until the vehicle has settled within 3 cm of the setpoint
        for k in range(6 * wait):
            await asyncio.sleep(1)
            if os.environ.get("TRACE"):
                print(name, k, (await telemetry.attitude_euler()).yaw_deg, flush=True)
            p = (await telemetry.position_velocity_ned()).position
            off = max(abs(p.north_m - n0 - dn), abs(p.east_m - e0 - de), abs(p.down_m - d))
            if k + 1 >= wait and off < 0.03:
                break
        att = await telemetry.attitude_euler()
        positions[name] = [round(p.north_m - n0, 2), round(p.east_m - e0, 2), round(p.down_m, 2),
                           round(att.yaw_deg, 1)]
    step("positions", **positions)
    await offboard.stop()
    step("stopped", active=await offboard.is_active())
    await asyncio.sleep(2)
    await action.land()
    while await telemetry.armed():
        await asyncio.sleep(1)
    step("disarmed")
    for t in tasks:
        t.cancel()


async def runner(url, flow):
    try:
        _, drone = await asyncio.wait_for(connect(url), 30)
        await asyncio.wait_for({"mission": mission_flow, "takeoff_and_land": takeoff_and_land_flow,
                                "offboard": offboard_flow}[flow](drone), 600)
    except Exception as e:  # report what failed; the test decides
        out["error"] = f"{type(e).__name__}: {e}"
    print(json.dumps(out), flush=True)
    os._exit(0)   # native threads must not keep the process alive


if __name__ == "__main__":
    asyncio.run(runner(sys.argv[1], sys.argv[2]))
