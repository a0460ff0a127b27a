# seamhead-head on two vivid virtual cameras (Linux's V4L2 test driver, loaded with
# "modprobe vivid n_devs=2 node_types=0x1,0x1"): the V4L2 backend end to end without
# hardware. The VM tests use it (docs/linux-backends.md):
#   build/bin/seamhead-head --config config/head-vivid.yaml --probe
#   build/bin/seamhead-head --config config/head-vivid.yaml --once --out out/vivid
# Free-running cameras (no trigger line), no projector: the scan completes, its depth
# means nothing. Keys: docs/config.md ("Head configuration"). Paths are relative to this file.
backend: v4l2
camera:
  left:  {device: /dev/video0}               # by path
  right: {device: "platform:vivid-001"}      # by the bus_info VIDIOC_QUERYCAP reports
  width: 320
  height: 180
  format: grey
  frame_interval: [1, 30]
  buffers: 4
  pair_tolerance_us: 0        # free-running vivid streams of any phase: pair by sequence number
  restart_after_timeouts: 2
  reopen_after_restarts: 3
gpio:
  trigger: none               # free-running cameras: the null line
  scan_request: none
projector: none               # the null projector: always ready, shows nothing
calibration: vivid-calib.yaml
scan: vivid-scan.yaml
threads: 0
