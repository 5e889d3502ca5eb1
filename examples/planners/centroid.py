#!/usr/bin/env python3
"""A complete external grasp planner for graspsim, in Python 3 with the standard library only.

It speaks graspsim's planner protocol 1 (docs/planner-protocol.md): one JSON request per line on
stdin, one JSON reply per line on stdout, anything else (logs) on stderr.

The method is deliberately simple, a baseline to copy and replace by your own:
  1. read the cloud (binary or ASCII PCD; world frame, z up, metres);
  2. take the table plane from the request, or else find it as the most crowded 5 mm height band
     (a table seen from above is the largest horizontal surface in the view);
  3. keep the points more than 1 cm above the table and group them into objects: points in
     touching 1 cm cells of the top view are one object; objects of fewer than 30 points are noise;
  4. per object, grasp across its narrow side in the top view: the closing axis is the minor
     principal direction of the points' top-view spread, the contacts lie at the object's extent
     along it, at the object's mid height, and the hand comes from straight above (roll_deg 0).

Run it alone on a cloud:   graspsim plan CLOUD.pcd --planner exec:python3 examples/planners/centroid.py
Use it in a campaign:      [planners.centroid_py]
                           command = ["python3", "../examples/planners/centroid.py"]
"""

import json
import math
import os
import struct
import sys

PROTOCOL = 1
# Cell of the top-view grouping and height of the band above the table that is left out, metres.
CELL_M = float(os.environ.get("CENTROID_CELL_M", "0.01"))
ABOVE_TABLE_M = float(os.environ.get("CENTROID_ABOVE_TABLE_M", "0.01"))
MIN_POINTS = int(os.environ.get("CENTROID_MIN_POINTS", "30"))


def log(*args):
    print("centroid.py:", *args, file=sys.stderr, flush=True)


def read_pcd(path):
    """The finite x, y, z of a PCD file (DATA ascii or binary) as a list of (x, y, z)."""
    with open(path, "rb") as f:
        data = f.read()
    header = {}
    pos = 0
    while True:
        end = data.index(b"\n", pos)
        line = data[pos:end].decode("ascii").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, _, value = line.partition(" ")
        header[key.upper()] = value.split()
        if key.upper() == "DATA":
            break
    fields = header["FIELDS"]
    sizes = [int(s) for s in header["SIZE"]]
    types = header.get("TYPE", ["F"] * len(fields))
    counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
    n = int(header["POINTS"][0])
    kind = header["DATA"][0]
    codes = {("F", 4): "f", ("F", 8): "d", ("U", 1): "B", ("U", 2): "H", ("U", 4): "I",
             ("I", 1): "b", ("I", 2): "h", ("I", 4): "i"}
    fmt = "<" + "".join(codes[(t, s)] * c for t, s, c in zip(types, sizes, counts))
    # Index of x, y, z among the unpacked values.
    offsets, k = {}, 0
    for name, c in zip(fields, counts):
        offsets[name] = k
        k += c
    ix, iy, iz = offsets["x"], offsets["y"], offsets["z"]
    points = []
    if kind == "binary":
        step = struct.calcsize(fmt)
        for row in struct.iter_unpack(fmt, data[pos:pos + n * step]):
            p = (row[ix], row[iy], row[iz])
            if all(math.isfinite(v) for v in p):
                points.append(p)
    elif kind == "ascii":
        for line in data[pos:].decode("ascii").splitlines()[:n]:
            row = line.split()
            if len(row) > iz:
                p = (float(row[ix]), float(row[iy]), float(row[iz]))
                if all(math.isfinite(v) for v in p):
                    points.append(p)
    else:
        raise ValueError(f"{path}: DATA {kind} is not read by this example")
    return points


def table_plane(points, table):
    """(unit normal, offset) of the table: the request's, or else the most crowded 5 mm band of
    heights among the lowest 3 cm of the cloud (z up: the table, when seen, is the lowest large
    surface; a cloud without table points, such as a laser that does not see a dark table, has its
    objects' feet there)."""
    if table is not None:
        nx, ny, nz = table["normal"]
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        return (nx / norm, ny / norm, nz / norm), table["offset"] / norm
    zs = sorted(p[2] for p in points)
    low = zs[len(zs) // 100]  # the 1st percentile: below it lie stray points
    bands = {}
    for z in zs:
        if z > low + 0.03:
            break
        b = math.floor(z / 0.005)
        bands[b] = bands.get(b, 0) + 1
    best = max(bands, key=lambda b: (bands[b], -b))
    return (0.0, 0.0, 1.0), (best + 1) * 0.005


def objects_above(points, normal, offset):
    """Groups of the points more than ABOVE_TABLE_M above the table, by touching top-view cells."""
    nx, ny, nz = normal
    cells = {}
    for p in points:
        h = nx * p[0] + ny * p[1] + nz * p[2] - offset
        if h > ABOVE_TABLE_M:
            key = (math.floor(p[0] / CELL_M), math.floor(p[1] / CELL_M))
            cells.setdefault(key, []).append(p)
    groups, seen = [], set()
    for start in sorted(cells):
        if start in seen:
            continue
        seen.add(start)
        stack, members = [start], []
        while stack:
            cx, cy = stack.pop()
            members.extend(cells[(cx, cy)])
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    nb = (cx + dx, cy + dy)
                    if nb in cells and nb not in seen:
                        seen.add(nb)
                        stack.append(nb)
        if len(members) >= MIN_POINTS:
            groups.append(members)
    return groups


def grasp(points, table_height):
    """The grasp across the narrow side of one object's top view (see the module docstring)."""
    n = len(points)
    mx = sum(p[0] for p in points) / n
    my = sum(p[1] for p in points) / n
    sxx = sum((p[0] - mx) ** 2 for p in points)
    syy = sum((p[1] - my) ** 2 for p in points)
    sxy = sum((p[0] - mx) * (p[1] - my) for p in points)
    major = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    gx, gy = -math.sin(major), math.cos(major)  # the minor (narrow) direction
    ax, ay = math.cos(major), math.sin(major)
    along_minor = [gx * (p[0] - mx) + gy * (p[1] - my) for p in points]
    along_major = [ax * (p[0] - mx) + ay * (p[1] - my) for p in points]
    lo, hi = min(along_minor), max(along_minor)
    mid_minor = (lo + hi) / 2.0
    mid_major = (min(along_major) + max(along_major)) / 2.0
    cx = mx + gx * mid_minor + ax * mid_major
    cy = my + gy * mid_minor + ay * mid_major
    top = max(p[2] for p in points)
    cz = (table_height + top) / 2.0
    half = (hi - lo) / 2.0
    return {
        "p1": [cx - gx * half, cy - gy * half, cz],
        "p2": [cx + gx * half, cy + gy * half, cz],
        "roll_deg": 0.0,
        "centre": [cx, cy, cz],
        "score": float(n),
    }


def plan(request):
    """The reply's objects for one request."""
    points = read_pcd(request["cloud"])
    if not points:
        return []
    normal, offset = table_plane(points, request.get("table"))
    groups = objects_above(points, normal, offset)
    log(f"{len(points)} points, table offset {offset:.3f} m, {len(groups)} objects")
    return [grasp(g, offset) for g in groups]


def main():
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        reply = {"protocol": PROTOCOL, "id": request.get("id")}
        try:
            if request.get("protocol") != PROTOCOL:
                raise ValueError(f"this planner speaks protocol {PROTOCOL}, got {request.get('protocol')}")
            reply["objects"] = plan(request)
        except Exception as e:  # report, and stay alive for the next request
            reply.pop("objects", None)
            reply["error"] = f"{type(e).__name__}: {e}"
        sys.stdout.write(json.dumps(reply, allow_nan=False) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
