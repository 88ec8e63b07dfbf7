# session: the sim's firmware on SocketCAN (vf-sim --can vcan0 --key) and executors one after the
# other, as a supervisor restarts them (issue 25, items 2, 1 and 14), all authenticated:
#   1 executor A commands target_one_block (seq 1) and is stopped after its DONE
#   2 executor B: its seq 1 is A's (seq, action, timeout) again: the sim runs it (BUSY, DONE with
#     B's session tag), it does not answer A's DONE; B goes on to classify_color (seq 2), stopped
#     after that DONE
#   3 executor C with --wait-arm, started at once (B may have commanded a seq 3 before it
#     stopped, which may still run): C commands nothing until the arm's authenticated heartbeat
#     says it is not BUSY (over CAN the arm's status answers commands only), then its seq 1,
#     below B's last seq: the sim takes it (a new session), it does not refuse it (FAILED
#     E_BAD_SEQ) nor meet it BUSY (E_BUSY): C's target_one_block is DONE, no FAULT
#   4 a slower sim (--realtime 0.25: its 300 ms of motion take 1.2 s) and executor D with a 300 ms
#     action timeout: D's timeout FAULT cancels the running command (ARM_CANCEL); the sim stops the
#     motion (FAILED "cancelled") before its own timeout would
#   5 executor E hears the sim (and commands what the props say); a third node sends
#     ARM_HEARTBEATs without authenticators (cangen) and the sim stops: E's "arm silent" FAULT
#     comes all the same
# The host decodes the captures against the DBC (tests/test_can_hil.py).
. /tests/lib.sh
URL='udpm://239.255.76.67:7667?ttl=0'
SIM_ARGS="--cameras none --red 2 --yellow 1 --seed 1 --models /models"
KEY="$OUT/can.key"
head -c 32 /dev/urandom | od -An -tx1 -v | tr -d ' \n' > "$KEY"; echo >> "$KEY"; chmod 600 "$KEY"

# wait_for PATTERN FILE SECONDS: until grep -q finds PATTERN (a basic regex) in FILE.
wait_for() {
    i=0
    while [ "$i" -lt $(($3 * 20)) ]; do
        grep -q "$1" "$2" 2>/dev/null && return 0
        sleep 0.05; i=$((i + 1))
    done
    return 1
}

# executor NAME UNTIL [ARGS...]: start vf-exec (keyed, CAN), wait (up to 60 s) for UNTIL in its
# log, stop it (SIGTERM). Returns 0 when UNTIL came.
executor() {
    name=$1; until=$2; shift 2
    vf-exec-count --can vcan0 --key "$KEY" --lcm-url "$URL" -v "$@" > "$OUT/exec_$name.log" 2>&1 & XP=$!
    wait_for "$until" "$OUT/exec_$name.log" 60; r=$?
    kill "$XP"; wait "$XP"
    return $r
}

# wait_idle CAPTURE: until the arm's heartbeat, after the capture's current end, says it is not
# BUSY (a stopped executor's last command may still run; a supervisor restart would meet E_BUSY)
wait_idle() {
    n=$(($(wc -l < "$1") + 1)); i=0
    while [ "$i" -lt 600 ]; do
        tail -n +"$n" "$1" | grep -q ' 711#[0-9A-F][0-9A-F]0[023][0-9A-F][0-9A-F]$' && return 0
        sleep 0.05; i=$((i + 1))
    done
    return 1
}

props() {  # perfect perception from the sim's truth, tagged with the key
    props_pub --lcm-url "$URL" --calib-digest "$(calib_digest)" --from-truth --duration-s 170 --key "$KEY" \
        > "$OUT/truth_$1.log" & PUB=$!
}

# 1-3: one sim, three executors
candump_start "$OUT/candump.log"
vf-sim run $SIM_ARGS --realtime 1 --lcm-url "$URL" --can vcan0 --key "$KEY" > "$OUT/sim.out" 2> "$OUT/sim.err" & SIM=$!
sleep 1
props 1
expect "A: target_one_block (seq 1) DONE" executor A 'arm DONE cmd 1 '
expect "the arm idle after A" wait_idle "$OUT/candump.log"
expect "B: its seq 1 (A's seq, action and timeout) and seq 2 DONE" executor B 'arm DONE cmd 2 '
expect "C (--wait-arm): its seq 1 (below B's last seq) answered" executor C 'arm DONE cmd 1 \|FAULT in' --wait-arm
kill "$PUB"; wait "$PUB"
kill "$SIM"; wait "$SIM"
candump_stop
for x in A B C; do
    expect "$x never in FAULT" sh -c "! grep -q 'FAULT in' '$OUT/exec_$x.log'"
    expect "$x: status frames all authentic" grep -q 'can: vcan0: auth ok [1-9][0-9]*, rejected unauth 0 mac 0 replay 0 fresh 0' "$OUT/exec_$x.log"
    # the arm's heartbeats run all the time: an executor that starts (or is stopped) between a
    # heartbeat and its authenticator sees one half of that pair, counted unauth; no more
    expect "$x: the arm's heartbeats authentic" grep -q 'heartbeat auth ok [1-9][0-9]*, rejected unauth [01] mac 0 replay 0 fresh 0' "$OUT/exec_$x.log"
done
# C heard the arm's state from its authenticated heartbeat before its first command: IDLE, or
# BUSY while B's last command still ran (then B's DONE or the next heartbeat, whichever came
# first, ended the wait: the capture's check in tests/test_can_hil.py says it was not BUSY)
expect "C waited for the arm's state from its authenticated heartbeat" \
    grep -q 'can: vcan0: arm \(IDLE\|BUSY\) (no command sent yet): from its authenticated heartbeat' "$OUT/exec_C.log"
expect "the sim saw three sessions" grep -q 'sessions 3)' "$OUT/sim.err"
expect "the sim answered no command from an old session's status" grep -q 'repeats 0,' "$OUT/sim.err"
expect "the sim refused nothing (no E_BAD_SEQ)" sh -c "! grep -q 'not after\|older than' '$OUT/sim.err'"

# 4: a slow sim; D's 300 ms timeout ends in FAULT while the sim still moves: the cancel stops it
candump_start "$OUT/cancel.log"
vf-sim run $SIM_ARGS --realtime 0.25 --lcm-url "$URL" --can vcan0 --key "$KEY" > "$OUT/sim_slow.out" 2> "$OUT/sim_slow.err" & SIM=$!
sleep 1
props 4
expect "D: timeout FAULT" executor D 'FAULT in .*not DONE within its timeout' --action-timeout-ms 300
expect "the sim stopped D's command on its cancel" wait_for 'cancel of cmd 1 (session tag' "$OUT/sim_slow.err" 5
sleep 0.5

# 5: E hears the sim; forged heartbeats (no authenticator) go on after the sim stops
vf-exec-count --can vcan0 --key "$KEY" --lcm-url "$URL" -v > "$OUT/exec_E.log" 2>&1 & XP=$!
expect "E hears the arm" wait_for 'can: vcan0: arm heard' "$OUT/exec_E.log" 5
cangen vcan0 -I 711 -L 3 -D i -g 50 & HB=$!
sleep 0.5
kill "$SIM"; wait "$SIM"
expect "E: arm silent FAULT despite the forged heartbeats" wait_for 'FAULT in .*arm silent: heartbeat lost' "$OUT/exec_E.log" 5
kill "$HB"; wait "$HB"
kill "$XP"; wait "$XP"
kill "$PUB"; wait "$PUB"
candump_stop
expect "E rejected the forged heartbeats (unauthenticated)" grep -q 'heartbeat auth ok [0-9]*, rejected unauth [1-9]' "$OUT/exec_E.log"
expect "the slow sim stopped the running command (before its own timeout would)" grep -q 'stopped 1,' "$OUT/sim_slow.err"
echo "--- sim"; tail -n 6 "$OUT/sim.err"; echo "--- slow sim"; tail -n 6 "$OUT/sim_slow.err"
for x in A B C D E; do echo "--- $x"; grep -E ' -> |FAULT|DONE|^can:|cancel' "$OUT/exec_$x.log" | sed 's/^/    /'; done
finish
