# The simulated head with the operator page (docs/web.md): open http://localhost:8080/ and trigger
# scans from the page (it holds control here: service.control local).
#   build/bin/seamhead-head --config config/head-operator.yaml
# Paths are relative to this file.
backend: sim
sim:
  rig: rig.yaml
  scene: scenes/saddle.yaml   # two pipes welded at right angles: primitives and a saddle seam
calibration: rig-truth
scan: scan.yaml
threads: 0
service:
  control: local              # the page's commands are the head's (a PLC's would be refused)
modbus:
  port: 1502                  # the PLC can still read the results (its commands are refused)
web:
  port: 8080
  token: sim-operator         # commands need it; on a real head choose your own, or leave it empty
