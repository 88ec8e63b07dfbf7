// SocketCAN transport of vf-sim: the arm's firmware on a CAN bus (can/verifsa.dbc,
// docs/can.md). ARM_CMD and EXEC_HEARTBEAT in, ARM_STATUS and ARM_HEARTBEAT out; the protocol
// itself stays in firmware.c, this layer adds what CAN needs:
//   - sessions: a command with another session tag than the one served now starts a new session
//     (a restarted executor: its seq counts from 1 again); the firmware gets a strictly newer
//     vfFwCmd.session for it (the wall clock then). A status goes out with its command's tag while
//     that session is served, else VF_CAN_SESSION_NONE; the heartbeat names the tag served;
//   - a repeated command (same session tag, seq, action and timeout as the last one handed to the
//     firmware: the executor repeats a command it got no status for) is answered with the last
//     status sent for that seq and never handed to the firmware again (it would run twice or be
//     refused);
//   - ARM_CANCEL (the executor's FAULT): the running command with that (tag, seq) is stopped
//     (vf_fwCancel: FAILED E_MOTION "cancelled") and no command of that tag up to that seq is
//     started afterwards (FAILED E_BAD_SEQ: a repeat still in a queue);
//   - ARM_CMD frames with a wrong length or a field out of range are dropped and counted (the
//     kernel filter admits only ARM_CMD and EXEC_HEARTBEAT IDs);
//   - the arm's heartbeat every VF_CAN_HEARTBEAT_PERIOD_MS with a counter and the arm's state;
//   - the executor's heartbeat is watched: silence longer than VF_CAN_HEARTBEAT_TIMEOUT_MS is
//     counted and logged (the running action ends by its own timeout; nothing new starts
//     without a command, and a command is a sign of life).
//   - with a key (--key FILE): a command, a cancel or an executor heartbeat is decoded only after
//     its authenticator frame verified (can/can_secoc.h); unauthenticated, forged, replayed or
//     stale ones are counted by reason and never reach the firmware (a heartbeat: no sign of
//     life); each ARM_STATUS and ARM_HEARTBEAT goes out with a fresh authenticator.
// Action ids are mapped to the scene's names (vfScene.action_id); an id the scene does not have
// reaches the firmware with an empty name, which answers FAILED E_UNKNOWN_ACTION.

#ifndef VF_SIM_CAN_ENDPOINT_H_
#define VF_SIM_CAN_ENDPOINT_H_

#include <stdint.h>

#include "../can/can_secoc.h"
#include "firmware.h"

typedef struct vfCan_ vfCan;

// Counters (monotonic from vf_canMake).
typedef struct {
    int64_t rx_frames;          // frames read
    int64_t rx_cmd;             // valid ARM_CMD frames
    int64_t repeats;            // of those, repeats answered with the last status
    int64_t rejected;           // frames dropped: wrong ID, length or range
    int64_t exec_heartbeats;    // valid EXEC_HEARTBEAT frames with a new counter
    int64_t exec_silences;      // times the executor's heartbeat stopped
    int64_t tx_status;          // ARM_STATUS frames sent
    int64_t tx_heartbeat;       // ARM_HEARTBEAT frames sent
    int64_t tx_dropped;         // frames not sent: transmit queue full
    int64_t tx_errors;          // frames not sent: other send errors
    int64_t tx_auth;            // authenticator frames sent (with a key)
    int64_t rx_cancel;          // valid ARM_CANCEL frames
    int64_t cancel_stopped;     // of those, ones that stopped a running command
    int64_t refused_cancelled;  // commands not started: cancelled before (a queued repeat)
    int64_t sessions;           // session tags seen (new executor sessions)
} vfCanCounters;

// Open a raw CAN socket on iface, filtered to ARM_CANCEL, ARM_CMD and EXEC_HEARTBEAT (+ their
// authenticators with a key), and register a status sink on fw. key_path: the deployment key file (vf_key.h), or NULL:
// unauthenticated (said on stderr). Returns NULL with a message in err on failure (no such
// interface, socket error, a bad key file, VF_FW_MAXSINK sinks already). verbose: 0 quiet,
// 1 events, 2 every frame (stderr).
vfCan* vf_canMake(const char* iface, vfFirmware* fw, int verbose, const char* key_path, char* err, int err_sz);

// Close the socket and free c. Nullable: c.
void vf_canFree(vfCan* c);

// Handle the frames that arrive within timeout [s] (0: only those waiting) and send the
// heartbeat when due. Call at least every VF_CAN_HEARTBEAT_PERIOD_MS. Returns the number of
// frames handled, or VF_EIO when the socket fails (errno set).
int vf_canHandle(vfCan* c, double timeout);

// The socket (for poll/select), -1 if c is NULL.
int vf_canFd(const vfCan* c);

// The counters.
const vfCanCounters* vf_canCounters(const vfCan* c);

// The authentication counters of ARM_CMD (all 0 without a key).
const vf_can_secoc_counters* vf_canAuthCounters(const vfCan* c);

#endif  // VF_SIM_CAN_ENDPOINT_H_
