"""An RTSP server that is not dgui's: GStreamer's gst-rtsp-server (Debian
gir1.2-gst-rtsp-server-1.0) serving H.264 test video at rtsp://ADDR:PORT/live/scene, the
Tobii Pro Glasses 2 scene-camera path. usage: gst_rtsp_server.py ADDR PORT WIDTH HEIGHT"""

import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402

addr, port, width, height = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
Gst.init(None)
server = GstRtspServer.RTSPServer()
server.set_address(addr)
server.set_service(port)
factory = GstRtspServer.RTSPMediaFactory()
factory.set_launch(
    f"( videotestsrc is-live=true pattern=ball ! video/x-raw,width={width},height={height},framerate=25/1 "
    "! x264enc tune=zerolatency speed-preset=ultrafast key-int-max=25 "
    "! rtph264pay name=pay0 pt=96 config-interval=1 )"
)
factory.set_shared(True)
server.get_mount_points().add_factory("/live/scene", factory)
if server.attach(None) == 0:
    sys.exit(f"cannot serve on {addr}:{port}")
print(f"serving rtsp://{addr}:{port}/live/scene", flush=True)
GLib.MainLoop().run()
