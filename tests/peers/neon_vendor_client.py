"""The vendor's own Neon client (pupil-labs-realtime-api, async API) against an address:
status over REST, then gaze and scene frames over RTSP, both stamped from RTCP sender
reports. Prints one JSON object: status fields, gaze and frame timestamps, and the index
each frame has stamped on it (the simulator's `--stamp` blocks), so the caller can check
that frames and gaze carry matching times.

usage: neon_vendor_client.py ADDRESS PORT SECONDS
"""
import asyncio
import json
import sys

from pupil_labs.realtime_api import Device
from pupil_labs.realtime_api.streaming import receive_gaze_data, receive_video_frames


def read_stamp(bgr):
    # Mirrors sim::glasses::producers::read_index: 20 bits after a white/black guard pair.
    h, w, _ = bgr.shape
    c = max(8, min(24, w // 24))

    def bit(i):
        x, y = c // 2 + i * c + c // 2, c
        return int(bgr[y, x].astype(int).sum()) // 3 > 128

    if not bit(0) or bit(1):
        return None
    return sum(1 << b for b in range(20) if bit(2 + b))


async def main(address, port, seconds):
    out = {}
    async with Device(address, port) as device:
        status = await device.get_status()
        out["phone"] = status.phone.device_name
        out["battery"] = status.phone.battery_level
        out["hardware_version"] = status.hardware.version
        gaze_s = status.direct_gaze_sensor()
        world_s = status.direct_world_sensor()
        out["gaze_url"] = gaze_s.url
        out["world_url"] = world_s.url
    gaze, frames = [], []

    async def take_gaze():
        async for g in receive_gaze_data(gaze_s.url):
            gaze.append([g.timestamp_unix_seconds, g.x, g.y, bool(g.worn)])

    async def take_frames():
        async for f in receive_video_frames(world_s.url):
            frames.append([f.timestamp_unix_seconds, read_stamp(f.bgr_buffer())])

    tasks = [asyncio.create_task(take_gaze()), asyncio.create_task(take_frames())]
    await asyncio.sleep(seconds)
    for t in tasks:
        t.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    out["gaze"] = gaze
    out["frames"] = frames
    print(json.dumps(out))


asyncio.run(main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
