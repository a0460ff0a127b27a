# Scan configuration: patterns, capture plan, matcher, working range.
# Format: docs/config.md.
patterns:
  levels: 4                # dual saw-tooth levels: 2 frames each
  coarsest_period_px: 128  # projector px; halves with each level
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
working_range_mm: [520, 700]  # depth along the rectified left optical axis
filter:
  speckle_min_region_px: 64  # smaller disparity islands are removed
  speckle_max_step_px: 1.0
rectify:
  alpha: 0.0               # 0: rectified images hold only valid pixels
