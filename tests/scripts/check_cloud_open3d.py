#!/usr/bin/python3
"""Independent check of a seamhead PLY with Open3D (nobody here wrote it):
reads the cloud, fits a plane by RANSAC and compares it with the expected
plate. Prints one line; exits 1 if a check fails, 77 if Open3D is missing.

usage: check_cloud_open3d.py cloud.ply expected_points tilt_deg
"""
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError:
    print("open3d not available")
    sys.exit(77)

path, expected, tilt = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
pc = o3d.io.read_point_cloud(path)
n = len(pc.points)
plane, inliers = pc.segment_plane(distance_threshold=0.5, ransac_n=3, num_iterations=300)
normal = np.array(plane[:3]) / np.linalg.norm(plane[:3])
if normal[2] < 0:
    normal, plane = -normal, [-v for v in plane]
truth = np.array([0.0, -np.sin(np.radians(tilt)), np.cos(np.radians(tilt))])
angle = np.degrees(np.arccos(min(1.0, float(normal @ truth))))
offset = plane[3] / np.linalg.norm(plane[:3])
share = len(inliers) / max(n, 1)
print(f"open3d: {n} points, plane normal off by {angle:.4f} deg, offset {offset:.4f} mm, "
      f"{100 * share:.2f} % within 0.5 mm")
ok = n == expected and angle < 0.1 and abs(offset) < 0.2 and share > 0.95
sys.exit(0 if ok else 1)
