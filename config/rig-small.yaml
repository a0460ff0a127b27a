# The default simulated head (rig.yaml) with cameras at a quarter of the resolution: 320x256, the
# same optics, poses and noise. Quick to trace: for the service tests and the VM tests, where the
# head runs under emulation. Format: docs/config.md.
# Units: mm, px, degrees. Poses: position_mm, rotation_deg = [rx, ry, rz],
# R = Rz * Ry * Rx. Format: docs/config.md.
cameras:
  width: 320
  height: 256
  left:  {fx: 400.0, fy: 400.125, cx: 160.425, cy: 126.9, dist: [-0.085, 0.11, 0.0004, -0.0003, 0.0]}
  right: {fx: 400.95, fy: 401.025, cx: 158.85, cy: 128.475, dist: [-0.081, 0.10, -0.0002, 0.0005, 0.0]}
  baseline_mm: 150.0
  vergence_deg: 8.0                      # total toe-in of the two optical axes
  right_extra_rotation_deg: [0.15, -0.1, 0.2]  # assembly tolerance of the right camera
projector:
  width: 1280
  height: 800
  fx: 1100.0
  fy: 1100.0
  cx: 640.0
  cy: 400.0
  gamma: 2.2
  blur_sigma_px: 0.8                     # projector defocus, projector px
  black_level: 0.004                     # DLP contrast about 250:1
  position_mm: [0.0, -30.0, 0.0]         # in the head frame (x toward the right camera)
  rotation_deg: [0.0, 0.0, 0.0]
radiometry:
  gain_dn: 380.0          # DN for albedo 1, full white, normal incidence at reference_mm
  reference_mm: 600.0
  ambient: 0.04           # ambient light, fraction of full projector white
  dark_dn: 3.0
  read_noise_dn: 1.6      # sigma
  electrons_per_dn: 20.0  # shot noise
  blur_sigma_px: 0.8      # lens defocus and pixel crosstalk
  frame_period_ms: 8.333  # one 8-bit pattern at 120 Hz
mount:                    # head frame in the robot base frame: 600 mm above the table, looking down
  position_mm: [0.0, 0.0, 600.0]
  rotation_deg: [180.0, 0.0, 0.0]
noise_seed: 1
tool_mount:               # when the head rides on the robot: head frame in the flange frame
  position_mm: [0.0, -60.0, 120.0]
  rotation_deg: [0.0, 0.0, 90.0]
