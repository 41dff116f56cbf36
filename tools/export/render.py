#!/usr/bin/env python3
"""render.py OUT.mcap --png PICTURE.png [--at SECONDS]

A Foxglove-style picture of an MCAP file written by slant-export, drawn from its
messages alone (the mcap reader, Foxglove's protobuf schemas, matplotlib): a 3D
panel in the world frame (classified points of the last second, boxes with their
hits, the gate, the ground plane, the path from the frame transforms), a plot
panel of the height with its sigma, and the laser scan in its own frame. For
documentation: no viewer runs where the project is built.
"""
import argparse
import json
import math
import struct
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BG, PANEL, FG, GRID = "#15151a", "#1f1f26", "#e6e6ea", "#3a3a46"
CLASS_COLOURS = {0: "#3cb371", 1: "#ff5a36", 2: "#8a8a99"}


def read(path):
    from mcap.reader import make_reader
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    decoders = {"foxglove.FrameTransform": FrameTransform, "foxglove.LaserScan": LaserScan,
                "foxglove.PointCloud": PointCloud, "foxglove.SceneUpdate": SceneUpdate}
    out = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if schema.encoding == "protobuf":
                if schema.name not in decoders:
                    continue  # not drawn (the daemon's events)
                value = decoders[schema.name]()
                value.ParseFromString(message.data)
            else:
                value = json.loads(message.data)
            out.setdefault(channel.topic, []).append((message.log_time / 1e9, value))
    return out


def world(p):
    """ned -> world (x north, y west, z up), as the transform world -> ned says."""
    return p[0], -p[1], -p[2]


def style(ax, title):
    ax.set_facecolor(PANEL)
    ax.set_title(title, color=FG, fontsize=10, loc="left")
    ax.tick_params(colors=FG, labelsize=8)
    for spine in getattr(ax, "spines", {}).values():
        spine.set_color(GRID)


def draw_box(ax, cube, colour):
    c, s = cube.pose.position, cube.size
    n0, n1 = c.x - s.x / 2, c.x + s.x / 2
    e0, e1 = c.y - s.y / 2, c.y + s.y / 2
    d0, d1 = c.z - s.z / 2, c.z + s.z / 2
    corners = [(n, e, d) for n in (n0, n1) for e in (e0, e1) for d in (d0, d1)]
    for i in range(8):
        for j in range(i + 1, 8):
            a, b = corners[i], corners[j]
            if sum(1 for k in range(3) if a[k] != b[k]) == 1:
                wa, wb = world(a), world(b)
                ax.plot([wa[0], wb[0]], [wa[1], wb[1]], [wa[2], wb[2]], color=colour, lw=1.0, zorder=5)


def render(mcap, png, at=None):
    m = read(mcap)
    heights = m["/slant/height"]
    t0 = heights[0][0]
    if at is None:  # the first scan with a confirmed gate, and a second more
        confirmed = [t for t, g in m["/slant/gate_state"] if g["state"] in ("confirmed", "found")]
        at = (confirmed[0] - t0 + 1.0) if confirmed else (heights[-1][0] - t0) / 2
    t_at = t0 + at

    fig = plt.figure(figsize=(13, 6.6), facecolor=BG)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1], left=0.02, right=0.98, top=0.92, bottom=0.08,
                            wspace=0.12, hspace=0.35)
    fig.text(0.02, 0.96, "%s   t = %.2f s" % (mcap.split("/")[-1], at), color=FG, fontsize=11, family="monospace")

    ax = fig.add_subplot(grid[:, 0], projection="3d", computed_zorder=False)
    ax.set_facecolor(PANEL)
    ax.set_title("3D  (frame world; /slant/points, /slant/boxes, /slant/gate, /slant/ground, /tf)", color=FG,
                 fontsize=10, loc="left")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.12, 0.12, 0.15, 1.0))
        axis._axinfo["grid"]["color"] = GRID
        axis.label.set_color(FG)
    ax.tick_params(colors=FG, labelsize=7)
    # The view box: behind the aircraft to 20 m ahead, 10 m either side; what lies
    # outside is left out (matplotlib's 3D axes do not clip).
    body = [(t, f) for t, f in m["/tf"] if f.child_frame_id == "body" and t <= t_at]
    n_now = body[-1][1].translation.x if body else 0.0
    box = ((n_now - 6.0, n_now + 20.0), (-10.0, 10.0), (-0.5, 6.0))
    inside = lambda w: all(lo <= v <= hi for v, (lo, hi) in zip(w, box))
    # The classified points of the last second.
    pts = {0: [], 1: [], 2: []}
    for t, cloud in m["/slant/points"]:
        if t_at - 1.0 <= t <= t_at:
            for i in range(0, len(cloud.data), cloud.point_stride * 2):
                x, y, z, cls, _ = struct.unpack_from("<fffBxH", cloud.data, i)
                w = world((x, y, z))
                if inside(w):
                    pts.setdefault(cls, []).append(w)
    for cls, name in ((0, "ground"), (1, "obstacle"), (2, "unclassified")):
        if pts[cls]:
            xs, ys, zs = zip(*pts[cls])
            ax.scatter(xs, ys, zs, s=1.0 if cls == 0 else 4.0, c=CLASS_COLOURS[cls], label=name, depthshade=False,
                       alpha=0.55 if cls == 0 else 1.0, zorder=1 if cls == 0 else 3)
    # Boxes, gate and ground plane as the last update before t_at left them.
    last = lambda topic: [u for t, u in m[topic] if t <= t_at][-1]
    for e in last("/slant/boxes").entities:
        if not inside(world((e.cubes[0].pose.position.x, e.cubes[0].pose.position.y, e.cubes[0].pose.position.z))):
            continue
        for cube in e.cubes:
            draw_box(ax, cube, "#ff8c42")
        hits = {kv.key: kv.value for kv in e.metadata}.get("hits")
        c = e.cubes[0].pose.position
        if hits and int(hits) >= 20:
            w = world((c.x, c.y, c.z - e.cubes[0].size.z / 2 - 0.3))
            ax.text(w[0], w[1], w[2], "%s hits" % hits, color=FG, fontsize=7)
    for e in last("/slant/ground").entities:
        for line in e.lines:
            for a, b in zip(line.points[0::2], line.points[1::2]):
                wa, wb = world((a.x, a.y, a.z)), world((b.x, b.y, b.z))
                if inside(wa) and inside(wb):
                    ax.plot([wa[0], wb[0]], [wa[1], wb[1]], [wa[2], wb[2]], color="#5b7fd6", lw=0.5, alpha=0.6)
    gate = last("/slant/gate").entities
    for e in gate:
        for cyl in e.cylinders:
            p, h = cyl.pose.position, cyl.size.z
            a, b = world((p.x, p.y, p.z + h / 2)), world((p.x, p.y, p.z - h / 2))
            ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color="#39d353", lw=4, zorder=6)
        centre, waypoint = e.spheres[0].pose.position, e.spheres[1].pose.position
        w = world((waypoint.x, waypoint.y, waypoint.z))
        ax.scatter([w[0]], [w[1]], [w[2]], s=60, c="#3fa7ff", marker="D", zorder=7)
        l, r = e.lines[0].points[0], e.lines[0].points[-1]
        wl, wr = world((l.x, l.y, l.z)), world((r.x, r.y, r.z))
        ax.plot([wl[0], wr[0]], [wl[1], wr[1]], [wl[2], wr[2]], color="#39d353", lw=1.5, zorder=6)
        meta = {kv.key: kv.value for kv in e.metadata}
        ax.text(w[0], w[1], w[2] + 0.6, "gate %s, %s m, %s hits" % (meta["state"], meta["width_m"], meta["hits"]),
                color="#39d353", fontsize=8, zorder=10)
    # The path of the body frame (ned -> body transforms) and the aircraft now.
    path = [w for w in (world((f.translation.x, f.translation.y, f.translation.z)) for _, f in body) if inside(w)]
    if path:
        xs, ys, zs = zip(*path)
        ax.plot(xs, ys, zs, color="#f2cc60", lw=1.2, zorder=8)
        ax.scatter([xs[-1]], [ys[-1]], [zs[-1]], s=50, c="#f2cc60", marker="^", zorder=9)
    ax.set_xlabel("north [m]", fontsize=8)
    ax.set_ylabel("west [m]", fontsize=8)
    ax.set_zlabel("up [m]", fontsize=8)
    ax.view_init(elev=26, azim=-142)
    ax.set_xlim(*box[0])
    ax.set_ylim(*box[1])
    ax.set_zlim(*box[2])
    ax.set_box_aspect((26, 20, 9))
    ax.legend(loc="upper right", fontsize=8, facecolor=PANEL, labelcolor=FG, markerscale=6)

    # Plot panel: the height with its sigma.
    ph = fig.add_subplot(grid[0, 1])
    style(ph, "Plot  /slant/height.height_m ± sigma_m")
    ts = [t - t0 for t, h in heights if h["valid"]]
    hs = [h["height_m"] for _, h in heights if h["valid"]]
    lo = [h["lower_m"] for _, h in heights if h["valid"]]
    hi = [h["upper_m"] for _, h in heights if h["valid"]]
    ph.fill_between(ts, lo, hi, color="#3fa7ff", alpha=0.25, lw=0)
    ph.plot(ts, hs, color="#3fa7ff", lw=1.2)
    ph.axvline(at, color="#f2cc60", lw=0.8)
    ph.set_xlabel("t [s]", color=FG, fontsize=8)
    ph.set_ylabel("m", color=FG, fontsize=8)
    ph.grid(color=GRID, lw=0.5)

    # The laser scan in its own frame at t_at.
    scan = [s for t, s in m["/slant/scan"] if t <= t_at][-1]
    ps = fig.add_subplot(grid[1, 1])
    style(ps, "3D  /slant/scan (frame laser, x = centre ray)")
    n = len(scan.ranges)
    inc = (scan.end_angle - scan.start_angle) / max(n - 1, 1)
    xy = [(r * math.cos(scan.start_angle + i * inc), r * math.sin(scan.start_angle + i * inc))
          for i, r in enumerate(scan.ranges) if math.isfinite(r)]
    if xy:
        xs, ys = zip(*xy)
        ps.scatter(xs, ys, s=1.5, c="#c678dd")
    ps.scatter([0], [0], s=30, c="#f2cc60", marker="^")
    ps.set_aspect("equal", adjustable="datalim")
    ps.set_xlabel("x [m]", color=FG, fontsize=8)
    ps.set_ylabel("y [m]", color=FG, fontsize=8)
    ps.grid(color=GRID, lw=0.5)
    fig.savefig(png, dpi=90, facecolor=BG)
    plt.close(fig)
    return at


def main(argv=None):
    ap = argparse.ArgumentParser(prog="render.py", description="A Foxglove-style picture of a slant-export MCAP.")
    ap.add_argument("mcap", metavar="OUT.mcap")
    ap.add_argument("--png", required=True, metavar="PICTURE.png")
    ap.add_argument("--at", type=float, metavar="SECONDS", help="time from the start (default: a second after "
                    "the gate is confirmed)")
    args = ap.parse_args(argv)
    try:
        at = render(args.mcap, args.png, args.at)
    except (OSError, KeyError, IndexError, ValueError) as e:
        print("render.py: %s: %s" % (args.mcap, e), file=sys.stderr)
        return 1
    print("render.py: %s at t = %.2f s -> %s" % (args.mcap, at, args.png))
    return 0


if __name__ == "__main__":
    sys.exit(main())
