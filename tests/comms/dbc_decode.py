#!/usr/bin/python3
"""Decodes a candump log (`candump -L`: "(ts) vcan0 181#0102...") with a DBC file, independently of the
head's C++ code: its own DBC reader (BO_/SG_ lines, Intel and Motorola byte order), its own bit
extraction and its own CRC-16/MODBUS over result streams.

Prints one JSON object per frame whose id is in the DBC:
  {"t": 1700000000.1, "id": 385, "name": "CommandReply", "signals": {"code": 1, ...}}
A ResultEnd also gets "check": {"crc": <computed>, "crc_ok": bool, "frames": <frames since the summary>}.
Exit status 2 when a frame whose id is in the DBC has the wrong length (all frames are still decoded),
1 on a bad DBC or log line.

  dbc_decode.py [--node N] seamhead.dbc candump.log     (ids in the DBC are node 1's; --node shifts them)
"""
import argparse
import json
import re
import sys

BO_RE = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)")
SG_RE = re.compile(
    r"^SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*"
    r"\(\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*\)\s*\[\s*([-+0-9.eE]+)\s*\|\s*([-+0-9.eE]+)\s*\]\s*\"([^\"]*)\"")
LOG_RE = re.compile(r"^\((\d+(?:\.\d+)?)\)\s+(\S+)\s+([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#(R\d?|[0-9A-Fa-f]*)\s*$")


def read_dbc(path):
    messages = {}
    current = None
    with open(path, encoding="utf-8") as f:
        for n, raw in enumerate(f, 1):
            line = raw.strip()
            m = BO_RE.match(line)
            if m:
                current = {"id": int(m.group(1)), "name": m.group(2), "dlc": int(m.group(3)),
                           "sender": m.group(4), "signals": []}
                messages[current["id"]] = current
                continue
            if line.startswith("SG_"):
                s = SG_RE.match(line)
                if not s or current is None:
                    raise ValueError(f"{path}:{n}: cannot read signal: {line}")
                current["signals"].append({
                    "name": s.group(1), "start": int(s.group(3)), "length": int(s.group(4)),
                    "intel": s.group(5) == "1", "signed": s.group(6) == "-",
                    "scale": float(s.group(7)), "offset": float(s.group(8)), "unit": s.group(11)})
                continue
            if line:
                current = None  # any other statement ends the message
    return messages


def raw_value(data, sig):
    if sig["intel"]:
        v = int.from_bytes(bytes(data).ljust(8, b"\0"), "little")
        u = (v >> sig["start"]) & ((1 << sig["length"]) - 1)
    else:  # Motorola: start is the MSB, bits counted in DBC's sawtooth order
        u, bit = 0, sig["start"]
        for _ in range(sig["length"]):
            byte, pos = divmod(bit, 8)
            u = (u << 1) | ((data[byte] >> pos) & 1 if byte < len(data) else 0)
            bit = bit - 1 if pos > 0 else bit + 15
    if sig["signed"] and u >> (sig["length"] - 1):
        u -= 1 << sig["length"]
    return u


def physical(raw, sig):
    if sig["scale"] == 1 and sig["offset"] == 0:
        return raw
    return round(raw * sig["scale"] + sig["offset"], 10)


def crc16_modbus(crc, data):
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", type=int, default=1)
    ap.add_argument("dbc")
    ap.add_argument("log")
    a = ap.parse_args()
    try:
        messages = read_dbc(a.dbc)
    except (OSError, ValueError) as e:
        print(f"dbc_decode: {e}", file=sys.stderr)
        return 1
    shift = a.node - 1
    by_id = {mid + shift: m for mid, m in messages.items()}
    status = 0
    stream_crc, stream_frames = None, 0
    with open(a.log, encoding="utf-8") as f:
        for n, raw in enumerate(f, 1):
            line = raw.strip()
            if not line:
                continue
            m = LOG_RE.match(line)
            if not m:
                print(f"dbc_decode: {a.log}:{n}: not a candump -L line: {line}", file=sys.stderr)
                return 1
            t, ident, payload = float(m.group(1)), int(m.group(3), 16), m.group(4)
            if len(m.group(3)) == 8 or payload.startswith("R"):
                continue  # extended, error or remote frames: not in this protocol
            data = bytes.fromhex(payload)
            msg = by_id.get(ident)
            if msg is None:
                continue
            if len(data) != msg["dlc"]:
                print(f"dbc_decode: {a.log}:{n}: {msg['name']} (0x{ident:03X}) has {len(data)} bytes, "
                      f"the DBC says {msg['dlc']}", file=sys.stderr)
                status = 2
                continue
            out = {"t": t, "id": ident, "name": msg["name"],
                   "signals": {s["name"]: physical(raw_value(data, s), s) for s in msg["signals"]}}
            if msg["name"] == "ResultSummary":
                stream_crc, stream_frames = 0xFFFF, 0
            if msg["name"] == "ResultEnd" and stream_crc is not None:
                out["check"] = {"crc": stream_crc, "crc_ok": stream_crc == out["signals"]["crc"],
                                "frames": stream_frames}
                stream_crc = None
            elif stream_crc is not None and msg["name"] in (
                    "ResultSummary", "ResultDepth", "SeamPoint", "SeamPointDir", "SeamPointWeld"):
                stream_crc = crc16_modbus(stream_crc, data)
                stream_frames += 1
            print(json.dumps(out))
    return status


if __name__ == "__main__":
    sys.exit(main())
