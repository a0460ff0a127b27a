# Scan configuration: patterns, capture plan, matcher, working range.
# Format: docs/config.md.
patterns:                  # what the projector casts (docs/config.md); also scan-sinusoid.yaml, scan-random.yaml
  type: sawtooth           # multi-level dual saw-tooth
  levels: 5                # dual saw-tooth levels: 2 frames each (finest period 8 px: docs/accuracy.md)
  coarsest_period_px: 128  # projector px; halves with each level (period_ratio 2)
  phase_offsets: false     # true staggers the levels' wraps: measured worse on the simulated scenes
  image_px_per_projector_px: 1.45  # simulated rig: rectified fx 1635 / projector fx 1100 = 1.49; a real head: measure it
capture:
  uniform: true            # one fully lit frame (seam detection, point colour)
  dark: true               # one frame with the projector off (ambient)
  frame_timeout_ms: 200
matcher:
  window_radius: 2         # 5x5 px window
  min_swing_dn: 10         # temporal max-min below this: shadow / unlit
  saturation_dn: 250       # any frame at or above this: saturated
  lr_tolerance_px: 1
  min_correlation: 0.5     # window correlation of the best match
  uniqueness_percent: 0    # 0: off (saw-tooth periods look alike by design)
  normalize_radius: 2      # pixels are normalized by the RMS temporal deviation of their 5x5 neighbourhood
  subpixel: symmetric_gradient  # or parabola (biased near the patterns' wraps); docs/config.md
  min_centre_correlation: 0.8   # the pixel's own temporal correlation at its match (depth edges)
  max_window_step_px: 2.0       # neighbours this far apart mark a depth edge; windows holding one are rejected
  max_flagged_near: 5           # unlit/saturated pixels both windows may hold (their zeros bias the cost)
  slant_min_slope: 0.1          # px/px: steeper pixels are solved again with a slanted window
  plane_window_radius: 4        # 9x9 px: pixels whose whole 9x9 neighbourhood lies on their plane are measured again with it
  fill_min_centre_correlation: 0.9  # rejected pixels beside valid ones, measured from the neighbour's plane
  max_disparity_sigma_px: 0.09  # estimated deviation above this: too noisy to be a measurement, invalid
working_range_mm: [520, 700]  # depth along the rectified left optical axis
filter:
  speckle_min_region_px: 64  # smaller disparity islands are removed
  speckle_max_step_px: 1.0
rectify:
  alpha: 0.0               # 0: rectified images hold only valid pixels
smoothing:                 # edge-preserving (Perona-Malik) diffusion of the disparity map
  enabled: false           # off: the matcher's figures stand as measured
  iterations: 10
  k_px: 0.5                # edge-stopping strength: differences well above K hardly diffuse
  lambda: 0.2              # step, <= 0.25
  max_step_px: 1.0         # no flux across a larger disparity step (depth edges stay sharp)
mesh:
  enabled: true            # mesh.ply: two triangles per valid 2x2 cell of the point grid
  step: 2                  # grid decimation
  max_jump_mm: 2.0         # no triangle across a depth jump larger than this
workpiece:
  enabled: true            # segmentation into surfaces and plane / cylinder / quadric fits
  step: 4                  # segmentation grid decimation, px
  max_angle_deg: 10        # region growing: normal vs the region's plane
  max_distance_mm: 1.0     # region growing: point vs the region's plane
  min_region_pixels: 200   # smaller regions get no primitive
seams:                     # weld seams: result.json `seams`, seam_<i>.csv (docs/result.md)
  enabled: true
  butt: true               # a visible gap, found in the uniformly lit images
  gapless: true            # fillet, lap and saddle joints from the workpiece model
  spacing_mm: 1.0          # path points along arc length
  min_length_mm: 10        # shorter pieces are dropped
  max_gap_px: 10           # widest gap in the image, px
  min_contrast_dn: 15      # gap darkness against the surface beside it (bottom-hat DN)
  surface_tolerance_mm: 0.5
  smoothing_mm: 4          # B-spline smoothing scale
# job:                     # a taught seam and fit-up tolerances (docs/config.md)
#   taught_seam: taught.csv
#   gap_mm: [0.5, 2.5]
#   max_mismatch_mm: 0.5
#   max_deviation_mm: 1.0
