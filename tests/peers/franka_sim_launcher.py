"""Starts franka-sim (PyPI 1.1.7) on one loopback address, offline.

franka-sim binds 0.0.0.0 and sends its state datagrams from an unbound socket (so from
whatever source address the kernel picks); a robot on a loopback alias must send from
its own address, or a client that checks the sender (dgui does, as libfranka's
network layer answers only the robot) drops them. This launcher passes the address as
the server's host and binds the state socket to it.

Its MuJoCo backend fetches an FR3 model from the internet on first use; here the model
is a stand-in built from the URDF franka-sim ships: visuals and collision meshes
removed (no mesh files are shipped), fixed links kept, and joint armature plus damping
added so that velocity control through the inertia of the links is stable.

argv: host [--no-enforce]. Communication constraints (20 lost commands) and motion
limits are enforced unless --no-enforce is given: a test never relaxes them."""

import os
import re
import socket as _socket
import sys
import tempfile
import types
from pathlib import Path

host = sys.argv[1]
enforce = "--no-enforce" not in sys.argv[2:]

import mujoco  # noqa: E402
import franka_sim  # noqa: E402

urdf = (Path(franka_sim.__file__).parent / "models" / "fr3.urdf").read_text()
urdf = re.sub(r"<visual\b.*?</visual>", "", urdf, flags=re.S)
urdf = re.sub(r"<collision\b.*?</collision>", "", urdf, flags=re.S)
# Keep every fixed link (link8 is the flange body franka-sim looks up).
urdf = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler fusestatic="false"/></mujoco>', urdf, 1)
spec = mujoco.MjSpec.from_string(urdf)
for j in spec.joints:
    j.armature = 0.1
    j.damping = 1.0
out = Path(tempfile.mkdtemp(prefix="fr3-standin-")) / "fr3_standin.xml"
spec.compile()
out.write_text(spec.to_xml())
os.environ["FR3_MJCF"] = str(out)

from franka_sim.server import state_stream  # noqa: E402


class _BoundUdp(types.ModuleType):
    """The `socket` module as state_stream sees it: UDP sockets come bound to `host`."""

    def __getattr__(self, name):
        return getattr(_socket, name)

    @staticmethod
    def socket(family=_socket.AF_INET, kind=_socket.SOCK_STREAM, *a, **k):
        s = _socket.socket(family, kind, *a, **k)
        if kind == _socket.SOCK_DGRAM:
            s.bind((host, 0))
        return s


state_stream.socket = _BoundUdp("socket")

from franka_sim import FrankaSimServer  # noqa: E402

print(f"franka-sim launcher: {host}, model {out}, enforce={enforce}", flush=True)
server = FrankaSimServer(
    host=host,
    enforce_comm_constraints=enforce,
    enforce_motion_limits=enforce,
)
try:
    server.start()
finally:
    server.stop()
