# bench: command-to-status round trip in the guest, over vcan0 (the DBC's frames on a raw CAN
# socket) and over LCM udpm (arm_cmd_t / arm_status_t on the guest's loopback), the same way:
# one command at a time, timed from send to its DONE, an echo process answering at once.
# bench/bench_can.py reads the RTT lines. N round trips each: $vfbench_n (default 1000).
# CAN twice: unauthenticated, then with a key (each frame followed by its authenticator,
# can/can_secoc.h); and the per-frame cost of making / checking one authenticator (MAC line).
. /tests/lib.sh
N=${vfbench_n:-1000}
URL='udpm://239.255.76.67:7667?ttl=0'
rtt can-echo vcan0 120 & ECHO=$!
sleep 0.3
rtt can vcan0 "$N" | tee "$OUT/can.txt"
kill "$ECHO"; wait "$ECHO"
KEY=/tmp/bench.key
head -c 32 /dev/urandom | od -An -tx1 -v | tr -d ' \n' > "$KEY"; echo >> "$KEY"; chmod 600 "$KEY"
rtt can-echo vcan0 120 "$KEY" & ECHO=$!
sleep 0.3
rtt can vcan0 "$N" "$KEY" | tee "$OUT/can_auth.txt"
kill "$ECHO"; wait "$ECHO"
rtt mac - 20000 | tee "$OUT/mac.txt"
rtt lcm-echo "$URL" 120 & ECHO=$!
sleep 0.3
rtt lcm "$URL" "$N" | tee "$OUT/lcm.txt"
kill "$ECHO"; wait "$ECHO"
expect "CAN round trips measured" grep -q 'RTT transport=can n=[1-9]' "$OUT/can.txt"
expect "authenticated CAN round trips measured" grep -q 'RTT transport=can_auth n=[1-9]' "$OUT/can_auth.txt"
expect "MAC cost measured" grep -q 'MAC n=20000 .* bad=0' "$OUT/mac.txt"
expect "LCM round trips measured" grep -q 'RTT transport=lcm n=[1-9]' "$OUT/lcm.txt"
finish
