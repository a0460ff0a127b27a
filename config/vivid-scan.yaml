# Scan settings for config/head-vivid.yaml (format: docs/config.md). vivid has no
# projector: the patterns only set the frame count (8 pattern frames, uniform, dark).
patterns:
  levels: 4
  coarsest_period_px: 128
capture:
  uniform: true
  dark: true
  frame_timeout_ms: 200    # vivid streams every 33 ms; the dequeue timeout of each frame
  trigger_pulse_us: 100    # no trigger line (none): the pulse goes nowhere
matcher:
  window_radius: 2
  min_swing_dn: 10
  saturation_dn: 250
  lr_tolerance_px: 1
  min_correlation: 0.5
  uniqueness_percent: 0
  normalize_radius: 2
working_range_mm: [400, 800]  # f 400 px, baseline 100 mm: disparities 50..100
filter:
  speckle_min_region_px: 64
  speckle_max_step_px: 1.0
rectify:
  alpha: 0.0
