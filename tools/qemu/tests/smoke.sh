# smoke: the kernel's CAN stack, can_sock.h and can_proto.h together, with candump listening.
. /tests/lib.sh
expect "vcan0 is a vcan link" sh -c '/bin/ip -d link show vcan0 | grep -q vcan'
candump_start "$OUT/candump.log"
expect "can_selftest vcan0" can_selftest vcan0
cansend vcan0 711#070000 || bad "cansend"
candump_stop
cat "$OUT/candump.log"
expect "candump saw the ARM_CMD" grep -q ' vcan0 110#0100000003307501$' "$OUT/candump.log"
expect "candump saw the ARM_STATUS" grep -q ' vcan0 111#0100000002000100$' "$OUT/candump.log"
expect "candump saw cansend's heartbeat" grep -q ' vcan0 711#070000$' "$OUT/candump.log"
finish
