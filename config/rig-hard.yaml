# The default simulated head (rig.yaml) made harder, as a real head is: the
# projector's gamma 2.6 instead of 2.2 (uncorrected, as on every rig), the
# projector and the cameras focused at 600 mm and visibly defocused at the
# ends of the 520-700 mm working range, and lenses with thin-prism and r^8
# distortion the 5-coefficient model cannot describe: the rig's true
# calibration is the best 5-coefficient fit, off by about 0.1-0.2 px RMS.
# Units: mm, px, degrees. Poses: position_mm, rotation_deg = [rx, ry, rz],
# R = Rz * Ry * Rx. Format: docs/config.md.
cameras:
  width: 1280
  height: 1024
  left:
    {fx: 1600.0, fy: 1600.5, cx: 643.2, cy: 509.1, dist: [-0.085, 0.11, 0.0004, -0.0003, 0.0],
     extra_dist: {k4: 0.4, s1: 0.0015, s2: 0.0, s3: -0.001, s4: 0.0}}   # beyond the model (true lens)
  right:
    {fx: 1603.8, fy: 1604.1, cx: 636.9, cy: 515.4, dist: [-0.081, 0.10, -0.0002, 0.0005, 0.0],
     extra_dist: {k4: -0.3, s1: -0.001, s2: 0.002, s3: 0.0012, s4: -0.001}}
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
  gamma: 2.6
  blur_sigma_px: 0.8                     # projector blur in focus, projector px
  focus_mm: 600.0                        # projector depth in focus
  defocus_px_mm: 6000.0                  # sigma + 6000 |1/z - 1/600|: +1.5 px at 520 mm, +1.4 px at 700 mm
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
  blur_sigma_px: 0.8      # lens blur in focus and pixel crosstalk
  focus_mm: 600.0         # camera depth in focus
  defocus_px_mm: 4000.0   # sigma + 4000 |1/z - 1/600|: +1.0 px at 520 mm, +0.95 px at 700 mm
  frame_period_ms: 8.333  # one 8-bit pattern at 120 Hz
mount:                    # head frame in the robot base frame: 600 mm above the table, looking down
  position_mm: [0.0, 0.0, 600.0]
  rotation_deg: [180.0, 0.0, 0.0]
noise_seed: 1
tool_mount:               # when the head rides on the robot: head frame in the flange frame
  position_mm: [0.0, -60.0, 120.0]
  rotation_deg: [0.0, 0.0, 90.0]
