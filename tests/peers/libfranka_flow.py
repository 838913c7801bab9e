"""A stock libfranka client's session against a robot at argv[1]: connect, read the
state, set collision behaviour, a short joint-velocity motion on joint 1 (smooth
ramp up and down, then motion_finished; pylibfranka only, see below), and the gripper
(homing, move, read).
Works with pylibfranka (FCI v10) and panda-python's bundled libfranka (v5) through
the same small shim. Prints one "OK <step> <detail>" line per step; any exception
fails the run with its message."""

import math
import sys

ip = sys.argv[1]
flavour = sys.argv[2]  # "pylibfranka" or "panda_py"

if flavour == "pylibfranka":
    import pylibfranka as lf

    robot = lf.Robot(ip, lf.RealtimeConfig.kIgnore)
    print("OK connect", flush=True)
    s = robot.read_once()
    print(f"OK state q={[round(v, 3) for v in s.q]} mode={s.robot_mode}", flush=True)
    robot.set_collision_behavior([20.0] * 7, [25.0] * 7, [20.0] * 6, [35.0] * 6)
    print("OK collision", flush=True)
    ctrl = robot.start_joint_velocity_control(lf.ControllerMode.JointImpedance)
    q0 = None
    n = 600
    last = None
    for k in range(n + 1):
        state, _ = ctrl.readOnce()
        if q0 is None:
            q0 = state.q[0]
        # 0.1 rad/s peak, a sin^2 profile: zero velocity and acceleration at both ends.
        v = 0.1 * math.sin(math.pi * k / n) ** 2
        cmd = lf.JointVelocities([v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        if k == n:
            cmd.motion_finished = True
        ctrl.writeOnce(cmd)
        last = state
    moved = last.q[0] - q0
    print(f"OK motion moved={moved:.4f} success_rate={last.control_command_success_rate:.2f}",
          flush=True)
    if abs(moved) < 0.01:
        raise SystemExit(f"joint 1 moved only {moved} rad")
    g = lf.Gripper(ip)
    g.homing()
    g.move(0.04, 0.05)
    gs = g.read_once()
    print(f"OK gripper width={gs.width:.4f} max={gs.max_width:.4f}", flush=True)
else:
    import panda_py.libfranka as lf

    robot = lf.Robot(ip, realtime_config=lf.RealtimeConfig.kIgnore)
    print("OK connect", flush=True)
    s = robot.read_once()
    print(f"OK state q={[round(v, 3) for v in s.q]} mode={s.robot_mode}", flush=True)
    robot.set_collision_behavior([20.0] * 7, [25.0] * 7, [20.0] * 6, [35.0] * 6)
    print("OK collision", flush=True)
    # panda-python binds libfranka's control() for torque callbacks only (an
    # ExternalController Move), which the simulated arm refuses as a real Panda refuses
    # a mode it was not set up for; the refusal must come back as a clean exception.
    try:
        robot.control(lambda state, dt: lf.Torques([0.0] * 7))
        raise SystemExit("torque control was not refused")
    except RuntimeError as e:
        print(f"OK torque-refused {e}", flush=True)
    s2 = robot.read_once()
    print(f"OK state-after mode={s2.robot_mode}", flush=True)
    g = lf.Gripper(ip)
    g.homing()
    g.move(0.04, 0.05)
    gs = g.read_once()
    print(f"OK gripper width={gs.width:.4f} max={gs.max_width:.4f}", flush=True)
print("DONE", flush=True)
