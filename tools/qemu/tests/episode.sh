# episode: a red-block episode to its end, twice in the same guest: the executor and the sim's
# firmware on LCM udpm, then on SocketCAN (vf-exec --can vcan0, vf-sim --can vcan0). Physics
# without cameras; props_pub --from-truth turns the sim's truth into certain props (perfect
# perception) and ends the run when no red block is left on the table. Both runs must reach the
# end safely and take the same decisions (state changes and commanded actions, in order).
. /tests/lib.sh
URL='udpm://239.255.76.67:7667?ttl=0'
SIM_ARGS="run --cameras none --realtime ${vfepisode_realtime:-1} --red 2 --yellow 1 --seed 1 --models /models"

run_episode() {  # run_episode lcm|can
    mode=$1; extra=""
    [ "$mode" = can ] && extra="--can vcan0"
    [ "$mode" = can ] && candump_start "$OUT/candump.log"
    vf-sim $SIM_ARGS --lcm-url "$URL" $extra > "$OUT/sim_$mode.out" 2> "$OUT/sim_$mode.err" & SIM=$!
    sleep 1
    vf-exec-count --lcm-url "$URL" $extra -v > "$OUT/exec_$mode.log" 2>&1 & EXEC=$!
    props_pub --lcm-url "$URL" --calib-digest "$(calib_digest)" --from-truth --duration-s 75 > "$OUT/truth_$mode.log"
    rc=$?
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
finish
