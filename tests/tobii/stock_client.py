"""The stock PyPI client `tobiiglassesctrl` against a pair of glasses (real or simulated):
connect (it waits for sys_status "ok"), status and battery, live data (gaze, pts, vts),
gaze rate, and a full calibration. Prints one JSON line with what it saw."""

import json
import logging
import sys
import time

from tobiiglassesctrl import TobiiGlassesController

address = sys.argv[1]
t = TobiiGlassesController(address, video_scene=True, timeout=5)
logging.getLogger().setLevel(logging.WARNING)
seen = {"status": t.get_status()["sys_status"], "battery": t.get_battery_status()}
seen["storage"] = t.get_storage_status()
seen["et_frequencies"] = t.get_et_frequencies()
t.start_streaming()
deadline = time.monotonic() + 15
while time.monotonic() < deadline:
    d = t.get_data()
    if d["gp"]["ts"] > 0 and d["pts"]["ts"] > 0 and d["vts"]["ts"] > 0:
        break
    time.sleep(0.1)
d = t.get_data()
# The client asks for scene video (its own keep-alive, key "<uuid>_video") but leaves the
# socket to the application: read some of what arrives there.
video = [t.video_socket.recvfrom(2048)[0] for _ in range(20)]
seen["video_datagrams"] = len(video)
seen["video_ts_packets_ok"] = all(len(v) % 188 == 0 and v[0::188] == b"G" * (len(v) // 188) for v in video)
seen["gp"] = d["gp"]
seen["pts"] = d["pts"]
seen["vts"] = d["vts"]
seen["pc_left"] = d["left_eye"]["pc"]
t.set_et_freq_100()
seen["et_freq_after_set"] = t.get_et_freq()
t.set_et_freq_50()
project = t.create_project("stock-client")
participant = t.create_participant(project, "someone")
calibration = t.create_calibration(project, participant)
t.start_calibration(calibration)
seen["calibrated"] = t.wait_until_calibration_is_done(calibration)
seen["project_listed"] = t.get_project_id("stock-client") == project
t.stop_streaming()
t.close()
print(json.dumps(seen))
