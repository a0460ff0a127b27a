#!/bin/sh
# seamhead-head on two vivid devices, inside QEMU (scripts/vm/vmtest packs it with
# the shared libraries ldd lists and config/head-vivid.yaml, vivid-calib.yaml,
# vivid-scan.yaml under /test/config; vivid loaded with n_devs=2 node_types=0x1,0x1).
#   --probe  lists both vivid devices with their formats and where left/right resolve
#   --once   captures through the V4L2 backend and completes a scan (exit 0, a summary
#            line with a point count, result.json and cloud.ply; the depth means nothing)
#   a wrong device id, a wrong node, a frame interval vivid does not offer, a trigger
#   control vivid lacks, a GPIO chip this VM lacks: exit 1 and one error line each.
# Busybox sh; prints one line per check and "vm_head_vivid: N passed, M failed".
cd /test || exit 1
passed=0 failed=0
check() {  # check <0 = ok> <what>
  if [ "$1" = 0 ]; then echo "ok   - $2"; passed=$((passed + 1)); else echo "FAIL - $2"; failed=$((failed + 1)); fi
}
ms() { awk '{ printf "%d", $1 * 1000 }' /proc/uptime; }
cfg=config/head-vivid.yaml

t0=$(ms)
./seamhead-head --config $cfg --probe > probe.out 2>&1
rc=$?
t1=$(ms)
sed 's/^/  | /' probe.out
check $([ $rc = 0 ]; echo $?) "--probe exits 0 ($rc) after $((t1 - t0)) ms"
n=$(grep -c ': driver vivid' probe.out)
check $([ "$n" = 2 ]; echo $?) "--probe lists two vivid devices ($n)"
check $(grep -q "^camera left  '/dev/video0' -> /dev/video0 (driver vivid" probe.out; echo $?) "left is /dev/video0"
check $(grep -q "^camera right 'platform:vivid-001' -> /dev/video1 (driver vivid" probe.out; echo $?) \
  "right, by bus_info platform:vivid-001, is /dev/video1"
check $(grep -q '^  \* GREY .*320x180' probe.out; echo $?) "formats listed: GREY with 320x180"
check $(grep -q '^  trigger         none (free-running cameras)' probe.out; echo $?) "trigger: none"
check $(grep -q '^probe: all 2 configured devices found' probe.out; echo $?) "all configured devices found"

t0=$(ms)
./seamhead-head --config $cfg --once --out /tmp/vivid > once.out 2>&1
rc=$?
t1=$(ms)
sed 's/^/  | /' once.out
check $([ $rc = 0 ]; echo $?) "--once exits 0 ($rc) after $((t1 - t0)) ms"
summary=$(grep -E '^\[seamhead-head\] scan 1: 10 frames, [0-9]+ valid points' once.out)
check $([ -n "$summary" ]; echo $?) "summary: ${summary#\[seamhead-head\] }"
check $(grep -q 'backend v4l2: left /dev/video0 (/dev/video0), right /dev/video1 (platform:vivid-001), 320x180 GREY/GREY' \
  once.out; echo $?) "both vivid devices streamed GREY 320x180"
check $([ -s /tmp/vivid/result.json ] && [ -s /tmp/vivid/cloud.ply ]; echo $?) "wrote result.json and cloud.ply"
check $(grep -q '"valid_points"' /tmp/vivid/result.json; echo $?) "result.json has valid_points"

# One clear line each at start-up.
bad() {  # bad <name> <sed expression> <text the error line must contain>
  sed "$2" $cfg > config/bad-$1.yaml
  ./seamhead-head --config config/bad-$1.yaml --once > bad.out 2>&1
  rc=$?
  lines=$(grep -c 'error' bad.out)
  line=$(grep 'error' bad.out | head -1)
  case "$line" in *"$3"*) hit=0 ;; *) hit=1 ;; esac
  check $([ $rc = 1 ] && [ "$lines" = 1 ] && [ $hit = 0 ]; echo $?) "$1: exit $rc, $lines line: $line"
}
bad wrong-id 's|platform:vivid-001|usb-0000:00:14.0-9|' "camera: right: no V4L2 capture device has bus_info or card 'usb-0000:00:14.0-9'"
bad wrong-node 's|device: /dev/video0|device: /dev/video7|' "camera: left /dev/video7: open failed: No such file or directory"
bad interval 's|frame_interval: \[1, 30\]|frame_interval: [1, 1000]|' "frame interval 1/1000 s not offered at 320x180"
bad trigger-control 's|left:  {device: /dev/video0}|left:  {device: /dev/video0, trigger_control: "Trigger Mode"}|' \
  "has no control 'Trigger Mode' for external trigger"
bad gpio-chip 's|trigger: none |trigger: {chip: gpiochip0, line: 17}|' "gpio: trigger: cannot open chip name 'gpiochip0'"

echo "vm_head_vivid: $passed passed, $failed failed"
[ $failed = 0 ]
