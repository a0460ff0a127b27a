#!/usr/bin/python3
"""Independent check of seamhead's plane fit (algo/fit_plane.h) with Open3D (nobody here wrote it):
reads the points, lets Open3D find the plane (RANSAC, then its mean and covariance of the inliers and
the covariance's smallest eigenvector), and compares it with seamhead's plane. Prints one line; exits
1 if they differ by more than 0.01 deg / 0.01 mm, 77 if Open3D is missing.

usage: check_plane_fit_open3d.py points.xyz nx ny nz px py pz
"""
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError:
    print("open3d not available")
    sys.exit(77)

path = sys.argv[1]
ours_n = np.array([float(v) for v in sys.argv[2:5]])
ours_p = np.array([float(v) for v in sys.argv[5:8]])
pts = np.loadtxt(path)
pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
o3d.utility.random.seed(1)
plane, inliers = pc.segment_plane(distance_threshold=0.5, ransac_n=3, num_iterations=500)
mean, cov = pc.select_by_index(inliers).compute_mean_and_covariance()
w, v = np.linalg.eigh(cov)
normal = v[:, 0] / np.linalg.norm(v[:, 0])
if normal @ ours_n < 0:
    normal = -normal
angle = np.degrees(np.arccos(min(1.0, float(abs(normal @ ours_n)))))
offset = float(normal @ (ours_p - mean))
print(f"open3d: {len(pts)} points, {len(inliers)} RANSAC inliers; seamhead's plane normal off by {angle:.5f} deg, "
      f"its point {offset:+.5f} mm off Open3D's plane")
sys.exit(0 if angle < 0.01 and abs(offset) < 0.01 else 1)
