# seamhead-head for the browser test (tests/web/test_browser.py): the simulated head looking at the fixture,
# the operator page on any free port (logged) with the page in control (service.control: local) and token "test-token".
#   build/bin/seamhead-head --config tests/web/head-web.yaml --sim config/scenes/fixture.yaml
# Paths are relative to this file; the keys are in docs/web.md.
backend: sim
sim:
  rig: ../../config/rig.yaml
  scene: ../../config/scenes/fixture.yaml
calibration: rig-truth
scan: ../../config/scan.yaml
threads: 0

service:
  control: local            # the page's commands are taken (source host)
  watchdog_ms: 20000
  on_stop: abort            # SIGTERM at the end of the test: do not wait for a scan
  mount: static

modbus:
  enabled: false            # not needed here; 502/1502 may be in use by other tests

web:
  enabled: true
  bind: 127.0.0.1
  port: 0                   # any free port: the head logs it, the test reads it from the log
  token: test-token
  # www_dir: default, the source tree's firmware/web/www
  three_dir: /usr/share/javascript/three
  image_scale: 2
  cloud_step: 4
