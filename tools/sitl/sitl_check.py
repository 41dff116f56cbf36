#!/usr/bin/env python3
"""The closed loop with ArduPilot SITL: scenario world + ArduCopter SITL + slant-emulator
(--pose-from the SITL vehicle) + slantd (on its autopilot link) + a guided-mode mission
that flies through the gate on slant's fly-through waypoint. An optional check run by
hand (`make sitl-check SITL=PATH/arducopter`), not part of `make test`.

  sitl_check.py --sitl PATH/arducopter --bin BUILD/bin [--runs 20] [--seed 1]

Per run: a world with the gate 20-40 m from home (bearing within +-30 deg of north);
SITL with a MAVLink rangefinder (RNGFND1_TYPE 10, down) and MAVLink proximity
(PRX1_TYPE 2), wind on (SIM_WIND_SPD 5, SIM_WIND_TURB 2); SERIAL1 -> slantd, SERIAL2 ->
the emulator, SERIAL0 (TCP 5760) -> the mission. The mission arms in GUIDED, takes off
to 3 m, creeps toward the gate's bearing until slantd reports a confirmed gate, then
sends slant's waypoint (and then a point 6 m beyond it along the gate's normal) as the
position target until the gate is passed. Checks, from the vehicle's own messages and
the scenario's truth: RANGEFINDER against slant's DISTANCE_SENSOR (within its sigma),
the proximity sectors ArduPilot reports against slant's OBSTACLE_DISTANCE, and the
crossing of the gate line between the pillars, never closer than 0.5 m to a pillar.
Prints one line per run and a summary; exit 0 when at least 95 % of the runs passed.
"""
import argparse
import math
import os
import random
import shutil
import socket
import subprocess
import sys
import tempfile
import time

from pymavlink import mavutil

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "pylib"))
from slant_ports import free_port  # noqa: E402
GATE_WIDTH = 6.0
PILLAR_HALF = 0.05
ALT = 3.0

PARAMS = """RNGFND1_TYPE 10
RNGFND1_ORIENT 25
RNGFND1_MIN 0.1
RNGFND1_MAX 6.0
PRX1_TYPE 2
SERIAL1_PROTOCOL 2
SERIAL2_PROTOCOL 2
SIM_WIND_SPD 5
SIM_WIND_TURB 2
WPNAV_SPEED 200
SURFTRAK_TC 0.3
"""


def world(distance, bearing, slope_deg=0.0):
    """The scenario: the gate `distance` m from home on `bearing` (rad from north), its
    line across the bearing, over ground rising `slope_deg` along the bearing from home
    (the home's ground level); returns (toml, left, right, centre)."""
    cn, ce = distance * math.cos(bearing), distance * math.sin(bearing)
    # the line across: perpendicular to the bearing
    ln, le = -math.sin(bearing), math.cos(bearing)
    left = (cn - ln * GATE_WIDTH / 2, ce - le * GATE_WIDTH / 2)
    right = (cn + ln * GATE_WIDTH / 2, ce + le * GATE_WIDTH / 2)
    text = f"""name = "sitl-gate"
seed = 1
[flight]
speed_mps = 1.0
waypoints = [[0.0, 0.0, -3.0], [1.0, 0.0, -3.0]]
[sensor]
range_sigma_m = 0.01
[mount]
kappa_deg = 12.0
lever_arm_m = [0.0, 0.0, -0.2]
[ground]
slope_deg = {slope_deg:.3f}
slope_dir_deg = {math.degrees(bearing):.3f}
[[object]]
kind = "box"
center = [{left[0]:.3f}, {left[1]:.3f}]
size = [0.1, 0.1, 6.0]
[[object]]
kind = "box"
center = [{right[0]:.3f}, {right[1]:.3f}]
size = [0.1, 0.1, 6.0]
[gate]
left = [{left[0]:.3f}, {left[1]:.3f}]
right = [{right[0]:.3f}, {right[1]:.3f}]
"""
    return text, left, right, (cn, ce)


class Proc:
    def __init__(self, args, log, cwd=None):
        self.log = open(log, "w")
        self.p = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, cwd=cwd)

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.log.close()


def defaults_path(sitl):
    root = os.path.abspath(os.path.join(os.path.dirname(sitl), "..", "..", ".."))
    p = os.path.join(root, "Tools", "autotest", "default_params", "copter.parm")
    if not os.path.exists(p):
        sys.exit(f"sitl_check: {p} not found (give the arducopter of an ArduPilot checkout's "
                 "build/sitl/bin)")
    return p


def run_once(args, index, distance, bearing, work):
    text, left, right, centre = world(distance, bearing, args.slope_deg)
    scenario = os.path.join(work, "world.toml")
    with open(scenario, "w") as f:
        f.write(text)
    with open(os.path.join(work, "slant.parm"), "w") as f:
        f.write(PARAMS)
    p_slantd, p_emu, p_out = free_port(), free_port(), free_port()
    utm = os.path.join(work, "utm")
    with open(os.path.join(work, "slantd.toml"), "w") as f:
        f.write(f'[scanner]\nserial = "{utm}"\n[mount]\nkappa_deg = 12.0\n'
                f'lever_arm_m = [0.0, 0.0, -0.2]\n[links]\n'
                f'autopilot = "udp:127.0.0.1:{p_slantd}"\nautopilot_copy_to_out_udp = true\n'
                f'out_udp = "127.0.0.1:{p_out}"\nnav_sources = [[1, 1]]\n')
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out.bind(("127.0.0.1", p_out))
    out.setblocking(False)
    sys.path.insert(0, args.dialect)
    import slant_dialect
    parser = slant_dialect.MAVLink(None)
    procs = []
    result = {"run": index, "distance_m": distance, "bearing_deg": math.degrees(bearing)}
    try:
        procs.append(Proc([os.path.join(args.bin, "slant-emulator"), scenario, "--pty", utm,
                           "--pose-from", f"udp:127.0.0.1:{p_emu}"],
                          os.path.join(work, "emulator.log")))
        for _ in range(100):
            if os.path.exists(utm):
                break
            time.sleep(0.05)
        procs.append(Proc([os.path.join(args.bin, "slantd"), "--config",
                           os.path.join(work, "slantd.toml")], os.path.join(work, "slantd.log")))
        procs.append(Proc([os.path.abspath(args.sitl), "--model", "+", "--speedup", "1", "-I0",
                           "-w", "--defaults", defaults_path(args.sitl) + ",slant.parm",
                           "--sim-address", "127.0.0.1", "--serial0", "tcp:0",
                           "--serial1", f"udpclient:127.0.0.1:{p_slantd}",
                           "--serial2", f"udpclient:127.0.0.1:{p_emu}"],
                          os.path.join(work, "sitl.log"), cwd=work))
        time.sleep(2.0)
        m = mavutil.mavlink_connection("tcp:127.0.0.1:5760", source_system=255,
                                       source_component=190)
        m.wait_heartbeat(timeout=30)
        for msgid, us in ((32, 50000), (30, 50000), (173, 50000), (132, 100000)):
            m.mav.command_long_send(1, 1, 511, 0, msgid, us, 0, 0, 0, 0, 0)
        for name in ("SIM_WIND_SPD", "SIM_WIND_TURB", "RNGFND1_TYPE", "PRX1_TYPE"):
            m.param_fetch_one(name)  # the answers go in the result: what SITL really ran with
        track, ranges, ours, prox, gates, yaws = [], [], [], [], [], []
        phases = []  # (start time, name): what the mission is doing from then on

        def phase(name):
            phases.append((time.monotonic(), name))

        def pump(t_end, until=None):
            while time.monotonic() < t_end:
                msg = m.recv_match(blocking=True, timeout=0.05)
                now = time.monotonic()
                if msg is not None:
                    kind = msg.get_type()
                    if kind == "LOCAL_POSITION_NED":
                        track.append((now, msg.x, msg.y, msg.z))
                    elif kind == "ATTITUDE":
                        yaws.append((now, msg.yaw))
                    elif kind == "RANGEFINDER":
                        ranges.append((now, msg.distance))
                    elif kind == "PARAM_VALUE" and msg.param_id in (
                            "SIM_WIND_SPD", "SIM_WIND_TURB", "RNGFND1_TYPE", "PRX1_TYPE"):
                        result.setdefault("params", {})[msg.param_id] = round(msg.param_value, 3)
                    elif kind == "DISTANCE_SENSOR" and msg.get_srcComponent() == 1:
                        prox.append((now, msg.orientation, msg.current_distance / 100.0))
                while True:
                    try:
                        data = out.recv(65536)
                    except BlockingIOError:
                        break
                    for o in parser.parse_buffer(data) or []:
                        if o.get_type() == "DISTANCE_SENSOR":
                            sigma = math.sqrt(o.covariance) / 100.0 if o.covariance < 255 else None
                            ours.append((now, o.current_distance / 100.0, sigma))
                        elif o.get_type() == "SLANT_GATE":
                            gates.append((now, o))
                        elif o.get_type() == "OBSTACLE_DISTANCE":
                            result["obstacle_distance"] = list(o.distances)
                if until and until():
                    return True
            return False

        # Arm in GUIDED (as ArduPilot's autotest: retry until the pre-arm checks pass).
        t_arm = time.monotonic() + 150
        armed = False
        while time.monotonic() < t_arm and not armed:
            m.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
            m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1,
                                    0, 0, 0, 0, 0, 0)
            pump(time.monotonic() + 1.0)
            armed = m.motors_armed()
        result["armed"] = armed
        if not armed:
            result["passed"] = False
            result["why"] = "did not arm"
            return result
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0,
                                0, ALT)
        phase("climb")
        pump(time.monotonic() + 30, lambda: track and -track[-1][3] > ALT - 0.3)
        phase("hover")
        pump(time.monotonic() + 3)
        phase("cruise")

        def target(n, e, yaw):
            m.mav.set_position_target_local_ned_send(
                0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0b100111111000, n, e, -ALT,
                0, 0, 0, 0, 0, 0, yaw, 0)

        def confirmed():
            return gates and gates[-1][1].state in (2, 3)

        if args.slope_deg:
            return fly_slope(args, m, pump, track, bearing, result, ranges, ours, phases, target)

        # Creep along the bearing until the gate is confirmed.
        t_search = time.monotonic() + 60
        while time.monotonic() < t_search and not confirmed():
            _, n, e, _ = track[-1]
            target(n + 3 * math.cos(bearing), e + 3 * math.sin(bearing), bearing)
            pump(time.monotonic() + 0.2)
        if not confirmed():
            result["passed"] = False
            result["why"] = "no gate confirmed"
            return result
        g = gates[-1][1]
        result["waypoint"] = (g.waypoint_n, g.waypoint_e, g.waypoint_d)
        # Slant's waypoint, then beyond along the normal, until past the gate line.
        nn, ne = math.cos(g.approach_yaw), math.sin(g.approach_yaw)
        t_fly = time.monotonic() + 60

        def side(p):  # signed distance along the bearing from the gate line
            return (p[1] - centre[0]) * math.cos(bearing) + (p[2] - centre[1]) * math.sin(bearing)

        while time.monotonic() < t_fly and side(track[-1]) < 3.0:
            g = gates[-1][1] if gates[-1][1].state in (2, 3) else g
            _, n, e, _ = track[-1]
            if math.hypot(n - g.waypoint_n, e - g.waypoint_e) > 1.0 and side(track[-1]) < -1.0:
                target(g.waypoint_n, g.waypoint_e, g.approach_yaw)
            else:
                target(g.waypoint_n + 6 * nn, g.waypoint_e + 6 * ne, g.approach_yaw)
            pump(time.monotonic() + 0.2)
        # Truth: where the track crossed the gate line, and how near it came to a pillar.
        crossing = None
        for a, b in zip(track, track[1:]):
            sa, sb = side(a), side(b)
            if sa < 0 <= sb:
                w = -sa / (sb - sa)
                crossing = (a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))
                break
        near = min(min(math.hypot(p[1] - q[0], p[2] - q[1]) for q in (left, right))
                   for p in track) - PILLAR_HALF
        result["nearest_pillar_m"] = near
        if crossing:
            lateral = ((crossing[0] - centre[0]) * -math.sin(bearing) +
                       (crossing[1] - centre[1]) * math.cos(bearing))
            result["crossing_lateral_m"] = lateral
        between = crossing is not None and abs(result["crossing_lateral_m"]) < GATE_WIDTH / 2
        result["passed"] = bool(between and near >= 0.5)
        if not result["passed"]:
            result["why"] = "no crossing" if crossing is None else (
                "outside the pillars" if not between else "too close to a pillar")
        compare_rangefinder(ranges, ours, phases, result)
        compare_proximity(prox, track, yaws, (left, right), lambda p: side(p) < -1.0, result)
        prox_ok = result.get("proximity_n", 0) == 0 or result["proximity_within_0.5m"] >= 0.8
        if result["passed"] and not prox_ok:
            result["passed"] = False
            result["why"] = "proximity sectors off the pillars"
        return result
    finally:
        for p in reversed(procs):
            p.stop()
        out.close()


def nearest(samples, t, within=0.1):
    """The sample (time first) nearest to t, if within `within` s."""
    best = min(samples, key=lambda o: abs(o[0] - t), default=None)
    return best if best is not None and abs(best[0] - t) <= within else None


def phase_at(phases, t):
    name = None
    for start, n in phases:
        if start <= t:
            name = n
    return name


def compare_rangefinder(ranges, ours, phases, result):
    """The vehicle's RANGEFINDER against slant's DISTANCE_SENSOR (nearest in time within
    0.1 s), over 1 m: within sigma, 2 sigma and the worst, in all and per mission phase."""
    comp = []
    for t, d in ranges:
        best = nearest(ours, t)
        if d >= 1.0 and best and best[2]:
            comp.append((phase_at(phases, t), d - best[1], best[2]))
    for name in [None] + sorted({c[0] for c in comp if c[0]}):
        part = [c for c in comp if name is None or c[0] == name]
        if not part:
            continue
        key = "rangefinder" + (f"_{name}" if name else "")
        result[key + "_n"] = len(part)
        result[key + "_within_sigma"] = sum(abs(e) <= s for _, e, s in part) / len(part)
        result[key + "_within_2sigma"] = sum(abs(e) <= 2 * s for _, e, s in part) / len(part)
        result[key + "_worst_m"] = max(abs(e) for _, e, _ in part)


def compare_proximity(prox, track, yaws, pillars, when, result):
    """ArduPilot's proximity sectors (its DISTANCE_SENSOR, orientation 0-7: 45 deg sectors
    from the nose) against the truth: for each report of a sector that holds a pillar
    between 1.5 and 12 m away (at the vehicle's position and yaw of that moment), the
    distance ArduPilot reports against the pillar's; `when(track point)` picks the stretch
    (before the gate)."""
    errors = []
    for t, orientation, d in prox:
        p, y = nearest(track, t), nearest(yaws, t)
        if p is None or y is None or orientation > 7 or not when(p):
            continue
        for q in pillars:
            true_d = math.hypot(q[0] - p[1], q[1] - p[2]) - PILLAR_HALF
            if not 1.5 <= true_d <= 12.0:
                continue
            rel = math.degrees(math.atan2(q[1] - p[2], q[0] - p[1]) - y[1])
            sector = int(round(rel / 45.0)) % 8
            # Near a sector's edge the pillar may count in its neighbour: compare only inside.
            if sector == orientation and abs((rel - 45.0 * sector + 180.0) % 360.0 - 180.0) < 17.5:
                errors.append(d - true_d)
    result["proximity_n"] = len(errors)
    if errors:
        result["proximity_within_0.5m"] = sum(abs(e) <= 0.5 for e in errors) / len(errors)
        result["proximity_median_error_m"] = sorted(errors)[len(errors) // 2]


def fly_slope(args, m, pump, track, bearing, result, ranges, ours, phases, target):
    """Surface tracking: turn to the bearing, switch to LOITER (ArduCopter tracks the
    surface there with its rangefinder, which is slant's DISTANCE_SENSOR) and fly
    forward on the pitch stick (RC override) up the scenario's slope; the truth height
    above the sloped ground must stay near the height held when tracking began."""
    _, n0, e0, _ = track[-1]
    target(n0, e0, bearing)
    pump(time.monotonic() + 4)
    m.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)  # LOITER
    grade = math.tan(math.radians(args.slope_deg))

    def height(p):  # above the scenario's ground, rising along the bearing from home
        return -p[3] - grade * (p[1] * math.cos(bearing) + p[2] * math.sin(bearing))

    t_hold = time.monotonic() + 3
    while time.monotonic() < t_hold:
        m.mav.rc_channels_override_send(1, 1, 1500, 1500, 1500, 1500, 0, 0, 0, 0)
        pump(time.monotonic() + 0.1)
    held = height(track[-1])
    phases.append((time.monotonic(), "slope"))
    t_start = time.monotonic()
    heights, slant_errors = [], []
    while time.monotonic() < t_start + args.slope_s:
        m.mav.rc_channels_override_send(1, 1, 1500, 1350, 1500, 1500, 0, 0, 0, 0)
        pump(time.monotonic() + 0.1)
        heights.append(height(track[-1]))
        ours_now = nearest(ours, track[-1][0])
        if ours_now:  # slant's height (the body's, tilt-corrected as sent) against the truth
            slant_errors.append(ours_now[1] - heights[-1])
    _, n1, e1, _ = track[-1]
    along = (n1 - n0) * math.cos(bearing) + (e1 - e0) * math.sin(bearing)
    result["slope_climbed_m"] = grade * along
    result["slope_height_held_m"] = held
    result["slope_height_range_m"] = (min(heights), max(heights))
    result["slope_worst_m"] = max(abs(h - held) for h in heights)
    result["slope_heights_m"] = [round(h, 2) for h in heights[::10]]
    if slant_errors:
        result["slope_slant_error_worst_m"] = max(abs(e) for e in slant_errors)
        result["slope_slant_error_median_m"] = sorted(slant_errors)[len(slant_errors) // 2]
    compare_rangefinder(ranges, ours, phases, result)
    result["passed"] = bool(result["slope_climbed_m"] >= 1.0 and result["slope_worst_m"] <= args.slope_tolerance_m)
    if not result["passed"]:
        result["why"] = ("climbed too little" if result["slope_climbed_m"] < 1.0
                         else "did not hold its height above the slope")
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sitl", required=True, help="ArduCopter SITL binary (build/sitl/bin/arducopter)")
    ap.add_argument("--bin", required=True, help="directory of slantd and slant-emulator")
    ap.add_argument("--dialect", required=True, help="directory of the generated slant_dialect.py")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", help="keep each run's logs under this directory")
    ap.add_argument("--slope-deg", type=float, default=0.0,
                    help="surface tracking instead of the gate: the ground rises this much along "
                         "the bearing, and the vehicle flies up it in LOITER")
    ap.add_argument("--slope-s", type=float, default=20.0, help="seconds of flight up the slope")
    ap.add_argument("--slope-tolerance-m", type=float, default=0.5,
                    help="largest departure from the held height above the slope for a pass")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    results = []
    for i in range(args.runs):
        distance = rng.uniform(20.0, 40.0)
        bearing = math.radians(rng.uniform(-30.0, 30.0))
        work = tempfile.mkdtemp(prefix=f"sitl-run{i}-")
        try:
            r = run_once(args, i, distance, bearing, work)
        except Exception as e:  # one broken run is a failed run, not the end of the check
            r = {"run": i, "passed": False, "why": f"{type(e).__name__}: {e}"}
        results.append(r)
        print("sitl-check:", r, flush=True)
        if args.keep:
            shutil.copytree(work, os.path.join(args.keep, f"run{i}"), dirs_exist_ok=True)
        shutil.rmtree(work, ignore_errors=True)
    passed = sum(1 for r in results if r.get("passed"))
    what = "held their height up the slope" if args.slope_deg else "through the gate"
    print(f"sitl-check: {passed} of {len(results)} runs {what} "
          f"({time.strftime('%Y-%m-%d', time.gmtime())})")
    return 0 if passed >= 0.95 * len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
