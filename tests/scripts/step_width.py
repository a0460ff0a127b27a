#!/usr/bin/python3
"""Width (px) of the 10-90 % transition of disparity steps (the box scene's edges) in
disparity.png files: how sharp depth edges stay, with and without smoothing.
usage: step_width.py disparity.png [...]"""
import open3d as o3d, numpy as np, sys
def widths(path):
    d = np.asarray(o3d.io.read_image(path)).astype(float) / 16.0
    res = []
    for y in range(300, 800, 4):
        row = d[y]
        for x in range(10, row.size - 10):
            a, b = row[x - 6:x - 2], row[x + 3:x + 7]
            if (a == 0).any() or (b == 0).any(): continue
            lo, hi = a.mean(), b.mean()
            if abs(hi - lo) < 8: continue  # a depth step of the box (several px of disparity)
            seg = row[x - 6:x + 7]
            if (seg == 0).any(): continue
            t = (seg - lo) / (hi - lo)
            res.append(int(((t > 0.1) & (t < 0.9)).sum()))
            break
    return np.array(res)
for p in sys.argv[1:]:
    w = widths(p)
    print(p, "edges", len(w), "mean 10-90 % width px", round(w.mean(), 3) if len(w) else None)
