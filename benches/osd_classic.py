#!/usr/bin/env python3
"""The classic segmentation pipeline in Open3D 0.20, for the segmentation benchmark
(benches/segscore.sh; not part of CI).

For each input cloud (an organised mOSD PCD: 640 x 480, NaN where the Kinect saw nothing) it
writes OUT/<stem>.open3d.pcd: the same points in the same order (binary PCD, x y z label,
PCL's PointXYZL; NaN pixels kept in place) with per-point labels in graspsim's convention
(0 not an object, 1 the table, 2.. the clusters), which `graspsim segscore --pred-from
open3d=OUT` scores with the same code as graspsim's own segmenters. The file's `label` field
(the ground truth) is never read: Open3D's reader keeps x y z only.

The pipeline, as the issue names it (Open3D 0.20, 4 mm voxels, RANSAC plane, DBSCAN 15 mm), with
Open3D's own tutorial values ("Point cloud" tutorial, sections "Plane segmentation" and "DBSCAN
clustering") for everything the issue does not fix:

  voxel     voxel_down_sample_and_trace, 4 mm (the planner's voxel), so that every input point
            knows its voxel: a point's label is its voxel's.
  plane     segment_plane(distance_threshold 0.01, ransac_n 3, num_iterations 1000): the
            tutorial's values; its inliers are the table (label 1).
  cluster   cluster_dbscan(eps 0.015, min_points 10) on the other points: eps the issue's, the
            density threshold the tutorial's; DBSCAN's noise is label 0.

Open3D's RANSAC draws from its own generator, seeded once (o3d.utility.random.seed(0)) before
each cloud, so a run gives the same labels every time.
"""

import argparse
import os
import sys

import numpy as np
import open3d as o3d

VOXEL_M = 0.004
PLANE_THRESHOLD_M = 0.01
PLANE_RANSAC_N = 3
PLANE_ITERATIONS = 1000
DBSCAN_EPS_M = 0.015
DBSCAN_MIN_POINTS = 10


def classic_labels(points):
    """Per-point labels (uint32, one per row of `points`, n x 3 with NaN rows) of the classic
    pipeline: 0 invalid or noise, 1 the plane, 2.. the DBSCAN clusters."""
    labels = np.zeros(len(points), dtype=np.uint32)
    finite = np.flatnonzero(np.isfinite(points).all(axis=1))
    if len(finite) < PLANE_RANSAC_N:
        return labels
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[finite]))
    lo, hi = cloud.get_min_bound() - VOXEL_M, cloud.get_max_bound() + VOXEL_M
    voxels, _, members = cloud.voxel_down_sample_and_trace(VOXEL_M, lo, hi, False)
    voxel_label = np.zeros(len(voxels.points), dtype=np.uint32)
    if len(voxels.points) >= PLANE_RANSAC_N:
        _, inliers = voxels.segment_plane(PLANE_THRESHOLD_M, PLANE_RANSAC_N, PLANE_ITERATIONS)
        inliers = np.asarray(inliers, dtype=int)
        voxel_label[inliers] = 1
        rest = np.setdiff1d(np.arange(len(voxels.points)), inliers)
        if len(rest):
            clusters = np.asarray(voxels.select_by_index(rest).cluster_dbscan(DBSCAN_EPS_M, DBSCAN_MIN_POINTS))
            voxel_label[rest] = np.where(clusters >= 0, clusters + 2, 0).astype(np.uint32)
    for v, idx in enumerate(members):
        labels[finite[np.asarray(idx, dtype=int)]] = voxel_label[v]
    return labels


def pcd_shape(path):
    """(WIDTH, HEIGHT) of a PCD file's header."""
    width, height = None, 1
    with open(path, "rb") as f:
        for _ in range(64):
            words = f.readline().decode("ascii", "replace").split()
            if words and words[0] == "WIDTH":
                width = int(words[1])
            elif words and words[0] == "HEIGHT":
                height = int(words[1])
            elif words and words[0] == "DATA":
                break
    return width, height


def write_labels(path, points, labels, width, height):
    """A binary PCD v0.7 with FIELDS x y z label (PCL's PointXYZL), atomically."""
    record = np.zeros(len(points), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<u4")])
    record["x"], record["y"], record["z"] = points[:, 0], points[:, 1], points[:, 2]
    record["label"] = labels
    if width is None or width * height != len(points):
        width, height = len(points), 1
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z label\nSIZE 4 4 4 4\n"
        f"TYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {len(points)}\nDATA binary\n"
    )
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(record.tobytes())
    os.replace(tmp, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("clouds", nargs="+", help="PCD files (organised, NaN pixels kept)")
    parser.add_argument("--out", required=True, help="directory for <stem>.open3d.pcd")
    args = parser.parse_args()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    os.makedirs(args.out, exist_ok=True)
    for path in args.clouds:
        o3d.utility.random.seed(0)
        cloud = o3d.io.read_point_cloud(path, remove_nan_points=False, remove_infinite_points=False)
        points = np.asarray(cloud.points, dtype=float)
        width, height = pcd_shape(path)
        if len(points) == 0:
            print(f"osd_classic.py: {path}: no points read", file=sys.stderr)
            return 1
        labels = classic_labels(points)
        stem = os.path.splitext(os.path.basename(path))[0]
        write_labels(os.path.join(args.out, f"{stem}.open3d.pcd"), points, labels, width, height)
        print(f"{stem}: {int(labels.max(initial=1)) - 1} clusters", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
