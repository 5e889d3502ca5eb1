#!/usr/bin/env python3
"""Open3D side of the peer benchmark (driven by benches/open3d_peer.sh; not part of CI).

Runs the steps of graspsim's planner that Open3D has, in Open3D terms, on one cloud file and
prints one JSON object on stdout: the median time of each step and of their sum over N runs
(milliseconds, time.perf_counter), plus the counts after each step so the two pipelines can be
checked to see similar data. Reading the file is not timed (graspsim's `timings_ms.overall`
excludes reading as well). Open3D runs on its own thread pool (TBB in the open3d-cpu 0.20
wheel, all cores by default).

The steps and what they stand in for (graspsim default settings in brackets):

  crop      AxisAlignedBoundingBox crop. graspsim's default FilterSettings has no crop
            (`crop: None`), so the default box is the cloud's own bounds, padded by 1 mm and
            computed untimed: every point survives, as in graspsim, but the crop pass is paid.
            `--crop` gives a real workspace box.
  voxel     voxel_down_sample [voxel_size_m 0.004]. Open3D keeps the voxel's centroid; graspsim
            keeps the original point nearest it.
  outlier   remove_statistical_outlier [outlier_k 8, outlier_std_ratio 2.5]. Open3D counts the
            point itself among its nb_neighbors, graspsim excludes it, so nb_neighbors = k + 1.
  normals   estimate_normals over all neighbours within 8 mm, oriented toward the PCD VIEWPOINT:
            a stand-in for graspsim's MLS smoothing [radius_m 0.008, order 1], which Open3D
            lacks (a plane fit per point as MLS does, but the points are not projected).
  plane     segment_plane [RANSAC, distance_threshold_m 0.005, max_iterations 200,
            confidence 0.999].
  remove    drop the table: keep points more than 6 mm above the plane [table_margin_m 0.006],
            the normal turned toward the side holding most off-plane points (numpy).
  cluster   cluster_dbscan with eps 1 cm, min_points 1, then clusters under 40 points dropped
            [max_edge_m 0.01, min_object_points 40]. With min_points 1 every point is a core
            point, so DBSCAN's clusters are the connected components of the "closer than eps"
            graph, the same kind of segmentation as graspsim's components of the Delaunay mesh
            with edges up to 1 cm (not the same graph: a Delaunay mesh of a 2.5D scan links
            fewer pairs). DBSCAN's min_points is a density threshold, not a cluster size: 40
            points within 1 cm at a 4 mm spacing (about 20 per 1 cm disc) would make most
            surface points noise.
  objects   per cluster, in the table frame: the table-aligned box (z = table normal, x/y the
            minimum-area rectangle of the top view's convex hull), its centre c, and the 2D
            convex hull of the 4 mm slab through c parallel to the table [slab_thickness_m
            0.004, min_slab_points 5]. graspsim's slab is parallel to the object's top plane
            (a RANSAC fit Open3D would need another segment_plane for) and it trims stray extreme
            points; both are left out. The 2D hulls use Open3D's 3D hull (qhull): the 2D points
            extruded into a prism, whose hull vertices project onto the 2D hull's vertices.

graspsim's stage 4 (the grasp-angle sweep) and the gripper collision checks of stage 3 have no
Open3D counterpart and are not run here, so Open3D does less work than graspsim's overall time.
"""

import argparse
import json
import statistics
import sys
import time

import numpy as np
import open3d as o3d

# graspsim defaults (src/cloud/filter.rs, src/cloud/smooth.rs, src/segment/*.rs, src/grasp/points.rs).
VOXEL_M = 0.004
OUTLIER_K = 8
OUTLIER_STD_RATIO = 2.5
SMOOTH_RADIUS_M = 0.008
RANSAC_THRESHOLD_M = 0.005
RANSAC_ITERATIONS = 200
RANSAC_CONFIDENCE = 0.999
TABLE_MARGIN_M = 0.006
MAX_EDGE_M = 0.01
MIN_OBJECT_POINTS = 40
SLAB_THICKNESS_M = 0.004
MIN_SLAB_POINTS = 5

STEPS = ["crop", "voxel", "outlier", "normals", "plane", "remove", "cluster", "objects"]


def pcd_viewpoint(path):
    """The translation of a PCD file's VIEWPOINT line (PCL's default: the origin)."""
    viewpoint = np.zeros(3)
    with open(path, "rb") as f:
        for _ in range(64):
            line = f.readline()
            if not line:
                break
            words = line.decode("ascii", "replace").split()
            if words and words[0] == "VIEWPOINT" and len(words) >= 4:
                viewpoint = np.array([float(w) for w in words[1:4]])
            if words and words[0] == "DATA":
                break
    return viewpoint


def hull2d(xy):
    """Vertices of the 2D convex hull of `xy` (n x 2), counter-clockwise.

    Open3D has only a 3D hull; the points are extruded into a prism of height comparable to their
    extent (so qhull sees a well-conditioned solid) and the hull's vertices are taken modulo n.
    Fewer than 3 points or collinear points give the distinct points back unordered.
    """
    n = len(xy)
    if n < 3:
        return xy
    height = max(float(np.ptp(xy, axis=0).max()), 1e-3)
    prism = np.vstack([np.column_stack([xy, np.zeros(n)]), np.column_stack([xy, np.full(n, height)])])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(prism))
    try:
        _, idx = cloud.compute_convex_hull()
    except RuntimeError:
        return np.unique(xy, axis=0)
    vertices = xy[np.unique(np.asarray(idx) % n)]
    centre = vertices.mean(axis=0)
    order = np.argsort(np.arctan2(vertices[:, 1] - centre[1], vertices[:, 0] - centre[0]))
    return vertices[order]


def min_area_rectangle(hull):
    """(centre, half extents, axis angle) of the minimum-area rectangle around a 2D hull, by trying
    each hull edge's direction (rotating calipers, vectorised)."""
    if len(hull) < 3:
        lo, hi = hull.min(axis=0), hull.max(axis=0)
        return (lo + hi) / 2, (hi - lo) / 2, 0.0
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.arctan2(edges[:, 1], edges[:, 0])
    cos, sin = np.cos(angles), np.sin(angles)
    u = hull @ np.vstack([cos, sin])  # coordinate along each candidate direction
    v = hull @ np.vstack([-sin, cos])  # and across it
    areas = np.ptp(u, axis=0) * np.ptp(v, axis=0)
    k = int(np.argmin(areas))
    cu, cv = (u[:, k].min() + u[:, k].max()) / 2, (v[:, k].min() + v[:, k].max()) / 2
    centre = np.array([cu * cos[k] - cv * sin[k], cu * sin[k] + cv * cos[k]])
    return centre, np.array([np.ptp(u[:, k]) / 2, np.ptp(v[:, k]) / 2]), float(angles[k])


def table_frame(normal):
    """Rows u, v, n: an orthonormal frame whose third axis is the table normal."""
    n = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return np.vstack([u, np.cross(n, u), n])


def object_geometry(points, frame):
    """Table-aligned box and the slab hull of one cluster (points n x 3, cloud frame)."""
    local = points @ frame.T
    top_view = hull2d(local[:, :2])
    centre2, half2, angle = min_area_rectangle(top_view)
    z_lo, z_hi = local[:, 2].min(), local[:, 2].max()
    centre_local = np.array([centre2[0], centre2[1], (z_lo + z_hi) / 2])
    in_slab = np.abs(local[:, 2] - centre_local[2]) <= SLAB_THICKNESS_M / 2
    slab = local[in_slab, :2]
    hull = hull2d(slab) if len(slab) >= MIN_SLAB_POINTS else np.empty((0, 2))
    return {
        "centre": (frame.T @ centre_local).tolist(),
        "half_extents": [float(half2[0]), float(half2[1]), float((z_hi - z_lo) / 2)],
        "angle_rad": angle,
        "n_points": len(points),
        "n_slab_points": int(in_slab.sum()),
        "n_hull": len(hull),
    }


def run_once(cloud, crop_box, viewpoint, dbscan_min_points):
    """One pass of all steps; (per-step ms, counts, objects)."""
    ms = {}
    counts = {}

    def lap(name, t0):
        ms[name] = (time.perf_counter() - t0) * 1e3

    t = time.perf_counter()
    cropped = cloud.crop(crop_box)
    lap("crop", t)
    counts["after_crop"] = len(cropped.points)

    t = time.perf_counter()
    down = cropped.voxel_down_sample(VOXEL_M)
    lap("voxel", t)
    counts["after_voxel"] = len(down.points)

    t = time.perf_counter()
    filtered, _ = down.remove_statistical_outlier(nb_neighbors=OUTLIER_K + 1, std_ratio=OUTLIER_STD_RATIO)
    lap("outlier", t)
    counts["after_outlier"] = len(filtered.points)

    t = time.perf_counter()
    filtered.estimate_normals(o3d.geometry.KDTreeSearchParamRadius(SMOOTH_RADIUS_M))
    filtered.orient_normals_towards_camera_location(viewpoint)
    lap("normals", t)

    t = time.perf_counter()
    model, inliers = filtered.segment_plane(
        distance_threshold=RANSAC_THRESHOLD_M,
        ransac_n=3,
        num_iterations=RANSAC_ITERATIONS,
        probability=RANSAC_CONFIDENCE,
    )
    lap("plane", t)
    counts["plane_inliers"] = len(inliers)

    t = time.perf_counter()
    pts = np.asarray(filtered.points)
    normal = np.asarray(model[:3], dtype=float)
    scale = np.linalg.norm(normal)
    normal, offset = normal / scale, model[3] / scale
    dist = pts @ normal + offset
    off_plane = np.abs(dist) > TABLE_MARGIN_M
    if np.count_nonzero(dist[off_plane] > 0) < np.count_nonzero(dist[off_plane] < 0):
        normal, offset, dist = -normal, -offset, -dist
    above = np.flatnonzero(dist > TABLE_MARGIN_M)
    objects_cloud = filtered.select_by_index(above)
    lap("remove", t)
    counts["after_table"] = len(objects_cloud.points)

    t = time.perf_counter()
    labels = np.asarray(objects_cloud.cluster_dbscan(eps=MAX_EDGE_M, min_points=dbscan_min_points))
    sizes = np.bincount(labels[labels >= 0]) if np.any(labels >= 0) else np.zeros(0, dtype=int)
    keep = np.flatnonzero(sizes >= MIN_OBJECT_POINTS)
    lap("cluster", t)
    counts["clusters"] = len(keep)

    t = time.perf_counter()
    frame = table_frame(normal)
    obj_pts = np.asarray(objects_cloud.points)
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], keep)
    objects = [object_geometry(obj_pts[order[s : s + sizes[k]]], frame) for s, k in zip(starts, keep)]
    lap("objects", t)
    return ms, counts, objects


def parse_crop(text):
    values = [float(v) for v in text.split(",")]
    if len(values) != 6 or any(values[i] > values[i + 3] for i in range(3)):
        raise argparse.ArgumentTypeError("expected xmin,ymin,zmin,xmax,ymax,zmax (metres, min <= max)")
    return values


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("cloud", help="point cloud file (PCD or PLY)")
    parser.add_argument("--runs", type=int, default=5, help="timed runs; medians are reported (default 5)")
    parser.add_argument("--crop", type=parse_crop, help="workspace box xmin,ymin,zmin,xmax,ymax,zmax, metres")
    parser.add_argument(
        "--dbscan-min-points", type=int, default=1, help="DBSCAN density threshold (default 1, see above)"
    )
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs: expected at least 1")

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    o3d.utility.random.seed(0)
    cloud = o3d.io.read_point_cloud(args.cloud, remove_nan_points=True, remove_infinite_points=True)
    if len(cloud.points) == 0:
        print(f"open3d_peer.py: {args.cloud}: no finite points read", file=sys.stderr)
        return 1
    if args.crop:
        lo, hi = args.crop[:3], args.crop[3:]
    else:
        bounds = cloud.get_axis_aligned_bounding_box()
        lo, hi = bounds.min_bound - 1e-3, bounds.max_bound + 1e-3
    crop_box = o3d.geometry.AxisAlignedBoundingBox(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
    viewpoint = pcd_viewpoint(args.cloud) if args.cloud.lower().endswith(".pcd") else np.zeros(3)

    per_step = {s: [] for s in STEPS}
    totals = []
    for _ in range(args.runs):
        ms, counts, objects = run_once(cloud, crop_box, viewpoint, args.dbscan_min_points)
        for s in STEPS:
            per_step[s].append(ms[s])
        totals.append(sum(ms.values()))

    print(
        json.dumps(
            {
                "cloud": args.cloud,
                "points": len(cloud.points),
                "open3d": o3d.__version__,
                "runs": args.runs,
                "steps_ms": {s: statistics.median(v) for s, v in per_step.items()},
                "overall_ms": statistics.median(totals),
                "overall_runs_ms": totals,
                "counts": counts,
                "objects": objects,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
