# peer: the executor (vf-exec --can vcan0) against cansend/candump from can-utils as an
# independent CAN peer playing the arm, with props_pub standing in for perception over LCM udpm
# (guest loopback). The host decodes the candump capture with cantools (tests/test_can_hil.py).
# Script (red_blocks table: q1 target, q2 classify, q3 place/leave, q4 back to q1):
#   1 no block: no command          2 block on table: target (seq 1), BUSY, DONE
#   3 targeted: classify (seq 2)    4 red: place (seq 3), unanswered: repeated 3 times; then
#     malformed, stale and foreign frames change nothing; BUSY, BUSY, DONE, DONE
#   5 target (seq 4), BUSY, then the arm falls silent: the executor ends in FAULT, sends nothing more
#   6 a second executor, idle: the arm falls silent with no command running: FAULT as well
#   7 a third executor, the arm beating: the CAN interface goes down under it: its last status
#     is FAULT with the I/O error as the reason, and it exits 1 (the unit does not restart it)
#   8 a fourth executor with a 300 ms action timeout, the arm beating but never answering: the
#     timeout FAULT ends the repeats of the open command (none after the FAULT heartbeat) and
#     an ARM_CANCEL for it goes out, repeated (the arm reports nothing) at most 3 times
#     (issue 25, item 1; capture cancel.log)
. /tests/lib.sh
URL='udpm://239.255.76.67:7667?ttl=0'
CAP="$OUT/candump.log"
LOG="$OUT/exec.log"
PROPS=/tmp/props

# wait_for PATTERN FILE SECONDS: until grep -q finds PATTERN (a basic regex) in FILE.
wait_for() {
    i=0
    while [ "$i" -lt $(($3 * 20)) ]; do
        grep -q "$1" "$2" 2>/dev/null && return 0
        sleep 0.05; i=$((i + 1))
    done
    return 1
}
count() { grep -c "$1" "$2" 2>/dev/null || true; }

# The arm's heartbeat: cangen (can-utils) sends 711#<counter lo><counter hi><0> every 100 ms,
# the incrementing payload (-D i) giving the counter byte, a state byte that stays IDLE (0) for
# the first 25.6 s, far longer than this test, and a session byte 0 (the arm serves no session
# yet): each executor's session tag is then 1 (docs/can.md "Sessions"), the last byte of its
# commands and byte 6 of the statuses that answer them. A C program keeps the period under load;
# a shell loop of cansend calls did not.
echo FFFF > "$PROPS"
candump_start "$CAP"
cangen vcan0 -I 711 -L 3 -D i -g 100 & HB_PID=$!
props_pub --lcm-url "$URL" --calib-digest "$(calib_digest)" --props block_on_table,block_targeted,block_red,block_yellow --file "$PROPS" & PUB_PID=$!
vf-exec-count --can vcan0 --lcm-url "$URL" --allow-unverified -v > "$LOG" 2>&1 & EXEC_PID=$!

# 1
expect "executor heartbeat on the bus" wait_for ' 710#' "$CAP" 5
sleep 1
expect "no command without a block" [ "$(count ' 110#' "$CAP")" -eq 0 ]
# 2
echo TFFF > "$PROPS"
expect "target_one_block commanded (seq 1, action 1, 20000 ms)" wait_for ' 110#0100000001204E01$' "$CAP" 5
cansend vcan0 111#0100000001000100; cansend vcan0 111#0100000002000100
# 3
echo TTFF > "$PROPS"
expect "classify_color commanded (seq 2, action 2)" wait_for ' 110#0200000002204E01$' "$CAP" 5
cansend vcan0 111#0200000002000100
# 4
echo TTTF > "$PROPS"
expect "place_block commanded (seq 3, action 3, 30000 ms)" wait_for ' 110#0300000003307501$' "$CAP" 5
sleep 1.2
expect "unanswered place_block repeated 3 times, unchanged" [ "$(count ' 110#0300000003307501$' "$CAP")" -eq 4 ]
cansend vcan0 111#030000000200          # wrong length
cansend vcan0 111#0300000009000100      # state out of range
cansend vcan0 111#0300000002000101      # reserved byte set
cansend vcan0 112#0300000002000100      # wrong ID (kernel filter)
cansend vcan0 00000111#0300000002000100 # extended ID (kernel filter)
cansend vcan0 111#0200000002000100      # late DONE of seq 2
cansend vcan0 111#0400000002000100      # DONE of a command never sent
sleep 0.7
expect "no malformed, late or foreign frame finished place_block" [ "$(count ' 110#04' "$CAP")" -eq 0 ]
cansend vcan0 111#0300000001000100; cansend vcan0 111#0300000001000100
echo TFFF > "$PROPS"
cansend vcan0 111#0300000002000100; cansend vcan0 111#0300000002000100
# 5
expect "next target_one_block commanded (seq 4)" wait_for ' 110#0400000001204E01$' "$CAP" 5
cansend vcan0 111#0400000001000100
kill "$HB_PID"; wait "$HB_PID"
expect "executor in FAULT after the arm fell silent" wait_for 'FAULT' "$LOG" 3
expect "executor heartbeat says FAULT (mode 4)" wait_for ' 710#[0-9A-F][0-9A-F]04$' "$CAP" 2
expect "the open target_one_block (seq 4, BUSY) cancelled (ARM_CANCEL)" wait_for ' 108#0400000001000000$' "$CAP" 2
echo TFFF > "$PROPS"
sleep 1
expect "nothing commanded after FAULT" [ "$(count ' 110#05' "$CAP")" -eq 0 ]
expect "executor still running (FAULT is a mode, not a crash)" kill -0 "$EXEC_PID"

kill "$EXEC_PID"; wait "$EXEC_PID"; rc=$?
expect "vf-exec stopped cleanly on SIGTERM" [ "$rc" -eq 0 ]
expect "nothing allocated after start-up (CAN backend, FAULT path included)" grep -q 'allocations after start-up: 0 (main thread 0)' "$LOG"

# 6 a second executor, idle (no block): the arm falls silent with no command running: FAULT too
echo FFFF > "$PROPS"
cangen vcan0 -I 711 -L 3 -D i -g 100 & HB_PID=$!
LOG2="$OUT/exec_idle.log"
vf-exec-count --can vcan0 --lcm-url "$URL" --allow-unverified -v > "$LOG2" 2>&1 & EXEC_PID=$!
sleep 1.5
expect "idle executor not in FAULT while the arm beats" sh -c "! grep -q FAULT '$LOG2'"
kill "$HB_PID"; wait "$HB_PID"
expect "idle executor in FAULT after the arm fell silent" wait_for 'FAULT' "$LOG2" 3
kill "$EXEC_PID"; wait "$EXEC_PID"
expect "idle executor commanded nothing" sh -c "! grep -q 'commanded' '$LOG2'"

candump_stop

# 7 the bus goes away under a running executor (outside any capture: candump ends with it)
cangen vcan0 -I 711 -L 3 -D i -g 100 & HB_PID=$!
LOG3="$OUT/exec_down.log"
vf-exec-count --can vcan0 --lcm-url "$URL" --allow-unverified -v > "$LOG3" 2>&1 & EXEC_PID=$!
sleep 1
expect "executor running while the arm beats" sh -c "! grep -q FAULT '$LOG3'"
ip link set vcan0 down
if wait_for 'stop (I/O error)' "$LOG3" 3; then wait "$EXEC_PID"; rc=$?; else kill "$EXEC_PID"; wait "$EXEC_PID"; rc=-1; fi
kill "$HB_PID" 2>/dev/null; wait "$HB_PID" 2>/dev/null
ip link set vcan0 up
expect "executor stopped with exit status 1 when vcan0 went down (got $rc)" [ "$rc" -eq 1 ]
expect "its last mode is FAULT, the I/O error the reason" grep -q 'FAULT in q1: I/O error: .* actuator' "$LOG3"
expect "nothing allocated after start-up on the I/O error path" grep -q 'allocations after start-up: 0 (main thread 0)' "$LOG3"

# 8 the timeout FAULT with no status at all (the arm beats, answers nothing)
CAP2="$OUT/cancel.log"
LOG4="$OUT/exec_cancel.log"
echo FFFF > "$PROPS"
candump_start "$CAP2"
cangen vcan0 -I 711 -L 3 -D i -g 100 & HB_PID=$!
vf-exec-count --can vcan0 --lcm-url "$URL" --allow-unverified --action-timeout-ms 300 -v > "$LOG4" 2>&1 & EXEC_PID=$!
sleep 1
echo TFFF > "$PROPS"
expect "target_one_block commanded with the 300 ms timeout (seq 1)" wait_for ' 110#01000000012C0101$' "$CAP2" 5
expect "timeout FAULT" wait_for 'FAULT in .*not DONE within its timeout' "$LOG4" 5
expect "the executor's heartbeat says FAULT" wait_for ' 710#[0-9A-F][0-9A-F]04$' "$CAP2" 2
expect "an ARM_CANCEL of seq 1 went out" wait_for ' 108#0100000001000000$' "$CAP2" 2
sleep 1.5  # more than 1 + 3 repeat periods
expect "the unanswered cancel went 1 + at most 3 times (the unit test checks the repeats and their end)" sh -c "[ \$(grep -c ' 108#' '$CAP2') -ge 1 ] && [ \$(grep -c ' 108#' '$CAP2') -le 4 ]"
kill "$EXEC_PID"; wait "$EXEC_PID"
kill "$HB_PID"; wait "$HB_PID"
candump_stop
expect "no command frame after the FAULT heartbeat (the host checks the order too)" sh -c "! sed -n '/ 710#[0-9A-F][0-9A-F]04\$/,\$p' '$CAP2' | grep -q ' 110#'"

kill "$PUB_PID"; wait "$PUB_PID"
echo "--- exec log"; cat "$LOG"
echo "--- capture: $(wc -l < "$CAP") frames"
finish
