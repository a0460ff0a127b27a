#!/usr/bin/python3
"""Independent checks with Open3D (nobody here wrote it) of a plate scan's
mesh.ply and of seamhead's plane fit: reads the mesh, compares its vertex and
face counts with result.json and checks that the vertices lie on the plate;
fits the cloud's plane with Open3D (RANSAC, then a least-squares refit of its
inliers) and compares it with the largest plane primitive in result.json.
Prints one line per check; exits 1 if a check fails, 77 if Open3D is missing.

usage: check_mesh_open3d.py <scan dir> tilt_deg
"""
import json
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError:
    print("open3d not available")
    sys.exit(77)

out, tilt = sys.argv[1], float(sys.argv[2])
result = json.load(open(out + "/result.json"))
mesh = o3d.io.read_triangle_mesh(out + "/mesh.ply")
v, f = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
truth = np.array([0.0, -np.sin(np.radians(tilt)), np.cos(np.radians(tilt))])
dist = np.abs(v @ truth)
ok = len(v) == result["mesh"]["vertices"] and len(f) == result["mesh"]["faces"] and len(f) > 100000
ok = ok and f.min() >= 0 and f.max() < len(v) and np.percentile(dist, 99) < 1.5
print(f"open3d mesh: {len(v)} vertices, {len(f)} faces (result.json: {result['mesh']['vertices']}, "
      f"{result['mesh']['faces']}), 99 % of vertices within {np.percentile(dist, 99):.3f} mm of the plate")

pc = o3d.io.read_point_cloud(out + "/cloud.ply")
plane, inliers = pc.segment_plane(distance_threshold=0.5, ransac_n=3, num_iterations=300)
p = np.asarray(pc.points)[inliers]
c = p.mean(axis=0)
n = np.linalg.eigh(np.cov((p - c).T))[1][:, 0]  # least-squares refit of Open3D's inliers
planes = [q for q in result["primitives"] if q["type"] == "plane"]
if not planes:
    print("no plane primitive in result.json")
    sys.exit(1)
ours = max(planes, key=lambda q: q["inliers"])
nn = np.array(ours["normal"])
angle = np.degrees(np.arccos(min(1.0, abs(float(nn @ n)))))
offset = abs(float(n @ (np.array(ours["point_mm"]) - c)))
print(f"open3d plane vs seamhead's: normals {angle:.4f} deg apart, seamhead's centroid {offset:.4f} mm from "
      f"Open3D's plane ({len(inliers)} Open3D inliers, {ours['inliers']} seamhead inliers)")
ok = ok and angle < 0.02 and offset < 0.05
sys.exit(0 if ok else 1)
