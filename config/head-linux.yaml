# seamhead-head on a real head: two industrial V4L2 cameras triggered by one GPIO line,
# a DLP projector (LightCrafter class, "pattern sequence, trigger in" mode) on two GPIO
# wires, and the robot controller's scan-request input. An example: put in your device
# ids and line numbers, then check the wiring before the first scan with
#   seamhead-head --config config/head-linux.yaml --probe
# Keys: docs/config.md ("Head configuration"); the devices: docs/linux-backends.md.
# Paths are relative to this file.
backend: v4l2                 # sim | v4l2: the one line that switches from the simulator to hardware

camera:
  # device: "/dev/videoN", or better a stable id that VIDIOC_QUERYCAP reports, so a camera
  # keeps its role when USB renumbers it: bus_info (`v4l2-ctl -d /dev/video0 --info`) or card.
  # trigger_control: the camera's trigger-mode control as `v4l2-ctl --list-ctrls` names it,
  # set to trigger_value at start-up; leave it out for free-running cameras.
  left:  {device: "usb-0000:00:14.0-1", input: -1, trigger_control: "Trigger Mode", trigger_value: 1}
  right: {device: "usb-0000:00:14.0-2", input: -1, trigger_control: "Trigger Mode", trigger_value: 1}
  width: 1280                 # must equal the calibration's image size
  height: 1024
  format: grey                # grey (8-bit, lent without a copy) | yuyv (luma taken, one copy) | auto
  frame_interval: [1, 120]    # s, [num, den]; [0, 0] = the driver's default
  buffers: 4                  # mmap buffers per camera, 2..16
  pair_tolerance_us: 1000     # left and right frames within this pair (triggered: ~1 ms); 0 = by sequence
  restart_after_timeouts: 2   # consecutive dequeue timeouts that restart a stream; 0 = never
  reopen_after_restarts: 3    # restarts without a frame before the device is closed and opened again

gpio:
  # chip: gpiochipN, /dev/gpiochipN or its label (`gpiodetect`); line: offset or line name
  # (`gpioinfo`); active_low where an inverting stage (opto-coupler) sits in the line.
  trigger:      {chip: gpiochip0, line: 17, active_low: false}   # both cameras' trigger input; none = free-running
  scan_request: {chip: gpiochip0, line: 27, active_low: true, debounce_us: 5000}   # robot output; none = on command

projector:                    # none = no projector (the null projector)
  width: 912                  # the DLP's native resolution; patterns are rendered at this size
  height: 1140
  capacity: 64                # slots the DLP's flash sequence holds. The flash must hold the scan's
                              # frames in capture order: patterns 0..n-1, then uniform, then dark.
  advance: {chip: gpiochip0, line: 22, active_low: false}   # -> DLP TRIG_IN: one pulse, next slot
  advance_pulse_us: 100
  strobe:  {chip: gpiochip0, line: 23, active_low: false}   # <- DLP TRIG_OUT: the slot is on screen
  strobe_edge: rising         # rising | falling

calibration: calib.yaml       # from `seamhead calibrate` (+ register / handeye); rig-truth is sim only
scan: scan.yaml               # scan settings: a file, or the same keys inline as a mapping
working_range_mm: [520, 700]  # optional: overrides the scan settings' working range
threads: 0                    # worker threads for rectification and matching; 0: one per core
