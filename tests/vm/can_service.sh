#!/bin/sh
# The head's own executable as a CAN service inside QEMU, on Debian's kernel with vcan (busybox sh).
# Packed by tests/vm/check_can_service.py through scripts/vm/vmtest (modules can, can-raw, can-dev,
# vcan; /test holds seamhead-head, can_unit_tests, cansend, candump and config/ with the head
# configuration, rig-small.yaml, scan.yaml and the scene).
#
#   can_service.sh NODE_ID HEARTBEAT_MS
#
# Brings up vcan0, runs the SocketCan.* gtests against the kernel, starts candump -L and the head
# (CAN holds control), then plays the PLC with cansend:
#   seq 32 acknowledge fault while the head still boots (one reply; what it says is reported);
#   seq 1 trigger (accepted) -> the result streams;  seq 2 trigger at once (busy, 1);
#   seq 3 a 5-byte command (bad argument, 8);
#   SIGUSR1 (cameras stall), seq 4 trigger (accepted, the scan fails: fault 4 / camera_timeout 1),
#   seq 5 trigger (fault active, 3), seq 6 acknowledge fault (accepted), SIGUSR1 (resume),
#   seq 7 trigger (accepted, a second result streams);  SIGTERM -> exit 0.
# The guest only waits for what it needs to go on; the host decodes the log against the DBC and
# checks everything. Prints the log and result.json between @@CANLOG-/@@RESULT- markers (no shared
# filesystem in the VM). Exit 0 when every step could be played.
node=${1:-5}
hb_ms=${2:-100}
cd /test || exit 1
log=/tmp/can.log
id() { printf '%03X' $(($1 + node)); }
CMD=$(id 0x100) REPLY=$(id 0x180) HB=$(id 0x700) END=$(id 0x500)
ms() { awk '{ printf "%d", $1 * 1000 }' /proc/uptime; }
t_start=$(ms)
step() { echo "@@STEP $(($(ms) - t_start)) ms: $*"; }

dump() {
  [ -n "$dump_pid" ] && kill "$dump_pid" 2>/dev/null && wait "$dump_pid" 2>/dev/null
  dump_pid=""
  echo "@@HEADLOG-BEGIN"
  [ -f /tmp/head.log ] && cat /tmp/head.log
  echo "@@HEADLOG-END"
  echo "@@CANLOG-BEGIN"
  [ -f $log ] && cat $log
  echo "@@CANLOG-END"
  for r in 1 2; do
    echo "@@RESULT$r-BEGIN"
    [ -f /tmp/result$r.json ] && cat /tmp/result$r.json
    echo "@@RESULT$r-END"
  done
}
fail() {
  echo "@@GUEST-FAIL: $*"
  [ -n "$head_pid" ] && kill -TERM "$head_pid" 2>/dev/null && sleep 2 && kill -KILL "$head_pid" 2>/dev/null
  dump
  exit 1
}
lines() { wc -l < $log; }
# wait_log <from line> <ERE> <timeout s>: a line after <from line> of the log matches.
wait_log() {
  n=$(($3 * 20))
  while [ $n -gt 0 ]; do
    tail -n +$(($1 + 1)) $log | grep -qE "$2" && return 0
    sleep 0.05
    n=$((n - 1))
  done
  return 1
}
# send <code> <seq>: a command frame of DLC 4; waits for its reply (code and seq echoed).
send() {
  from=$(lines)
  frame=$(printf '%s#%02X%02X0000' "$CMD" "$1" "$2")
  step "cansend $frame"
  ./cansend vcan0 "$frame" || fail "cansend $frame"
  wait_log "$from" " $REPLY#$(printf '%02X%02X' "$1" "$2")" 20 || fail "no reply to $frame"
  tail -n +$((from + 1)) $log | grep -E " $REPLY#$(printf '%02X%02X' "$1" "$2")" | head -1 | sed 's/^/  reply: /'
}
# wait_result <n> <file>: the n-th result end marker, then result.json of that scan.
wait_result() {
  n=$((limit_s * 20))
  while [ $n -gt 0 ]; do
    [ "$(grep -c " $END#" $log)" -ge "$1" ] && break
    sleep 0.05
    n=$((n - 1))
  done
  [ $n -gt 0 ] || fail "no result end marker #$1 within $limit_s s"
  step "result end marker #$1 seen"
  sid=$(grep " $END#" $log | tail -1 | sed -E 's/.*#(..)(..)(..)(..).*/0x\4\3\2\1/')
  n=$((limit_s * 20))
  while [ $n -gt 0 ]; do  # the head writes result.json after publishing (rename: whole file)
    if [ -f /tmp/out/result.json ] && grep -qE "\"scan_id\": *$((sid))," /tmp/out/result.json; then
      cp /tmp/out/result.json "$2"
      step "result.json of scan $((sid)) copied"
      return 0
    fi
    sleep 0.05
    n=$((n - 1))
  done
  fail "no result.json for scan $((sid))"
}
limit_s=90

step "node id $node (command $CMD, reply $REPLY, heartbeat $HB), heartbeat every $hb_ms ms, $(nproc) cpus"
ip link add dev vcan0 type vcan || fail "ip link add vcan0 type vcan"
ip link set up vcan0 || fail "ip link set up vcan0"
ip link show vcan0

# vcan has no bit rate: a result stream (LinkOverTheKernel: 603 frames) arrives as fast as the link
# writes it, and a socket with the default receive buffer (212992 bytes, a few hundred frames) drops
# the rest when its reader lags (seen: 4 of 6 runs lost 40..190 frames). A real bus paces the frames;
# here every socket gets room for a whole stream.
echo 4194304 > /proc/sys/net/core/rmem_default || fail "net.core.rmem_default"
step "SocketCan gtests against the kernel (rmem_default $(cat /proc/sys/net/core/rmem_default))"
SEAMHEAD_CAN_IF=vcan0 ./can_unit_tests --gtest_filter='SocketCan.*' > /tmp/gtest.log 2>&1
rc=$?
sed 's/^/  | /' /tmp/gtest.log
[ $rc = 0 ] || fail "SocketCan gtests exit $rc"
grep -q '\[  SKIPPED \]' /tmp/gtest.log && fail "SocketCan gtests skipped on a CAN kernel"
echo "@@GTEST: $(grep -E '^\[  PASSED  \]' /tmp/gtest.log)"

mkdir -p /tmp/out
./candump -L -r 8388608 vcan0 > $log 2>/tmp/candump.err &
dump_pid=$!
sleep 0.3
step "head start"
./seamhead-head --config config/head-vm-can.yaml > /tmp/head.log 2>&1 &
head_pid=$!
wait_log 0 " $HB#" 30 || fail "no heartbeat within 30 s"
# (0) while the head still configures (booting): an acknowledge fault, harmless whatever the answer.
if grep " $HB#" $log | tail -1 | grep -q "#00"; then
  step "booting heartbeat seen"
  send 3 32
else
  step "the head was no longer booting at its first heartbeat: no command sent while booting"
fi
wait_log 0 " $HB#01" 60 || fail "no idle heartbeat within 60 s"
step "first idle heartbeat"
sleep 1.5  # an idle stretch for the period

# (1) a trigger, (2) a trigger while busy, (3) a command of the wrong length.
send 1 1
send 1 2
from=$(lines)
step "cansend $CMD#0103000000 (DLC 5)"
./cansend vcan0 "$CMD#0103000000" || fail "cansend DLC 5"
wait_log "$from" " $REPLY#0103" 20 || fail "no reply to the 5-byte command"
wait_result 1 /tmp/result1.json
sleep 0.5

# (4) cameras stalled: a trigger fails with camera_timeout; refused while the fault stands; ack.
kill -USR1 $head_pid
sleep 0.3
from=$(lines)
send 1 4
wait_log "$from" " $HB#04..0100" 60 || fail "no fault heartbeat (state 4, error 1)"
step "fault heartbeat seen"
send 1 5
from=$(lines)
send 3 6
wait_log "$from" " $HB#05..0000" 20 || fail "no result-ready heartbeat after the ack"
step "fault cleared"
kill -USR1 $head_pid
sleep 0.3
send 1 7
wait_result 2 /tmp/result2.json
sleep 0.5

# (5) SIGTERM: the head stops and exits 0.
step "SIGTERM"
kill -TERM $head_pid
wait $head_pid
rc=$?
head_pid=""
step "head exited $rc"
echo "@@HEAD-EXIT: $rc"
sleep 0.3
dump
[ -s /tmp/candump.err ] && sed 's/^/candump: /' /tmp/candump.err
[ $rc = 0 ]
