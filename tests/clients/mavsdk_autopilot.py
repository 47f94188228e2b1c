"""A reference autopilot that is not ours: MAVSDK-Python 4.x server components.

usage: mavsdk_autopilot.py URL SECONDS    e.g. udpout://127.0.0.1:14550 30
Offers two parameters (TEST_F float 1.5, TEST_I int 3) and accepts missions; prints one JSON line
per event (param changes, incoming missions) and exits after SECONDS.
"""
import asyncio
import json
import os
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.mission_raw_server import MissionRawServerAsync
from mavsdk.asyncio.plugins.param_server import ParamServerAsync


def say(**kw):
    print(json.dumps(kw), flush=True)


async def watch_missions(ms):
    async for result in ms.subscribe_incoming_mission():
        plan = result[1] if isinstance(result, tuple) else result
        items = getattr(plan, "mission_items", plan)
        say(event="mission", count=len(items), commands=[it.command for it in items])


async def watch_params(ps):
    async def floats():
        async for p in ps.subscribe_changed_param_float():
            say(event="param", name=p.name, value=p.value)

    async def ints():
        async for p in ps.subscribe_changed_param_int():
            say(event="param", name=p.name, value=p.value)
    await asyncio.gather(floats(), ints())


async def main(url, seconds):
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    sc = await sdk.server_component()
    ps = ParamServerAsync(sc)
    ms = MissionRawServerAsync(sc)
    # subscribe first, connect last: a change that comes early is not missed
    tasks = [asyncio.ensure_future(watch_missions(ms)), asyncio.ensure_future(watch_params(ps))]
    await asyncio.sleep(0.3)
    await ps.provide_param_float("TEST_F", 1.5)
    await ps.provide_param_int("TEST_I", 3)
    await sdk.add_any_connection(url)
    say(event="ready")
    await asyncio.sleep(seconds)
    for t in tasks:
        t.cancel()


async def runner():
    try:
        await asyncio.wait_for(main(sys.argv[1], float(sys.argv[2])), float(sys.argv[2]) + 20)
    except Exception as e:
        say(event="error", error=f"{type(e).__name__}: {e}")
    os._exit(0)

asyncio.run(runner())
