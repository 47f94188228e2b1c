"""MAVSDK-Python 4.x (native binding) as a ground station against our fc.

usage: mavsdk_gcs.py URL [FLOAT_PARAM=V INT_PARAM=V]    e.g. udpin://127.0.0.1:14550
(default Z_K1=12.0 CTRL_TYPE=1, two of our FC's parameters; another autopilot's may be named).
Prints one JSON object with what each step returned; exits by itself (every await bounded).
"""
import asyncio
import json
import os
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

T = 20.0
out = {}


async def first(gen_factory, n=1):
    got = []
    agen = gen_factory()
    try:
        async for x in agen:
            got.append(x)
            if len(got) >= n:
                break
    finally:
        await agen.aclose()
    return got


async def main(url, fparam, iparam):
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await asyncio.wait_for(sdk.add_any_connection(url), T)
    drone = await sdk.first_autopilot(timeout_s=15.0)
    out["connected"] = drone is not None
    if drone is None:
        return
    param = ParamAsync(drone)
    allp = await asyncio.wait_for(param.get_all_params(), 30)
    out["int_params"] = len(allp.int_params)
    out["float_params"] = len(allp.float_params)
    await asyncio.wait_for(param.set_param_float(fparam[0], fparam[1]), T)
    out[fparam[0]] = await asyncio.wait_for(param.get_param_float(fparam[0]), T)
    await asyncio.wait_for(param.set_param_int(iparam[0], iparam[1]), T)
    out[iparam[0]] = await asyncio.wait_for(param.get_param_int(iparam[0]), T)
    tel = TelemetryAsync(drone)
    pv = await asyncio.wait_for(first(tel.subscribe_position_velocity_ned, 3), T)
    out["position_ned"] = [pv[-1].position.north_m, pv[-1].position.east_m, pv[-1].position.down_m]
    att = await asyncio.wait_for(first(tel.subscribe_attitude_euler, 3), T)
    out["attitude_samples"] = len(att)
    out["landed_state"] = int((await asyncio.wait_for(first(tel.subscribe_landed_state), T))[0])
    mr = MissionRawAsync(drone)
    items = [MissionItem(seq=0, frame=2, command=31010, current=1, autocontinue=1, param1=0.5,
                         param2=1.0, param3=1.0, param4=0.0, x=0, y=0, z=0.0, mission_type=0)]
    for i, (n, e, d) in enumerate([(0.0, 0.0, -1.0), (0.5, 0.0, -1.0), (1.0, 0.5, -1.0),
                                   (1.0, 1.0, -1.0)], start=1):
        items.append(MissionItem(seq=i, frame=1, command=16, current=0, autocontinue=1, param1=0.0,
                                 param2=0.0, param3=0.0, param4=0.0, x=int(n * 1e4), y=int(e * 1e4),
                                 z=d, mission_type=0))
    try:
        await asyncio.wait_for(mr.upload_mission(items), 30)
        back = await asyncio.wait_for(mr.download_mission(), 30)
        out["mission_round_trip"] = [(b.command, b.frame, b.x, b.y) for b in back] == \
            [(a.command, a.frame, a.x, a.y) for a in items]
    except Exception as e:      # said, and the flow goes on (arm, disarm)
        out["mission_error"] = f"{type(e).__name__}: {e}"
    act = ActionAsync(drone)
    t_end = asyncio.get_running_loop().time() + 90.0
    while True:         # retried while denied: PX4's pre-arm health can flap after first passing
        try:
            await asyncio.wait_for(act.arm(), T)
            break
        except Exception as e:          # MAVSDK's ActionError: COMMAND_DENIED while unhealthy
            if "DENIED" not in str(e).upper() or asyncio.get_running_loop().time() > t_end:
                raise
            await asyncio.sleep(2)
    await asyncio.sleep(1.5)
    out["armed_after_arm"] = (await asyncio.wait_for(first(tel.subscribe_armed), T))[0]
    await asyncio.wait_for(act.disarm(), T)
    await asyncio.sleep(1.5)
    out["armed_after_disarm"] = (await asyncio.wait_for(first(tel.subscribe_armed), T))[0]


async def runner(url, fparam=("Z_K1", 12.0), iparam=("CTRL_TYPE", 1)):
    try:
        await asyncio.wait_for(main(url, fparam, iparam), 600)
    except Exception as e:  # report what failed; the test decides
        out["error"] = f"{type(e).__name__}: {e}"
    print(json.dumps(out), flush=True)
    os._exit(0)   # native threads must not keep the process alive

def _assign(text, kind):
    name, value = text.split("=", 1)
    return name, kind(value)


if len(sys.argv) > 2:
    asyncio.run(runner(sys.argv[1], _assign(sys.argv[2], float), _assign(sys.argv[3], int)))
else:
    asyncio.run(runner(sys.argv[1]))
