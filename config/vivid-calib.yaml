%YAML:1.0
---
# A made-up calibration of the size vivid streams (320x180) for config/head-vivid.yaml:
# two ideal pinhole cameras (f = 400 px, no distortion), 100 mm apart, parallel.
# vivid shows test patterns, not a scene: depth from it means nothing. The keys are
# those of a real calib.yaml (docs/capture-format.md).
image_width: 320
image_height: 180
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 400., 0., 160., 0., 400., 90., 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 400., 0., 160., 0., 400., 90., 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -100., 0., 0. ]
