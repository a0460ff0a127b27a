# seamhead-head configuration for the simulated head (docs/config.md, "Head configuration").
#   build/bin/seamhead-head --config config/head-sim.yaml --once --out out/head
# Paths are relative to this file.
backend: sim                # sim: the simulated sensor head behind the HAL
sim:
  rig: rig.yaml             # optics, poses, radiometry of the simulated head
  scene: scenes/plate.yaml  # what it looks at
calibration: rig-truth      # rig-truth (the rig's exact calibration) or a calib.yaml path
scan: scan.yaml             # scan settings: a file, or the same keys inline as a mapping
# working_range_mm: [520, 700]   # optional: overrides the scan settings' working range
threads: 0                  # worker threads for rendering, rectification and matching; 0: one per core

# The service (seamhead-head --config config/head-sim.yaml without --once), docs/service.md.
service:
  control: modbus           # who holds control: modbus, can, gpio (scan-request line), local
  watchdog_ms: 20000        # a stage running longer is a fault (watchdog)
  on_stop: finish           # SIGTERM: finish the scan in progress (or abort)
  mount: static             # static, or flange: a trigger's flange pose moves results to the base frame
modbus:
  port: 1502                # 502 on a head; 1502 here so that no privileges are needed
  max_clients: 8
