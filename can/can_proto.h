// verifsa CAN protocol, version 2: encoders and decoders for the frames of can/verifsa.dbc.
//
// Pure functions on struct can_frame: no sockets, no allocation, no global state; every call is
// O(1) and touches only its arguments. The DBC is the source of truth; tests/test_can_proto.py
// checks these functions against cantools' reading of the DBC, frame by frame.
//
// Return values: >= 0 success, else a negated VF_CAN_E_* code from the list below.
// Socket I/O: can/can_sock.h. The protocol's rules (repeats, heartbeats, silence): docs/can.md.
#ifndef VF_CAN_PROTO_H
#define VF_CAN_PROTO_H

#include <linux/can.h>
#include <stdint.h>

#include "vf_wire.h"  // the wire's constants, from lcmtypes/*.lcm (gen/lcmtypes/c, made by make lcmgen)

#define VF_CAN_PROTO_VERSION 2  // the DBC's VERSION "verifsa-can/2" (2: sessions, ARM_CANCEL; docs/can.md)

// ---- frame IDs (11-bit standard frames; lower ID wins arbitration) ----
#define VF_CAN_ID_ARM_CANCEL     0x108u  // executor -> arm   (DBC BO_ 264): stop a command (FAULT)
#define VF_CAN_ID_ARM_CMD        0x110u  // executor -> arm   (DBC BO_ 272)
#define VF_CAN_ID_ARM_STATUS     0x111u  // arm -> executor   (DBC BO_ 273)
#define VF_CAN_ID_EXEC_HEARTBEAT 0x710u  // executor -> arm   (DBC BO_ 1808)
#define VF_CAN_ID_ARM_HEARTBEAT  0x711u  // arm -> executor   (DBC BO_ 1809)

// ---- frame lengths (the DLC must equal these exactly) ----
#define VF_CAN_DLC_ARM_CANCEL     8
#define VF_CAN_DLC_ARM_CMD        8
#define VF_CAN_DLC_ARM_STATUS     8
#define VF_CAN_DLC_EXEC_HEARTBEAT 2
#define VF_CAN_DLC_ARM_HEARTBEAT  3  // + the session tag the arm serves

#if VF_CAN_DLC_ARM_CMD > CAN_MAX_DLEN || VF_CAN_DLC_ARM_STATUS > CAN_MAX_DLEN || VF_CAN_DLC_ARM_CANCEL > CAN_MAX_DLEN
#error "a verifsa frame does not fit a classic CAN frame"
#endif

// ---- timing (DBC GenMsgCycleTime, docs/can.md) ----
#define VF_CAN_HEARTBEAT_PERIOD_MS  100  // each side sends its heartbeat this often
#define VF_CAN_HEARTBEAT_TIMEOUT_MS 500  // no new peer heartbeat for this long: peer is silent
#define VF_CAN_CMD_RETRY_MS         200  // no status at all for a command: send it again, unchanged
#define VF_CAN_CMD_RETRIES          3    // at most this many repeats of one command

// ---- signal values ----
// The arm's states, errors and the executor's modes are the LCM messages' (vf_wire.h); the DBC's
// ranges (tests/test_can_proto.py) must equal them.
#define VF_CAN_ARM_IDLE      VF_ARM_STATUS_T_IDLE  // ARM_STATUS.state, ARM_HEARTBEAT.state
#define VF_CAN_ARM_BUSY      VF_ARM_STATUS_T_BUSY
#define VF_CAN_ARM_DONE      VF_ARM_STATUS_T_DONE
#define VF_CAN_ARM_FAILED    VF_ARM_STATUS_T_FAILED
#define VF_CAN_ARM_STATE_MAX VF_ARM_STATUS_T_FAILED

#define VF_CAN_ERR_MAX  VF_ARM_STATUS_T_E_MOTION  // ARM_STATUS.error: arm_status_t.E_NONE .. E_MOTION
#define VF_CAN_MODE_MAX VF_EXEC_STATUS_T_FAULT    // EXEC_HEARTBEAT.mode: exec_status_t.RUN .. FAULT
#if VF_ARM_STATUS_T_IDLE != 0 || VF_ARM_STATUS_T_E_NONE != 0 || VF_EXEC_STATUS_T_RUN != 0
#error "the CAN signals count from 0 (can/verifsa.dbc): lcmtypes/*.lcm no longer does"
#endif
#if VF_CAN_ERR_MAX != 5 || VF_CAN_MODE_MAX != 4 || VF_CAN_ARM_STATE_MAX != 3
#error "lcmtypes/*.lcm and can/verifsa.dbc's signal ranges differ: change the DBC (a new protocol version) too"
#endif

#define VF_CAN_ACTION_MIN     1  // ARM_CMD.action: never 0 (noop is never commanded)
#define VF_CAN_ACTION_MAX     255
#define VF_CAN_SEQ_MIN        1  // ARM_CMD.seq starts at 1; ARM_STATUS.seq may be 0 (idle)
#define VF_CAN_SEQ_MAX        UINT32_MAX
#define VF_CAN_TIMEOUT_MIN_MS VF_ARM_CMD_T_TIMEOUT_MIN_MS
#define VF_CAN_TIMEOUT_MAX_MS VF_ARM_CMD_T_TIMEOUT_MAX_MS  // the 16-bit signal's maximum
#if VF_ARM_CMD_T_TIMEOUT_MAX_MS != UINT16_MAX
#error "arm_cmd_t.TIMEOUT_MAX_MS no longer fits ARM_CMD.timeout_ms (16 bits, can/verifsa.dbc)"
#endif
// Session tags (docs/can.md "Sessions"): 8 bits naming the executor's session on the bus. A command
// and a cancel carry 1..255; a status carries its command's tag, or VF_CAN_SESSION_NONE when it
// answers no command of the session the arm serves now; the arm's heartbeat says which it serves.
#define VF_CAN_SESSION_NONE 0
#define VF_CAN_SESSION_MIN  1
#define VF_CAN_SESSION_MAX  255

// ---- error codes (returned negated) ----
#define VF_CAN_OK       0
#define VF_CAN_E_ARG    1   // a NULL pointer or an argument outside its documented range
#define VF_CAN_E_ID     2   // frame ID is not the message's, or an EFF/RTR/ERR flag is set
#define VF_CAN_E_LEN    3   // DLC (or bytes read) is not the message's length
#define VF_CAN_E_RANGE  4   // a signal is outside its DBC range, or a reserved field is not 0
#define VF_CAN_E_SYS    5   // a system call failed; errno holds the reason (can_sock.h)
#define VF_CAN_E_AGAIN  6   // nothing to read now / transmit queue full (non-blocking socket)
#define VF_CAN_E_IFACE  7   // interface name too long or no such interface
#define VF_CAN_E_SILENT 8   // the peer's heartbeat stopped (can_arm.h)
#define VF_CAN_E_STATE  9   // call not valid in the current state (e.g. a command is in flight)
#define VF_CAN_E_UNAUTH 10  // key configured: a frame without its authenticator (can_secoc.h)
#define VF_CAN_E_MAC    11  // the authenticator's MAC is wrong
#define VF_CAN_E_REPLAY 12  // right MAC, freshness value already accepted: a replayed frame
#define VF_CAN_E_FRESH  13  // right MAC, freshness value outside the acceptance window
#define VF_CAN_E_MAX    13

// ARM_CMD: one command to the arm's firmware (arm_cmd_t without utime and name).
typedef struct {
    uint32_t seq;         // 1 .. VF_CAN_SEQ_MAX, strictly increasing within a session
    uint8_t action;       // VF_CAN_ACTION_MIN .. VF_CAN_ACTION_MAX
    uint16_t timeout_ms;  // VF_CAN_TIMEOUT_MIN_MS .. VF_CAN_TIMEOUT_MAX_MS [ms]
    uint8_t session;      // the executor's session tag, VF_CAN_SESSION_MIN .. VF_CAN_SESSION_MAX
} vf_can_arm_cmd;

// ARM_STATUS: the firmware's report on a command (arm_status_t without utime and reason).
typedef struct {
    uint32_t seq;     // seq of the command reported on, 0 = none yet
    uint8_t state;    // VF_CAN_ARM_IDLE .. VF_CAN_ARM_FAILED
    uint8_t error;    // 0 .. VF_CAN_ERR_MAX
    uint8_t session;  // the tag of the command reported on; VF_CAN_SESSION_NONE: not the session
                      // the arm serves now (an older one), or none
} vf_can_arm_status;

// ARM_CANCEL: stop the command (session, seq) if it runs, never start it (the executor's FAULT).
typedef struct {
    uint32_t seq;     // VF_CAN_SEQ_MIN .. VF_CAN_SEQ_MAX: the command to stop
    uint8_t session;  // its session tag, VF_CAN_SESSION_MIN .. VF_CAN_SESSION_MAX
} vf_can_arm_cancel;

// EXEC_HEARTBEAT and ARM_HEARTBEAT.
typedef struct {
    uint8_t counter;  // +1 per heartbeat, wraps 255 -> 0
    uint8_t state;    // EXEC: mode 0..VF_CAN_MODE_MAX; ARM: state 0..VF_CAN_ARM_STATE_MAX
    uint8_t session;  // ARM only: the session tag the arm serves (VF_CAN_SESSION_NONE: none yet);
                      // not on the bus in EXEC_HEARTBEAT (encoders ignore it, decoders set 0)
} vf_can_heartbeat;

// Encode m into f (ID, DLC, data; unused data bytes zeroed).
// Fails: -VF_CAN_E_ARG (NULL), -VF_CAN_E_RANGE (a field outside its range; f untouched).
int vf_can_encode_arm_cmd(const vf_can_arm_cmd* m, struct can_frame* f);
int vf_can_encode_arm_cancel(const vf_can_arm_cancel* m, struct can_frame* f);
int vf_can_encode_arm_status(const vf_can_arm_status* m, struct can_frame* f);
int vf_can_encode_exec_heartbeat(const vf_can_heartbeat* m, struct can_frame* f);
int vf_can_encode_arm_heartbeat(const vf_can_heartbeat* m, struct can_frame* f);

// Decode f into m; m is written only on success.
// Fails: -VF_CAN_E_ARG (NULL), -VF_CAN_E_ID (not this message's ID, or EFF/RTR/ERR flag),
// -VF_CAN_E_LEN (DLC not exactly this message's), -VF_CAN_E_RANGE (signal out of DBC range,
// reserved field not 0).
int vf_can_decode_arm_cmd(const struct can_frame* f, vf_can_arm_cmd* m);
int vf_can_decode_arm_cancel(const struct can_frame* f, vf_can_arm_cancel* m);
int vf_can_decode_arm_status(const struct can_frame* f, vf_can_arm_status* m);
int vf_can_decode_exec_heartbeat(const struct can_frame* f, vf_can_heartbeat* m);
int vf_can_decode_arm_heartbeat(const struct can_frame* f, vf_can_heartbeat* m);

// A fixed English text for a VF_CAN_* code (negated or not); never NULL.
const char* vf_can_strerror(int code);

#endif  // VF_CAN_PROTO_H
