# Helpers for the guest tests (sourced by /tests/<name>.sh; busybox sh).
# A test prints what it checks and exits 0 only when everything held.

failures=0
ok()   { echo "ok: $*"; }
bad()  { echo "FAIL: $*"; failures=$((failures + 1)); }
expect() { # expect "what" command...: the command must exit 0
    what=$1; shift
    if "$@"; then ok "$what"; else bad "$what"; fi
}
finish() { [ "$failures" -eq 0 ] && { echo "all checks held"; exit 0; }; echo "$failures checks failed"; exit 1; }

# Start candump on vcan0 in the background, logging to $1 (candump -L format); sets CANDUMP_PID.
candump_start() {
    candump -L vcan0 > "$1" &
    CANDUMP_PID=$!
    sleep 0.2
}
# Stop the candump started by candump_start (by its PID), after the bus has drained.
candump_stop() {
    sleep 0.2
    kill "$CANDUMP_PID" 2>/dev/null
    wait "$CANDUMP_PID" 2>/dev/null
}

# calib_digest: the calibration digest of the executor's table (props_pub must carry it).
calib_digest() { vf-exec-count --version | sed -n 's/^calibration digest 0x\([0-9a-f]*\);.*/\1/p'; }
