#!/usr/bin/python3
"""The head's real executable as a CAN service in QEMU on Debian's kernel with vcan, checked on the host.

Boots one VM (scripts/vm/vmtest) that runs tests/vm/can_service.sh: the SocketCan.* gtests against the
kernel, then seamhead-head with CAN control, driven by can-utils' cansend while candump -L records
the bus. The console brings back the candump log, the head's log and result.json of both scans; here
tests/comms/dbc_decode.py (its own DBC reader, bit extraction and CRC) decodes the log and this script
checks it against config/seamhead.dbc's meaning and result.json:
  - heartbeats every heartbeat_ms (+-50 %) whenever nothing changed; a change is sent at once;
  - exactly one CommandReply per command with the expected reason (0, 1 busy, 8 bad argument,
    3 fault active), state and error code;
  - the stall fault in the heartbeat (state 4, fault bit, error code 1, fault_count 1) and cleared
    after the acknowledgement;
  - both result streams: summary (scan id, status, seam and point counts) equal to result.json,
    depth summary, every point's position, tangent, normal, gap, mismatch, quality, seam and type
    equal to result.json's seam path within the DBC scaling, the end marker's count and CRC;
  - the head exits 0 on SIGTERM.
Exit 0 pass, 1 fail (one line "FAIL: why"), 77 skip (vmtest's "SKIPPED: why").

  check_can_service.py --build BUILD_DIR --head seamhead-head --unit-tests can_unit_tests [--vm-dir DIR]
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NODE = 5
HEARTBEAT_MS = 100
SEAM_TYPES = {"butt": 0, "fillet": 1, "lap": 2, "saddle": 3}
# state, ready .. streaming, error code: what makes the link send a heartbeat at once
CHANGE_KEYS = ("state", "ready", "busy", "processing", "result_ready", "fault", "exposure_done",
               "can_control", "error_code")

HEAD_CONFIG = f"""# Written by tests/vm/check_can_service.py: the head in the CAN VM test.
backend: sim
sim:
  rig: rig-small.yaml          # 320x256 cameras: quick under emulation
  scene: scenes/s_seam.yaml    # an S-shaped butt seam: the result streams path points
calibration: rig-truth
scan: scan.yaml
threads: 1                     # one emulated CPU stays free for the links and the control loop
service:
  control: can
  watchdog_ms: 120000          # emulated CPU: stages are slow, the watchdog is not under test
  results_dir: /tmp/out
modbus:
  enabled: false
can:
  enabled: true
  interface: vcan0
  node_id: {NODE}
  heartbeat_ms: {HEARTBEAT_MS}
"""


class Fail(Exception):
    pass


def check(cond, why):
    if not cond:
        raise Fail(why)


def section(console, name):
    m = re.search(rf"@@{name}-BEGIN\r?\n(.*?)@@{name}-END", console, re.S)
    check(m is not None, f"the console has no @@{name}-BEGIN/END section")
    return m.group(1).replace("\r", "")


def decode(build_dir, log_text):
    path = os.path.join(build_dir, "can.log")
    with open(path, "w") as f:
        f.write(log_text)
    p = subprocess.run(["/usr/bin/python3", os.path.join(ROOT, "tests/comms/dbc_decode.py"), "--node", str(NODE),
                        os.path.join(ROOT, "config/seamhead.dbc"), path], capture_output=True, text=True)
    # Exit 2: a frame of a DBC id with the wrong length. Exactly one is expected: the 5-byte command.
    errors = [l for l in p.stderr.splitlines() if l.strip()]
    cmd_id = 0x100 + NODE
    check(p.returncode in (0, 2), f"dbc_decode exit {p.returncode}: {p.stderr.strip()}")
    check(len(errors) == 1 and f"Command (0x{cmd_id:03X}) has 5 bytes" in errors[0],
          f"dbc_decode length complaints {errors}: expected one, the 5-byte command")
    return [json.loads(l) for l in p.stdout.splitlines() if l.strip()]


def near(a, b, tol):
    return abs(a - b) <= tol


def check_heartbeats(frames):
    """Every heartbeat_ms (+-50 %) while the head is idle (idle, result ready, fault: the emulated CPUs
    are free); a change goes out at once. While it boots, captures or processes, the scan's threads
    share the two emulated CPUs (QEMU's vCPUs are host threads on a shared machine): there no gap may
    reach three periods, the PLC's "head lost" (docs/can.md); one sooner than half a period is reported
    (NOTE), not failed: after a preemption the link restarts its period from a stale time."""
    hb = [f for f in frames if f["name"] == "Heartbeat"]
    check(len(hb) >= 20, f"only {len(hb)} heartbeats")
    p = HEARTBEAT_MS / 1000.0
    quiet, busy, bad, early, changes = [], [], [], [], 0
    for a, b in zip(hb, hb[1:]):
        dt = b["t"] - a["t"]
        if any(a["signals"][k] != b["signals"][k] for k in CHANGE_KEYS):
            changes += 1
            check(dt <= 1.5 * p, f"a heartbeat with a change came {dt * 1000:.0f} ms after the previous one "
                                 f"(should go out at once, <= the period)")
            continue
        at = (round(a["t"] - hb[0]["t"], 3), round(dt * 1000), a["signals"]["state"])
        if a["signals"]["state"] in (1, 4, 5):
            quiet.append(dt)
            if not (0.5 * p <= dt <= 1.5 * p):
                bad.append(at)
        else:
            busy.append(dt)
            if dt >= 3 * p:
                bad.append(at)
            elif dt < 0.5 * p:
                early.append(at)
    check(not bad, f"{len(bad)} heartbeat intervals off (+-50 % of {HEARTBEAT_MS} ms idle, < 3 periods busy): "
                   f"(t s, ms, state) {bad[:8]}")
    if early:  # comms/can_link.cpp: the period restarts from the loop's `now`, taken before a preemption
        print(f"NOTE: {len(early)} heartbeat(s) with nothing changed under {HEARTBEAT_MS // 2} ms after the "
              f"previous one while busy: (t s, ms, state) {early[:8]}")
    check(len(quiet) >= 20, f"only {len(quiet)} heartbeat intervals while idle")
    quiet.sort()
    busy.sort()
    print(f"check: {len(hb)} heartbeats; idle: {len(quiet)} intervals {quiet[0] * 1000:.0f}..{quiet[-1] * 1000:.0f} ms "
          f"(median {quiet[len(quiet) // 2] * 1000:.1f}); busy: {len(busy)} intervals "
          f"{busy[0] * 1000:.0f}..{busy[-1] * 1000:.0f} ms, {sum(1 for d in busy if d > 1.5 * p)} over +50 %; "
          f"{changes} sent at once on a change")
    booting = [f for f in hb if f["signals"]["state"] == 0]
    check(hb[0]["signals"]["state"] == 0 and all(f["signals"]["state"] != 0 for f in hb[len(booting):]),
          "booting heartbeats (state 0) other than at the start")
    for f in hb[len(booting):]:
        check(f["signals"]["can_control"] == 1,
              f"heartbeat at +{f['t'] - hb[0]['t']:.3f} s (state {f['signals']['state']}) without the can_control bit")
    no_control = sum(1 for f in booting if f["signals"]["can_control"] == 0)
    if no_control:
        print(f"NOTE: {no_control} of {len(booting)} booting heartbeats ({booting[-1]['t'] - booting[0]['t']:.1f} s "
              f"while the head configured) say CAN does not hold control (status bit 6 clear), although "
              f"service.control is can")
    # The firmware's heartbeat counter (firmware/service/head_service.cpp, every 100 ms) keeps moving.
    run = hb[len(booting):]
    steps = [(b["signals"]["counter"] - a["signals"]["counter"]) % 256 for a, b in zip(run, run[1:])]
    elapsed = run[-1]["t"] - run[0]["t"]
    check(0.5 * elapsed / 0.1 <= sum(steps) <= 1.5 * elapsed / 0.1 + 1 and max(steps) < 128,
          f"firmware counter advanced {sum(steps)} in {elapsed:.1f} s (expected about {elapsed / 0.1:.0f})")
    return hb


def replies_by_command(frames):
    out = {}
    for f in frames:
        if f["name"] == "CommandReply":
            s = f["signals"]
            out.setdefault((s["code"], s["seq"]), []).append(f)
    return out


def check_replies(frames):
    want = {(1, 1): 0, (1, 2): 1, (1, 3): 8, (1, 4): 0, (1, 5): 3, (3, 6): 0, (1, 7): 0}
    names = {0: "accepted", 1: "busy", 3: "fault active", 8: "bad argument"}
    got = replies_by_command(frames)
    boot = got.pop((3, 32), None)  # acknowledge fault sent while the head was booting (if it still was)
    if boot is not None:
        check(len(boot) == 1, f"acknowledge fault while booting: {len(boot)} replies, expected exactly one")
        s = boot[0]["signals"]
        check(s["reason"] != 0, "acknowledge fault while booting (no fault) was accepted")
        print(f"NOTE: acknowledge fault while booting: reason {s['reason']}, reply state {s['state']}, "
              f"can_control {s['can_control']}")
    check(set(got) == set(want), f"replies for commands {sorted(got)}, expected {sorted(want)}")
    for key, reason in want.items():
        r = got[key]
        check(len(r) == 1, f"command code {key[0]} seq {key[1]}: {len(r)} replies, expected exactly one")
        s = r[0]["signals"]
        check(s["reason"] == reason, f"command code {key[0]} seq {key[1]}: reason {s['reason']}, "
                                     f"expected {reason} ({names[reason]})")
        check(s["can_control"] == 1, f"reply to seq {key[1]} without the can_control bit")
    busy = got[(1, 2)][0]["signals"]
    check(busy["state"] in (2, 3) and busy["ready"] == 0,
          f"busy reply: state {busy['state']} ready {busy['ready']}, expected capturing/processing, not ready")
    refused = got[(1, 5)][0]["signals"]
    check(refused["state"] == 4 and refused["fault"] == 1 and refused["error_code"] == 1,
          f"fault-active reply: state {refused['state']} fault {refused['fault']} error {refused['error_code']}, "
          f"expected 4, 1, 1 (camera_timeout)")
    ack = got[(3, 6)][0]["signals"]
    check(ack["state"] in (1, 5) and ack["fault"] == 0 and ack["error_code"] == 0,
          f"ack reply: state {ack['state']} fault {ack['fault']} error {ack['error_code']}, expected the fault cleared")
    print("check: one reply per command: trigger 0, busy 1, DLC 5 -> 8, stalled trigger 0, fault active 3, "
          "ack 0, trigger 0")
    return {k: v[0] for k, v in got.items()}


def check_fault(frames, replies):
    hb = [f for f in frames if f["name"] == "Heartbeat"]
    t_stall, t_refused, t_ack = replies[(1, 4)]["t"], replies[(1, 5)]["t"], replies[(3, 6)]["t"]
    before = [f for f in hb if f["t"] < t_stall]
    check(before and all(f["signals"]["fault"] == 0 and f["signals"]["error_code"] == 0 and
                         f["signals"]["fault_count"] == 0 for f in before),
          "a fault in the heartbeat before the cameras stalled")
    fault = [f for f in hb if t_stall < f["t"] < t_ack and f["signals"]["state"] == 4]
    check(fault, "no heartbeat with state 4 (fault) between the stalled trigger and the ack")
    first = fault[0]
    check(first["t"] < t_refused, "the fault-active refusal came before the fault heartbeat")
    for f in fault:
        s = f["signals"]
        check(s["fault"] == 1 and s["error_code"] == 1 and s["ready"] == 0 and s["fault_count"] == 1,
              f"fault heartbeat: fault {s['fault']} error {s['error_code']} ready {s['ready']} "
              f"fault_count {s['fault_count']}, expected 1, 1 (camera_timeout), 0, 1")
    after = [f for f in hb if f["t"] > t_ack]
    check(after, "no heartbeat after the ack")
    s = after[0]["signals"]
    check(s["state"] in (1, 5) and s["fault"] == 0 and s["error_code"] == 0 and s["ready"] == 1,
          f"first heartbeat after the ack: state {s['state']} fault {s['fault']} error {s['error_code']} "
          f"ready {s['ready']}, expected idle or result ready, fault cleared")
    check(after[0]["t"] - t_ack <= 1.5 * HEARTBEAT_MS / 1000,
          f"the cleared state took {(after[0]['t'] - t_ack) * 1000:.0f} ms to show in the heartbeat")
    check(all(f["signals"]["fault_count"] == 1 for f in after), "fault_count after the ack is not 1")
    print(f"check: fault visible {len(fault)} heartbeats (state 4, error 1, fault_count 1), cleared "
          f"{(after[0]['t'] - t_ack) * 1000:.0f} ms after the ack")


def streams(frames):
    out, cur = [], None
    for f in frames:
        n = f["name"]
        if n == "ResultSummary":
            check(cur is None, "a ResultSummary inside an unfinished stream")
            cur = [f]
        elif n in ("ResultDepth", "SeamPoint", "SeamPointDir", "SeamPointWeld"):
            check(cur is not None, f"{n} outside a result stream")
            cur.append(f)
        elif n == "ResultEnd":
            check(cur is not None, "ResultEnd without a summary")
            cur.append(f)
            out.append(cur)
            cur = None
    check(cur is None, "a result stream without its end marker")
    return out


def expected_points(result):
    pts = []
    for si, seam in enumerate(result["seams"]):
        for p in seam["points"]:
            pts.append((si, SEAM_TYPES[seam["type"]], p))
    return pts


def check_stream(stream, result, label):
    summary, depth, end = stream[0]["signals"], stream[1]["signals"], stream[-1]
    check(stream[1]["name"] == "ResultDepth", f"{label}: the second frame is {stream[1]['name']}")
    sid = result["scan_id"]
    pts = expected_points(result)
    n = min(len(pts), 2048)
    check(summary["scan_id"] == sid, f"{label}: summary scan id {summary['scan_id']}, result.json {sid}")
    check(summary["seam_count"] == min(len(result["seams"]), 255),
          f"{label}: summary seam count {summary['seam_count']}, result.json {len(result['seams'])}")
    check(summary["point_count"] == n, f"{label}: summary point count {summary['point_count']}, result.json {n}")
    check(summary["path_truncated"] == (len(pts) > 2048), f"{label}: path_truncated {summary['path_truncated']}")
    check(summary["status"] == (1 if result["seams"] else 2), f"{label}: status {summary['status']}")
    check(n > 0, f"{label}: no seam path points (the scene should give a seam)")
    d = result["depth"]
    for key, jkey in (("depth_mean", "mean_mm"), ("depth_min", "min_mm"), ("depth_max", "max_mm")):
        check(near(depth[key], d[jkey], 0.05 + 1e-3), f"{label}: {key} {depth[key]} vs result.json {d[jkey]}")
    check(near(depth["valid_fraction"], d["valid_fraction"], 0.00005 + 1e-6),
          f"{label}: valid_fraction {depth['valid_fraction']} vs {d['valid_fraction']}")
    body = stream[2:-1]
    check(len(body) == 3 * n, f"{label}: {len(body)} point frames, expected {3 * n}")
    worst = {"pos": 0.0, "dir": 0.0, "gap": 0.0, "q": 0.0}
    for k in range(n):
        fp, fd, fw = body[3 * k], body[3 * k + 1], body[3 * k + 2]
        check((fp["name"], fd["name"], fw["name"]) == ("SeamPoint", "SeamPointDir", "SeamPointWeld"),
              f"{label}: point {k}: frames {fp['name']}, {fd['name']}, {fw['name']}")
        for f in (fp, fd, fw):
            check(f["signals"]["index"] == k, f"{label}: {f['name']} index {f['signals']['index']}, expected {k}")
        seam, stype, p = pts[k]
        sp, sd, sw = fp["signals"], fd["signals"], fw["signals"]
        check(sp["clamped"] == 0, f"{label}: point {k} clamped")
        for c, v in zip("xyz", p["position_mm"]):
            e = abs(sp[c] - v)
            worst["pos"] = max(worst["pos"], e)
            check(e <= 0.05 + 1e-3, f"{label}: point {k} {c} {sp[c]} mm, result.json {v:.4f} mm (0.1 mm scale)")
        nrm = [a + b for a, b in zip(p["normal_a"], p["normal_b"])]
        norm = math.sqrt(sum(v * v for v in nrm))
        nrm = [v / norm for v in nrm] if norm > 1e-9 else [0.0, 0.0, 0.0]
        for c, (t, nv) in enumerate(zip(p["tangent"], nrm)):
            for name, want in ((f"tangent_{'xyz'[c]}", t), (f"normal_{'xyz'[c]}", nv)):
                e = abs(sd[name] - want)
                worst["dir"] = max(worst["dir"], e)
                check(e <= 0.005 + 1e-4, f"{label}: point {k} {name} {sd[name]}, result.json {want:.4f} (0.01)")
        for name, key in (("gap", "gap_mm"), ("mismatch", "mismatch_mm")):
            v = p[key]
            if v is None:
                check(sw[name] == -327.68, f"{label}: point {k} {name} {sw[name]}, result.json null (not measured)")
            else:
                e = abs(sw[name] - v)
                worst["gap"] = max(worst["gap"], e)
                check(e <= 0.005 + 1e-4, f"{label}: point {k} {name} {sw[name]} mm, result.json {v:.4f} (0.01 mm)")
        e = abs(sw["quality"] - p["quality"])
        worst["q"] = max(worst["q"], e)
        check(e <= 0.002 + 1e-4, f"{label}: point {k} quality {sw['quality']}, result.json {p['quality']:.4f}")
        check(sw["seam"] == min(seam, 15) and sw["seam_type"] == stype,
              f"{label}: point {k} seam {sw['seam']} type {sw['seam_type']}, result.json {seam} {stype}")
    e = end["signals"]
    check(e["scan_id"] == sid and e["point_count"] == n,
          f"{label}: end marker scan id {e['scan_id']} count {e['point_count']}, expected {sid} {n}")
    check(end.get("check", {}).get("crc_ok") is True,
          f"{label}: end marker CRC 0x{e['crc']:04X}, computed 0x{end.get('check', {}).get('crc', 0):04X}")
    check(end["check"]["frames"] == 2 + 3 * n, f"{label}: CRC over {end['check']['frames']} frames")
    span = end["t"] - stream[0]["t"]
    print(f"check: {label}: scan {sid}, {len(result['seams'])} seam(s), {n} points = result.json "
          f"(worst: position {worst['pos']:.4f} mm, direction {worst['dir']:.4f}, gap/mismatch "
          f"{worst['gap']:.4f} mm, quality {worst['q']:.4f}), end marker CRC ok, {3 * n + 3} frames in "
          f"{span * 1000:.0f} ms")
    return sid


def run(a):
    os.makedirs(a.work, exist_ok=True)
    cfg = os.path.join(a.work, "head-vm-can.yaml")
    with open(cfg, "w") as f:
        f.write(HEAD_CONFIG)
    cmd = [os.path.join(ROOT, "scripts/vm/vmtest"), "--arch", "amd64", "--build", a.vm_dir,
           "--timeout", str(a.vm_timeout)]
    for m in ("can", "can-raw", "can-dev", "vcan"):
        cmd += ["--module", m]
    for src, dest in ((a.head, "seamhead-head"), (a.unit_tests, "can_unit_tests"),
                      ("/usr/bin/cansend", "cansend"), ("/usr/bin/candump", "candump"),
                      (cfg, "config/head-vm-can.yaml"),
                      (os.path.join(ROOT, "config/rig-small.yaml"), "config/rig-small.yaml"),
                      (os.path.join(ROOT, "config/scan.yaml"), "config/scan.yaml"),
                      (os.path.join(ROOT, "config/scenes/s_seam.yaml"), "config/scenes/s_seam.yaml")):
        cmd += ["--file", f"{src}={dest}"]
    cmd += [os.path.join(ROOT, "tests/vm/can_service.sh"), str(NODE), str(HEARTBEAT_MS)]
    t0 = time.monotonic()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace")
    console = p.stdout
    with open(os.path.join(a.work, "console.log"), "w") as f:
        f.write(console)
    # The console without the (long) candump log, for whoever reads the test's output.
    shown = re.sub(r"(@@CANLOG-BEGIN\r?\n).*?(@@CANLOG-END)", r"\1[candump log: see can.log]\n\2", console,
                   flags=re.S)
    shown = re.sub(r"(@@RESULT(\d)-BEGIN\r?\n).*?(@@RESULT\2-END)", r"\1[see result\2.json]\n\3", shown,
                   flags=re.S)
    print(shown.rstrip())
    print(f"vm: vmtest exit {p.returncode} after {time.monotonic() - t0:.1f} s (console in "
          f"{a.work}/console.log)")
    if p.returncode == 77:
        m = re.search(r"^SKIPPED: .*$", console, re.M)
        print(m.group(0) if m else "SKIPPED: vmtest skipped")
        return 77
    g = re.search(r"@@GUEST-FAIL: (.*)", console)
    check(g is None, f"in the guest: {g.group(1).strip() if g else ''}")
    check(p.returncode == 0, f"vmtest exit {p.returncode} (no result from the VM?)")
    gt = re.search(r"@@GTEST: (.*)", console)
    check(gt and "2 tests" in gt.group(1), f"SocketCan gtests: {gt.group(1).strip() if gt else 'no result'}")
    hx = re.search(r"@@HEAD-EXIT: (\d+)", console)
    check(hx and hx.group(1) == "0", f"seamhead-head exit {hx.group(1) if hx else '?'} on SIGTERM, expected 0")
    frames = decode(a.work, section(console, "CANLOG"))
    results = []
    for i in (1, 2):
        text = section(console, f"RESULT{i}")
        with open(os.path.join(a.work, f"result{i}.json"), "w") as f:
            f.write(text)
        try:
            results.append(json.loads(text))
        except ValueError as e:
            raise Fail(f"result.json #{i} from the guest does not parse: {e}")
    # candump writes frames in the order its socket got them, and on vcan that is not always the order
    # the head wrote them: the kernel hands the local copy of each frame to the receive backlog of the
    # CPU the writer runs on, and when the writer moves between the guest's two CPUs under load, two
    # backlogs can deliver out of order (seen once: a SeamPointWeld before its SeamPointDir). The
    # timestamp is taken when the frame enters the backlog, in the order of the writes; a real bus
    # keeps the transmit order. So the check reads the frames in timestamp order (stable for ties).
    inversions = sum(1 for x, y in zip(frames, frames[1:]) if y["t"] < x["t"])
    frames.sort(key=lambda f: f["t"])
    print(f"check: {len(frames)} frames decoded with the DBC (node {NODE}), {inversions} delivered out of "
          f"timestamp order")
    check_heartbeats(frames)
    replies = check_replies(frames)
    check_fault(frames, replies)
    st = streams(frames)
    check(len(st) == 2, f"{len(st)} result streams, expected 2 (scan before and after the fault)")
    sids = [check_stream(s, r, f"stream {i + 1}") for i, (s, r) in enumerate(zip(st, results))]
    check(sids[1] > sids[0], f"scan ids {sids}: the second scan's id is not larger")
    hb = [f for f in frames if f["name"] == "Heartbeat"]
    for sid, s in zip(sids, st):
        later = [f for f in hb if f["t"] > s[-1]["t"]]
        check(later and later[0]["signals"]["scan_id_low"] == sid & 0xFFFF,
              f"heartbeat scan_id_low after stream of scan {sid}: "
              f"{later[0]['signals']['scan_id_low'] if later else 'none'}")
    print("check: heartbeat scan_id_low follows the streamed results; head exit 0 on SIGTERM; "
          "SocketCan gtests passed in the guest")
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True, help="the CMake build directory")
    ap.add_argument("--head", help="seamhead-head (default BUILD/bin/seamhead-head)")
    ap.add_argument("--unit-tests", help="can_unit_tests (default BUILD/tests/can_unit_tests)")
    ap.add_argument("--vm-dir", help="kernel and initramfs trees (default BUILD/vm)")
    ap.add_argument("--vm-timeout", type=int, default=170)
    a = ap.parse_args()
    a.build = os.path.abspath(a.build)
    a.head = a.head or os.path.join(a.build, "bin/seamhead-head")
    a.unit_tests = a.unit_tests or os.path.join(a.build, "tests/can_unit_tests")
    a.vm_dir = a.vm_dir or os.path.join(a.build, "vm")
    a.work = os.path.join(a.build, "vm-can")
    try:
        rc = run(a)
    except Fail as e:
        print(f"FAIL: {e}")
        return 1
    if rc == 0:
        print("PASS: vm.can_service")
    return rc


if __name__ == "__main__":
    sys.exit(main())
