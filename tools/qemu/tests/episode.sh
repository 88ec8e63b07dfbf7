# episode: a red-block episode to its end, twice in the same guest: the executor and the sim's
# firmware on LCM udpm, then on SocketCAN (vf-exec --can vcan0, vf-sim --can vcan0). Physics
# without cameras; props_pub --from-truth turns the sim's truth into certain props (perfect
# perception) and ends the run when no red block is left on the table. Both runs must reach the
# end safely and take the same decisions (state changes and commanded actions, in order).
# The CAN run is authenticated (--key on both, docs/can.md "Authentication") while an attacker on
# the bus sends an unauthenticated command, a command with a forged authenticator and a replay of
# the executor's first command pair: the sim must reject each by its reason and act on none.
. /tests/lib.sh
URL='udpm://239.255.76.67:7667?ttl=0'
SIM_ARGS="run --cameras none --realtime ${vfepisode_realtime:-1} --red 2 --yellow 1 --seed 1 --models /models"

# The deployment key: 64 hex digits and a newline, mode 0600 (core/authkey.py makes it on a robot);
# kept in $OUT so that the host checks the captured MACs with it (tests/test_can_hil.py).
KEY="$OUT/can.key"
head -c 32 /dev/urandom | od -An -tx1 -v | tr -d ' \n' > "$KEY"; echo >> "$KEY"; chmod 600 "$KEY"

# attack: frames from a third node on the bus, after the first command went by (vcan0 log $1)
attack() {
    i=0
    while [ $i -lt 100 ] && ! grep -q ' vcan0 120#' "$1"; do sleep 0.1; i=$((i + 1)); done
    sleep 0.5
    cansend vcan0 110#E803000003307501                                   # seq 1000: no authenticator
    sleep 0.3
    cansend vcan0 110#E903000003307501; cansend vcan0 120#0000000000000000  # seq 1001: forged MAC
    sleep 0.3
    cansend vcan0 "$(grep -m1 ' vcan0 110#' "$1" | sed 's/.* //')"       # the executor's first pair
    cansend vcan0 "$(grep -m1 ' vcan0 120#' "$1" | sed 's/.* //')"
}

run_episode() {  # run_episode lcm|can
    mode=$1; extra=""
    [ "$mode" = can ] && extra="--can vcan0 --key $KEY"
    [ "$mode" = can ] && candump_start "$OUT/candump.log"
    vf-sim $SIM_ARGS --lcm-url "$URL" $extra > "$OUT/sim_$mode.out" 2> "$OUT/sim_$mode.err" & SIM=$!
    sleep 1
    vf-exec-count --lcm-url "$URL" $extra -v > "$OUT/exec_$mode.log" 2>&1 & EXEC=$!
    [ "$mode" = can ] && { attack "$OUT/candump.log" & ATTACK=$!; }
    # the CAN run is keyed end to end: --key also makes the executor accept only tagged props
    props_pub --lcm-url "$URL" --calib-digest "$(calib_digest)" --from-truth --duration-s 75 \
        $([ "$mode" = can ] && echo --key "$KEY") > "$OUT/truth_$mode.log"
    rc=$?
    [ "$mode" = can ] && wait "$ATTACK"
    sleep 0.3
    kill "$EXEC"; wait "$EXEC"
    kill "$SIM"; wait "$SIM"
    [ "$mode" = can ] && candump_stop
    echo "--- $mode: truth"; cat "$OUT/truth_$mode.log"
    echo "--- $mode: sim"; tail -n 3 "$OUT/sim_$mode.err"; cat "$OUT/sim_$mode.out"
    grep -E ' -> |FAULT|stop|^can:' "$OUT/exec_$mode.log" | sed 's/^/    /'
    # The decisions that matter: state changes and commands (noops in place depend on timing).
    sed -n 's/^vf-exec \[ *[0-9.]*\] \(q[0-9]* -> q[0-9]* \[[^]]*\]\).*/\1/p' "$OUT/exec_$mode.log" > "$OUT/decisions_$mode.txt"
    return $rc
}

expect "LCM episode reaches its end (no red block on the table)" run_episode lcm
expect "CAN episode reaches its end (no red block on the table)" run_episode can
for m in lcm can; do
    expect "$m: no unsafe event, no yellow block in the bin" grep -q 'EPISODE END .* yellow_in_bin=0 unsafe=0' "$OUT/truth_$m.log"
    expect "$m: executor never in FAULT" sh -c "! grep -q FAULT '$OUT/exec_$m.log'"
    expect "$m: nothing allocated after start-up" grep -q 'allocations after start-up: 0 (main thread 0)' "$OUT/exec_$m.log"
done
echo "--- decisions (lcm | can)"; paste "$OUT/decisions_lcm.txt" "$OUT/decisions_can.txt"
expect "same decisions over CAN as over LCM" cmp "$OUT/decisions_lcm.txt" "$OUT/decisions_can.txt"
expect "the episode commanded actions" grep -q 'place_block' "$OUT/decisions_can.txt"
expect "the CAN run's commands were on the bus" grep -q ' vcan0 110#' "$OUT/candump.log"
expect "a 64-hex key was made" sh -c "[ \$(head -c 64 '$KEY' | tr -dc 0-9a-f | wc -c) -eq 64 ]"
expect "both ends authenticated" sh -c "grep -q 'frames authenticated' '$OUT/sim_can.err' && grep -q 'frames authenticated' '$OUT/exec_can.log'"
# vf-sim: can vcan0: auth ok N, rejected unauth U mac M replay R fresh F, tx auth T
set -- $(sed -n 's/.*auth ok \([0-9]*\), rejected unauth \([0-9]*\) mac \([0-9]*\) replay \([0-9]*\) fresh \([0-9]*\).*/\1 \2 \3 \4 \5/p' "$OUT/sim_can.err") 0 0 0 0 0
echo "--- sim auth counters: ok $1, rejected unauth $2 mac $3 replay $4 fresh $5"
expect "the sim authenticated the executor's commands" [ "$1" -ge 1 ]
expect "the unauthenticated command was rejected as such" [ "$2" -ge 1 ]
expect "the forged command was rejected: wrong MAC" [ "$3" -ge 1 ]
expect "the replayed pair was rejected: replay or stale" [ $(($4 + $5)) -ge 1 ]
expect "the executor's status frames: none forged, replayed or stale" grep -q 'auth ok [1-9][0-9]*, rejected unauth [0-9]* mac 0 replay 0 fresh 0' "$OUT/exec_can.log"
finish
