#!/usr/bin/python3
"""The head's Modbus TCP server driven by clients nobody here wrote: python3-pymodbus and mbpoll.

Starts `seamhead-head` as a service on the simulated head (small cameras, the S-seam scene, a free
port), then, reading the register map only from config/modbus_map.yaml (as an integrator's program
would):
  - pymodbus: identity; trigger a scan; read the whole result (header, depth, every primitive slot,
    every path page through FC 23) with the documented procedure, check every block's CRC and scan id,
    and compare it with the result.json the head wrote for that scan;
  - mbpoll: read the status, trigger, read the result header, compare with result.json;
  - refusals: a trigger while busy (exception 06, status.outcome_reason 1), a fault (the simulated
    cameras stall: state 4, error code 1) and its acknowledgement, raw malformed requests (unknown
    function codes, wrong lengths, unmapped addresses, writes to read-only registers, another unit id,
    a bad MBAP header), a client that trickles bytes and one that stays silent while another is served
    at once, connections beyond the cap refused — and afterwards the head still scans, nothing lost.
Exit 0 pass, 1 fail (one line per failed check), 77 skipped (a peer is not installed).

  test_modbus_peers.py --head build/bin/seamhead-head --source . --work build/test-modbus-peers
"""
import argparse
import json
import math
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time

try:
    import yaml
except ImportError:
    print("SKIPPED: python3-yaml not installed")
    sys.exit(77)
try:
    from pymodbus.client import ModbusTcpClient
except Exception as e:  # pymodbus 3.0 imports serial_asyncio even for TCP
    print(f"SKIPPED: python3-pymodbus not usable ({e}); scripts/install-deps installs it")
    sys.exit(77)
if not shutil.which("mbpoll"):
    print("SKIPPED: mbpoll not installed (Debian package mbpoll)")
    sys.exit(77)

failures = []


def check(ok, what):
    print(("PASS " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)
    return ok


# ----------------------------------------------------------------------------------------------------
# The register map from its machine-readable file.

class Map:
    def __init__(self, path):
        y = yaml.safe_load(open(path))
        self.version = y["map_version"]
        self.entries = {e["name"]: e for e in y["registers"]}
        self.blocks = {b["name"]: b for b in y["blocks"]}

    def width(self, e):
        return 2 if e["type"] in ("u32", "i32", "f32") else 1

    def value(self, regs, base, name, slot=0, index=0, order="ABCD"):
        """The engineering value of entry `name` from registers `regs` read starting at `base`."""
        e = self.entries[name]
        a = e["address"] + slot * e["stride"] + index * self.width(e) - base
        t = e["type"]
        if self.width(e) == 2:
            hi, lo = (regs[a], regs[a + 1]) if order == "ABCD" else (regs[a + 1], regs[a])
            raw = struct.pack(">HH", hi, lo)
            v = {"u32": ">I", "i32": ">i", "f32": ">f"}[t]
            x = struct.unpack(v, raw)[0]
        else:
            x = regs[a]
            if t == "i16" and x >= 0x8000:
                x -= 0x10000
        return x * e["scale"] if t != "f32" else x


def crc16(regs):
    crc = 0xFFFF
    for r in regs:
        for b in (r >> 8, r & 0xFF):
            crc ^= b
            for _ in range(8):
                crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def block_ok(regs):
    """A checked block: its last register is the CRC of the others."""
    return crc16(regs[:-1]) == regs[-1]


# ----------------------------------------------------------------------------------------------------
# The head.

class Head:
    def __init__(self, binary, source, work):
        self.work = work
        shutil.rmtree(work, ignore_errors=True)
        os.makedirs(work)
        self.out = os.path.join(work, "out")
        cfg = os.path.join(work, "head.yaml")
        with open(cfg, "w") as f:
            f.write(f"""backend: sim
sim: {{rig: {source}/config/rig-small.yaml, scene: {source}/config/scenes/s_seam.yaml}}
calibration: rig-truth
scan: {source}/config/scan.yaml
threads: 2
service: {{control: modbus, results_dir: {self.out}, watchdog_ms: 20000}}
modbus: {{bind: 127.0.0.1, port: 0, max_clients: 4, idle_timeout_ms: 3000, byte_timeout_ms: 300}}
""")
        self.log_path = os.path.join(work, "head.log")
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen([binary, "--config", cfg], stdout=self.log, stderr=subprocess.STDOUT)
        self.port = None
        deadline = time.time() + 60
        while time.time() < deadline and self.port is None:
            if self.proc.poll() is not None:
                raise RuntimeError("seamhead-head exited: " + open(self.log_path).read())
            m = re.search(r"modbus: listening on [0-9.]+:(\d+)", open(self.log_path).read())
            if m:
                self.port = int(m.group(1))
            time.sleep(0.05)
        if self.port is None:
            raise RuntimeError("seamhead-head did not start listening: " + open(self.log_path).read())

    def signal(self, sig):
        self.proc.send_signal(sig)

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = -9
        self.log.close()
        return rc

    def result_json(self):
        return json.load(open(os.path.join(self.out, "result.json")))


def regs_of(resp, what):
    if resp.isError():
        raise RuntimeError(f"{what}: {resp}")
    return list(resp.registers)


class Client:
    """pymodbus with the documented read procedure."""

    def __init__(self, port, m):
        self.c = ModbusTcpClient("127.0.0.1", port=port, timeout=3)
        if not self.c.connect():
            raise RuntimeError("pymodbus: cannot connect")
        self.m = m
        self.seq = 0

    def read(self, address, count):
        return regs_of(self.c.read_holding_registers(address, count, slave=1), f"read {address}+{count}")

    def status(self):
        s = self.read(16, 32)
        return s, block_ok(s)

    def value(self, regs, base, name, **kw):
        return self.m.value(regs, base, name, **kw)

    def command(self, code, arg=0, pose=(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)):
        self.seq = (self.seq + 1) & 0xFFFF
        pose_regs = []
        for v in pose:
            hi, lo = struct.unpack(">HH", struct.pack(">f", v))
            pose_regs += [hi, lo]
        self.c.write_registers(68, pose_regs, slave=1)
        return self.c.write_registers(64, [code, self.seq, arg], slave=1)

    def scans_completed(self):
        return self.value(self.status()[0], 16, "status.scans_completed")

    def wait_scans(self, count, limit=30):
        """Waits until status.scans_completed reaches `count`; the status block, or None."""
        deadline = time.time() + limit
        while time.time() < deadline:
            s, ok = self.status()
            if ok and self.value(s, 16, "status.scans_completed") >= count:
                return s
            time.sleep(0.01)
        return None

    def scan(self):
        """Triggers a scan and waits for its result; the status block, or None."""
        n = self.scans_completed()
        r = self.command(1)
        if r.isError():
            return None
        return self.wait_scans(n + 1)

    def wait_state(self, states, limit=30):
        deadline = time.time() + limit
        while time.time() < deadline:
            s, ok = self.status()
            if ok and self.value(s, 16, "status.state") in states:
                return s
            time.sleep(0.01)
        return None

    def read_result(self):
        """The whole published result, consistent: every block's CRC, one scan id."""
        for attempt in range(5):
            head = self.read(128, 32)  # result header and depth in one request
            hdr, dep = head[:16], head[16:]
            if not (block_ok(hdr) and block_ok(dep)):
                return None, "CRC of the result header or depth block"
            scan = self.value(head, 128, "result.scan_id")
            prims = self.read(160, 125) + self.read(285, 125) + self.read(410, 6)
            slots = []
            for k in range(8):
                sl = prims[32 * k:32 * k + 32]
                if not block_ok(sl):
                    return None, f"CRC of primitive slot {k}"
                slots.append(sl)
            pages = []
            for p in range(self.value(head, 128, "result.path_page_count")):
                r = self.c.readwrite_registers(read_address=420, read_count=118, write_address=416,
                                               write_registers=[p], slave=1)
                page = regs_of(r, f"FC 23 page {p}")
                if not block_ok(page):
                    return None, f"CRC of path page {p}"
                pages.append(page)
            ids = {self.value(s, 160, "primitive.scan_id") for s in slots} | \
                {self.value(pg, 420, "page.scan_id") for pg in pages} | {self.value(dep, 144, "depth.scan_id")}
            if ids == {scan}:
                return dict(head=head, slots=slots, pages=pages, scan=scan), ""
            time.sleep(0.05)  # a new result came in between: start again
        return None, "scan ids kept changing between blocks"


def near(a, b, tol):
    return abs(a - b) <= tol


def compare_with_json(cl, res, j):
    m = cl.m
    h = res["head"]
    check(res["scan"] == j["scan_id"], f"result.scan_id {res['scan']} = result.json {j['scan_id']}")
    check(m.value(h, 128, "result.valid_points") == j["valid_points"],
          f"result.valid_points {m.value(h, 128, 'result.valid_points')} = {j['valid_points']}")
    check(m.value(h, 128, "result.seam_count") == len(j["seams"]), "result.seam_count = seams in result.json")
    n_points = sum(len(s["points"]) for s in j["seams"])
    check(m.value(h, 128, "result.path_point_count") == n_points,
          f"result.path_point_count {m.value(h, 128, 'result.path_point_count')} = {n_points}")
    check(m.value(h, 128, "result.primitive_count") == len(j["primitives"]), "result.primitive_count")
    check(m.value(h, 128, "result.status") == (1 if j["seams"] else 2), "result.status ok / no seam")
    d = j["depth"]
    for name, key in (("depth.min_mm", "min_mm"), ("depth.max_mm", "max_mm"), ("depth.mean_mm", "mean_mm")):
        check(near(m.value(h, 128, name), d[key], 1e-3 * max(1, abs(d[key]))), f"{name} = result.json depth.{key}")
    check(near(m.value(h, 128, "depth.valid_fraction"), d["valid_fraction"], 1e-4), "depth.valid_fraction")
    # Primitives: type, inliers, parameters.
    types = {"plane": 1, "cylinder": 2, "quadric": 3}
    for k, p in enumerate(j["primitives"][:8]):
        s = res["slots"][k]
        check(m.value(s, 160, "primitive.type") == types[p["type"]], f"primitive {k} type {p['type']}")
        check(m.value(s, 160, "primitive.inliers") == p["inliers"], f"primitive {k} inliers")
        if p["type"] == "plane":
            want = p["normal"] + p["point_mm"]
        elif p["type"] == "cylinder":
            want = p["axis_dir"] + p["axis_point_mm"] + [p["radius_mm"], p["length_mm"]]
        else:
            want = p["coefficients"]
        got = [m.value(s, 160, "primitive.params", index=i) for i in range(len(want))]
        check(all(near(g, w, 1e-3 * max(1, abs(w))) for g, w in zip(got, want)), f"primitive {k} parameters")
    # Path points, page by page, against the seams' points in order.
    want_pts = [p for s in j["seams"] for p in s["points"]]
    got_pts = []
    for pg in res["pages"]:
        for i in range(m.value(pg, 420, "page.points")):
            got_pts.append(dict(
                pos=[m.value(pg, 420, "point.position", slot=i, index=c) for c in range(3)],
                tan=[m.value(pg, 420, "point.tangent", slot=i, index=c) for c in range(3)],
                gap=m.value(pg, 420, "point.gap_mm", slot=i)))
    check(len(got_pts) == len(want_pts), f"{len(got_pts)} path points read, {len(want_pts)} in result.json")
    worst_pos = max((max(abs(a - b) for a, b in zip(g["pos"], w["position_mm"]))
                     for g, w in zip(got_pts, want_pts)), default=0)
    worst_tan = max((max(abs(a - b) for a, b in zip(g["tan"], w["tangent"]))
                     for g, w in zip(got_pts, want_pts)), default=0)
    worst_gap = max((abs(g["gap"] - w["gap_mm"]) for g, w in zip(got_pts, want_pts) if w["gap_mm"] is not None),
                    default=0)
    check(worst_pos < 1e-3, f"path positions equal result.json (worst {worst_pos:.2e} mm)")
    check(worst_tan <= 1e-4, f"path tangents equal within the 1e-4 scaling (worst {worst_tan:.1e})")
    check(worst_gap <= 0.005 + 1e-9, f"path gaps equal within the 0.01 mm scaling (worst {worst_gap:.4f} mm)")


# ----------------------------------------------------------------------------------------------------
# Raw requests.

def raw(port, adu, expect_reply=True, timeout=1.0):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.sendall(adu)
    try:
        data = s.recv(260)
    except socket.timeout:
        data = None
    s.close()
    return data


def mbap(tid, unit, pdu, protocol=0, length=None):
    return struct.pack(">HHHB", tid, protocol, len(pdu) + 1 if length is None else length, unit) + pdu


def exception_of(reply):
    if not reply or len(reply) < 9 or not reply[7] & 0x80:
        return None
    return reply[8]


def mbpoll(port, *args, values=()):
    r = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(port), "-a", "1", "-0", "-1", "-q", *args, "127.0.0.1",
                        *values],
                       capture_output=True, text=True, timeout=20)
    return r.returncode, r.stdout + r.stderr


def mbpoll_regs(out):
    return {int(a): int(v) for a, v in re.findall(r"^\[(\d+)\]:\s+(-?\d+)", out, re.M)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--head", required=True)
    ap.add_argument("--source", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    m = Map(os.path.join(a.source, "config/modbus_map.yaml"))
    head = Head(a.head, a.source, a.work)
    try:
        run(head, m)
    finally:
        rc = head.stop()
        check(rc == 0, f"SIGTERM: seamhead-head exited with {rc}")
        tail = open(head.log_path).read().strip().splitlines()[-3:]
        print("head log (last lines): " + " | ".join(tail))
    if failures:
        print(f"{len(failures)} check(s) failed: " + "; ".join(failures))
        return 1
    print("all checks passed")
    return 0


def run(head, m):
    port = head.port
    cl = Client(port, m)
    ident = cl.read(0, 16)
    check(ident[0] == 0x5348 and ident[1] == 1, "identity: vendor 0x5348, product 1")
    check(cl.value(ident, 0, "identity.map_version") == m.version, f"map version {m.version} as in the YAML")
    s, ok = cl.status()
    check(ok and cl.value(s, 16, "status.state") == 1, "status: CRC ok, state idle")

    # --- pymodbus: a scan and its whole result ---------------------------------------------------------
    st = cl.scan()
    check(st is not None and cl.value(st, 16, "status.state") == 5, "pymodbus trigger: state result ready")
    check(st is not None and st[0] & (1 << 5) and st[0] & (1 << 3), "status word: exposure done and result ready")
    res, why = cl.read_result()
    check(res is not None, "result read consistently " + why)
    if res:
        compare_with_json(cl, res, head.result_json())

    # --- busy: a second trigger at once ------------------------------------------------------------
    # Trigger, wait until the head says it is capturing or processing, trigger again.
    busy_seen = False
    for attempt in range(5):
        n = cl.scans_completed()
        cl.command(1)
        st = cl.wait_state({2, 3}, limit=5)
        if st is not None and cl.value(st, 16, "status.scans_completed") == n:
            r = cl.command(1)
            s, _ = cl.status()
            busy_seen = True
            check(r.isError() and getattr(r, "exception_code", None) == 6, f"trigger while busy: exception 06 ({r})")
            check(cl.value(s, 16, "status.outcome_reason") == 1 and cl.value(s, 16, "status.outcome_seq") == cl.seq,
                  "status.outcome_reason 1 (busy) for that seq, status.outcome_count moved")
            check(cl.wait_scans(n + 1) is not None, "the accepted scan completes")
            break
        cl.wait_scans(n + 1)
    check(busy_seen, "saw the head busy after a trigger")

    # --- mbpoll: status, trigger, result header ------------------------------------------------------
    rc, out = mbpoll(port, "-r", "16", "-c", "32")
    regs = mbpoll_regs(out)
    check(rc == 0 and len(regs) == 32 and crc16([regs[16 + i] for i in range(31)]) == regs[47],
          "mbpoll reads the status block, CRC ok")
    before = cl.scans_completed()
    rc, out = mbpoll(port, "-r", "64", values=("1", "777"))  # FC 16 of code 1 (trigger), seq 777
    check(rc == 0, f"mbpoll writes a trigger ({out.strip()[-80:]})")
    check(cl.wait_scans(before + 1) is not None, "mbpoll trigger: result ready")
    rc, out = mbpoll(port, "-r", "128", "-c", "16")
    regs = mbpoll_regs(out)
    j = head.result_json()
    scan = (regs.get(128, 0) << 16) | regs.get(129, 0)
    check(rc == 0 and scan == j["scan_id"], f"mbpoll result.scan_id {scan} = result.json {j['scan_id']}")
    vp = (regs.get(132, 0) << 16) | regs.get(133, 0)
    check(vp == j["valid_points"], f"mbpoll result.valid_points {vp} = {j['valid_points']}")
    check(crc16([regs[128 + i] for i in range(15)]) == regs[143], "mbpoll result header CRC ok")

    # --- a fault: the simulated cameras stop delivering ----------------------------------------------
    head.signal(signal.SIGUSR1)
    time.sleep(0.2)
    r = cl.command(1)
    check(not r.isError(), f"trigger with stalled cameras accepted ({r})")
    st = cl.wait_state({4})
    check(st is not None and cl.value(st, 16, "status.error_code") == 1 and st[0] & (1 << 4),
          "stalled cameras: state 4 (fault), error code 1 (camera timeout), fault bit")
    cl.command(1)
    time.sleep(0.05)
    s, _ = cl.status()
    check(cl.value(s, 16, "status.outcome_reason") == 3, "trigger during the fault refused: reason 3 (fault active)")
    head.signal(signal.SIGUSR1)
    cl.command(3)
    st = cl.wait_state({5, 1}, limit=5)
    check(st is not None and cl.value(st, 16, "status.error_code") == 0 and not st[0] & (1 << 4),
          "acknowledged: fault cleared, ready again")
    check(cl.value(st, 16, "status.fault_count") == 1, "status.fault_count 1")

    # --- malformed requests: each its refusal, at once -----------------------------------------------
    t0 = time.time()
    check(exception_of(raw(port, mbap(1, 1, b"\x2b\x0e\x01\x00"))) == 1, "FC 0x2B: exception 01")
    check(exception_of(raw(port, mbap(2, 1, b"\x11"))) == 1, "FC 0x11 (report server id): exception 01")
    check(exception_of(raw(port, mbap(3, 1, b"\x07"))) == 1, "FC 0x07: exception 01")
    check(exception_of(raw(port, mbap(4, 1, struct.pack(">BHH", 3, 48, 4)))) == 2, "read of unmapped 48..51: exception 02")
    check(exception_of(raw(port, mbap(5, 1, struct.pack(">BHH", 3, 0, 126)))) == 3, "read of 126 registers: exception 03")
    check(exception_of(raw(port, mbap(6, 1, struct.pack(">BHH", 6, 16, 1)))) == 2, "write to read-only status.word: exception 02")
    check(exception_of(raw(port, mbap(7, 1, struct.pack(">BHHB", 16, 96, 2, 3) + b"\x00\x01\x00"))) == 3,
          "FC 16 byte count 3 for 2 registers: exception 03")
    check(exception_of(raw(port, mbap(8, 1, struct.pack(">BHH", 6, 96, 7)))) == 3, "config.word_order = 7: exception 03")
    check(exception_of(raw(port, mbap(9, 1, struct.pack(">BHH", 3, 0, 4) + b"\x00\x00\x00", length=9))) == 3,
          "MBAP length longer than FC 03 needs: exception 03")
    check(raw(port, mbap(10, 9, struct.pack(">BHH", 3, 0, 4)), timeout=0.5) is None, "another unit id: no reply")
    check(raw(port, mbap(11, 1, struct.pack(">BHH", 3, 0, 4), protocol=1), timeout=1.0) in (b"", None),
          "MBAP protocol id 1: connection closed, no reply")
    check(time.time() - t0 < 5, f"refusals answered at once ({time.time() - t0:.2f} s for 11, incl. 1.5 s of waits)")

    # --- a trickling and a silent client do not stall the others -------------------------------------
    trickle = socket.create_connection(("127.0.0.1", port))
    trickle.sendall(mbap(12, 1, struct.pack(">BHH", 3, 0, 4))[:3])
    silent = socket.create_connection(("127.0.0.1", port))
    time.sleep(0.05)
    t0 = time.time()
    cl.read(16, 32)
    dt = time.time() - t0
    check(dt < 0.1, f"read while one client trickles and one is silent: {dt * 1000:.1f} ms")
    time.sleep(0.4)  # past the byte timeout (300 ms): the trickler's connection is closed
    try:
        trickle.sendall(b"\x00")
        closed = trickle.recv(10) == b""
    except OSError:
        closed = True
    check(closed, "the trickling client is dropped after the byte timeout")
    trickle.close()

    # --- the connection cap (4): the 5th connection is closed at once --------------------------------
    extra = [socket.create_connection(("127.0.0.1", port)) for _ in range(2)]  # + cl + silent = 4
    time.sleep(0.1)
    over = socket.create_connection(("127.0.0.1", port), timeout=2)
    try:
        over.sendall(mbap(13, 1, struct.pack(">BHH", 3, 0, 4)))
        got = over.recv(10)
    except OSError:
        got = b""
    check(got == b"", "a connection beyond the cap is closed without a reply")
    over.close()
    time.sleep(0.05)
    s, _ = cl.status()
    check(cl.value(s, 16, "status.modbus_refused") >= 1,
          f"status.modbus_refused counts it ({cl.value(s, 16, 'status.modbus_refused')}, "
          f"{cl.value(s, 16, 'status.modbus_clients')} clients)")
    for e in extra:
        e.close()
    silent.close()

    # --- and the head still scans, nothing lost unnoticed ---------------------------------------------
    st = cl.scan()
    check(st is not None, "a scan after all that completes")
    res, why = cl.read_result()
    check(res is not None and res["scan"] == head.result_json()["scan_id"], "its result is read consistently")
    # One result was replaced unread: the one of the busy test (only the status was polled), which the
    # mbpoll trigger's result replaced. The head must have counted exactly that one.
    ow = cl.value(cl.status()[0], 16, "status.overwritten_results")
    check(ow == 1, f"status.overwritten_results {ow} = 1, the one result no client read")


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as e:  # a client or the head failed outright
        print(f"FAIL: {type(e).__name__}: {e}")
        sys.exit(1)
