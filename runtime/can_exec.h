// can_exec: the executor's side of the verifsa CAN protocol (docs/can.md), as a pure state
// machine: frames and clock readings in, frames to send and status reports out. No sockets, no
// allocation, O(1) per call. runtime/can_transport.c wires it to a socket as the transport.h
// backend "can"; tests/test_can_exec.py drives it on the host through can_exec_test.c.
//
// Rules it implements (the executor core, vf_exec.c, then judges seq and state):
// - Arm heartbeat: alive while a heartbeat with a NEW counter value arrived within
//   VF_CAN_HEARTBEAT_TIMEOUT_MS (a frame repeating the last counter does not count; gaps in the
//   counter are counted as lost heartbeats). ARM_STATUS frames do not count as heartbeats.
// - Silence: when the arm stops being alive (after it was heard), vf_can_exec_poll says so once;
//   the backend reports it as -VFT_ESILENT and the executor declares FAULT at once, with or
//   without a command running. While silent, or before the arm was ever heard, commands are
//   refused (-VF_CAN_E_SILENT): the executor faults on the failed send.
// - Sessions: the first command fixes this executor's 8-bit session tag as the tag after the one
//   the arm's heartbeat says it serves (so it differs from the predecessor's); every command and
//   cancel carries it. A status is this session's (st->session = the commands' session) only
//   with this tag; any other tag reports session 0 (another session's, or none) and never
//   answers, closes or stops repeating a command of ours.
// - Commands: encoded per the DBC; an open command with no status at all for it after
//   VF_CAN_CMD_RETRY_MS is sent again unchanged (same seq), at most VF_CAN_CMD_RETRIES times;
//   the firmware answers a repeated seq with its current status and never runs it twice.
// - FAULT (vf_can_exec_cancel, or a poll with mode FAULT): the open command is closed, never
//   repeated again, and an ARM_CANCEL for it goes out at once, repeated like a command until the
//   arm reports the seq not BUSY (at most VF_CAN_CMD_RETRIES times); from then on every command
//   is refused (-VF_CAN_E_STATE): FAULT is for good (issue 25, item 1).
// - Frames with a wrong ID, length or range are reported as malformed (-VFT_E* codes) and
//   never become a status; valid status frames are reported whatever their seq.
// - With a key (vf_can_exec_key): every command goes out with its authenticator frame (a repeat
//   with a new one), and a status is decoded and reported only after its authenticator verified
//   (can_secoc.h); an unauthenticated, forged, replayed or stale status is counted under its
//   reason (sec.n) and never reported. The heartbeats too: ours go out with an authenticator,
//   and the arm's count as a sign of life only once theirs verified (sec_hb; issue 25, item 14).
// - The arm's state before our first command: ARM_STATUS frames answer commands only, so until
//   this executor's first command each new arm heartbeat (authenticated, with a key) is also
//   reported as a status: seq 0, session 0 (no command of ours), IDLE or BUSY (BUSY while the
//   heartbeat says BUSY, a predecessor's command running; IDLE, DONE, FAILED: the arm is not
//   moving), stamped at reception. That is what `vf-exec --wait-arm` waits for (vf_exec.c).
//   A forged, replayed or unauthenticated heartbeat (with a key) reports nothing. Without a key
//   the heartbeat is reported too, as every unauthenticated status is: a forger on the bus could
//   as well send an ARM_STATUS or a command (docs/can.md "Authentication"); can_transport.c logs
//   that the state came from an unauthenticated heartbeat.
#ifndef VF_CAN_EXEC_H
#define VF_CAN_EXEC_H

#include <linux/can.h>
#include <stdint.h>

#include "can_proto.h"
#include "can_secoc.h"
#include "transport.h"

// Frames one vf_can_exec_poll may ask to send: a heartbeat, a repeat or a cancel; each + its auth.
#define VF_CAN_EXEC_MAX_TX 4

// Counters (monotonic from init).
typedef struct vf_can_exec_counters_ {
    int64_t rx_frames;     // frames handed to vf_can_exec_rx
    int64_t rx_status;     // valid ARM_STATUS frames
    int64_t rx_heartbeat;  // valid ARM_HEARTBEAT frames with a new counter
    int64_t rx_hb_status;  // of these, reported as the arm's status (before our first command)
    int64_t rej_id;        // frames with an ID (or flags) not for the executor
    int64_t rej_len;       // frames with the wrong DLC
    int64_t rej_range;     // frames with a signal out of range
    int64_t rx_secoc;      // with a key: status and heartbeat frames held for their authenticator,
                           // and authenticators rejected (by reason in sec.n, sec_hb.n); an
                           // accepted authenticator counts as its status or heartbeat
    int64_t rx_other;      // valid status frames of another session's tag (or none): session 0
    int64_t hb_repeat;     // heartbeats repeating the last counter (not alive)
    int64_t hb_lost;       // heartbeats missing by the counter's gaps
    int64_t tx_cmd;        // commands encoded (first sends)
    int64_t tx_repeat;     // commands sent again (no status within VF_CAN_CMD_RETRY_MS)
    int64_t tx_heartbeat;  // heartbeats encoded
    int64_t tx_cancel;     // ARM_CANCEL frames encoded (first sends and repeats)
    int64_t silences;      // times the arm went silent
    int64_t refused;       // commands refused because the arm was silent
} vf_can_exec_counters;

// The state (static storage in the caller). Times are CLOCK_MONOTONIC [us].
typedef struct vf_can_exec_ {
    int arm_heard;                  // 1 once a heartbeat arrived
    int arm_alive;                  // 1 while heartbeats keep coming
    uint8_t arm_counter;            // last heartbeat counter
    uint8_t arm_state;              // state in the last heartbeat
    uint8_t arm_session;            // session tag in the last heartbeat (the one the arm serves)
    uint8_t tag;                    // our session tag, fixed by the first command (0: none yet)
    int64_t session;                // our session (vftCmd.session of the first command)
    int64_t arm_last_us;            // when the last new heartbeat arrived
    uint8_t tx_counter;             // our next heartbeat counter
    int64_t hb_next_us;             // when our next heartbeat is due
    int8_t mode;                    // executor mode to put in our heartbeat
    int cmd_open;                   // 1: a command was sent and no DONE/FAILED for it yet (repeats allowed)
    int cmd_final;                  // 1: DONE or FAILED for the last command arrived (nothing to cancel)
    int cmd_answered;               // 1: some status for the open command arrived
    struct can_frame cmd_frame;     // the open command's frame (for repeats)
    int64_t cmd_seq;                // seq of the last command (0: none)
    int64_t cmd_sent_us;            // when the open command was last sent
    int cmd_repeats;                // repeats of the open command so far
    int faulted;                    // 1: cancelled (FAULT): every command is refused from now on
    int cancel_open;                // 1: an ARM_CANCEL awaits the arm's report that seq is not BUSY
    struct can_frame cancel_frame;  // its frame (for repeats)
    int64_t cancel_seq;             // the seq it stops
    int64_t cancel_sent_us;         // when it was last sent
    int cancel_repeats;             // its repeats so far
    vf_can_secoc sec;               // ARM_CMD's and ARM_CANCEL's freshness (sender), ARM_STATUS's
                                    // (receiver); sec.n counts
    vf_can_secoc sec_hb;            // EXEC_HEARTBEAT's freshness (sender), ARM_HEARTBEAT's (receiver)
    int64_t fv_offset_us;           // freshness clock = monotonic + this (wall clock at vf_can_exec_key)
    vf_can_exec_counters n;
} vf_can_exec;

// Initialise x at time now_us. Our first heartbeat is due at once. Pointers below: never NULL
// unless said otherwise.
void vf_can_exec_init(vf_can_exec* x, int64_t now_us);

// Authenticate with key from now on (NULL: unauthenticated, the default after init); now_us and
// real_us are the same instant on the monotonic and the wall clock. The freshness clock is the
// wall clock at this call plus monotonic time since: a wall-clock step never moves it back.
void vf_can_exec_key(vf_can_exec* x, const vfkKey* key, int64_t now_us, int64_t real_us);

// A frame arrived at now_us (monotonic) / real_us (wall clock, the report's utime).
// Returns 1 when *st / *err hold a report for the executor: a valid status (err 0), a new arm
// heartbeat before our first command (err 0, seq 0, see above) or a malformed status (err a
// negated VFT_E* code, st zeroed); 0 when the frame was consumed (a heartbeat after our first
// command, or counted and dropped: a frame not meant for the executor).
int vf_can_exec_rx(vf_can_exec* x, const struct can_frame* f, int64_t now_us, int64_t real_us, vftStatus* st, int* err);

// Encode cmd for sending at now_us into *f and make it the open command; with a key, also its
// authenticator frame into *auth (send it right after f). Returns the number of frames to send
// (1: f; 2: f then auth). The first command fixes the session tag (see above).
// Fails: -VF_CAN_E_ARG (NULL), -VF_CAN_E_RANGE (seq, action or timeout outside the DBC's range),
// -VF_CAN_E_SILENT (the arm is not alive: never heard, or silent; counted in refused),
// -VF_CAN_E_STATE (cancelled: the executor is in FAULT; counted in refused).
int vf_can_exec_cmd(vf_can_exec* x, const vftCmd* cmd, int64_t now_us, struct can_frame* f, struct can_frame* auth);

// FAULT at now_us: close the open command for good (no repeat) and refuse every later command;
// when a command was open (sent, no DONE or FAILED for it yet), its ARM_CANCEL (and, with a key,
// its authenticator) goes into tx[0..*ntx-1] to be sent now and is repeated by vf_can_exec_poll
// until the arm reports that seq not BUSY. Idempotent: a second call sends nothing.
void vf_can_exec_cancel(vf_can_exec* x, int64_t now_us, struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx);

// Time passed (call at least every VF_CAN_HEARTBEAT_PERIOD_MS): writes the frames due now into
// tx[0..*ntx-1] (our heartbeat with mode, a repeat of the open command or of the cancel, each with
// a new authenticator; a frame waiting too long for its authenticator is dropped) and checks the
// arm's heartbeat. mode FAULT (exec_status_t) cancels as vf_can_exec_cancel does, before anything
// is repeated. Returns 1 when the arm just went silent (once per silence; an open command is
// closed: no repeats), else 0. mode < 0 keeps the last mode.
int vf_can_exec_poll(vf_can_exec* x, int64_t now_us, int mode, struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx);

#endif  // VF_CAN_EXEC_H
