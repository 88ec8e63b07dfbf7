// The arm's firmware: the command protocol (docs/design.md section 9), independent of the transport.
// A transport (LCM: lcm_io.c; SocketCAN later; the script mode) decodes a command into vfFwCmd,
// hands it to vf_fwCommand, and registers a sink that encodes and sends every vfFwStatus.
//
// Protocol:
//   - session (when non-zero): a session newer than the current one starts afresh (the
//     accepted seq resets to 0: a restarted executor counts from 1 again); an older one is
//     refused, FAILED E_BAD_SEQ "session ... older than ..." (counted in refused_session).
//     Session 0 is no session: the transport's own rules (CAN: its freshness) and the seq
//     order below, exactly as before sessions existed.
//   - seq must be greater than the last accepted seq, else FAILED E_BAD_SEQ
//   - a command while another runs: FAILED E_BUSY (the running one goes on)
//   - name unknown to the scene, or action id not the scene's id for that name: FAILED
//     E_UNKNOWN_ACTION
//   - refused commands are never executed and do not advance the accepted seq
//   - every status names the (session, seq) of the command it answers: a refusal the refused
//     command's, BUSY/DONE/FAILED the accepted one's (a repeat of the last status keeps them, so
//     a restarted executor never reads a predecessor's DONE as its own: docs/design.md section 9)
//   - a repeated command (the same session, seq, action, name and timeout as the last one handed
//     to vf_fwCommand: the network duplicated it, or the executor repeated a command it got no
//     status for) is never run twice and never refused (a refusal under that seq would read as the
//     command itself failing): a transport asks vf_fwRepeat before vf_fwCommand and answers a copy
//     with the latest status it sent for that seq. The one rule of every network transport (LCM:
//     lcm_io.c, CAN: can_endpoint.c); the script mode hands its steps to vf_fwCommand as written.
//   - an accepted command: BUSY, then DONE or FAILED (E_PRECONDITION, E_MOTION) for its seq;
//     no DONE within timeout_ms of sim time (when > 0): FAILED E_MOTION "timeout"

#ifndef VF_SIM_FIRMWARE_H_
#define VF_SIM_FIRMWARE_H_

#include <stdint.h>

#include "vfsim.h"

#define VF_FW_IDLE    VF_ARM_STATUS_T_IDLE  // arm_status_t's states (vf_wire.h)
#define VF_FW_BUSY    VF_ARM_STATUS_T_BUSY
#define VF_FW_DONE    VF_ARM_STATUS_T_DONE
#define VF_FW_FAILED  VF_ARM_STATUS_T_FAILED
#define VF_FW_MAXSINK 4  // transports that receive status at once

typedef struct {
    int64_t seq;            // command sequence number
    int32_t action;         // action id
    char name[VF_NAMELEN];  // action name
    int32_t timeout_ms;     // [ms of sim time], 0 = none
    int64_t session;        // sender's session (executor start time [us]), 0 = none
} vfFwCmd;

typedef struct {
    int64_t utime;            // sim time mapped to wall time [us]
    double time;              // sim time [s]
    int64_t seq;              // seq of the command it answers
    int8_t state;             // VF_FW_*
    int32_t error;            // arm_status_t E_* (0 none)
    char reason[VF_NAMELEN];  // for FAILED, NUL-terminated
    int64_t session;          // session of the command it answers (vfFwCmd.session; 0: none)
} vfFwStatus;

typedef void (*vfFwSink)(const vfFwStatus* st, void* arg);

typedef struct {
    vfSim* sim;               // the simulated robot
    int64_t last_seq;         // highest accepted seq (0 none) in the current session
    int64_t session;          // current session (0 none yet)
    int64_t sessions;         // sessions started (a newer session seen)
    int64_t refused_session;  // commands refused for an older session
    int busy;                 // a command runs
    int64_t cur_seq;          // its seq
    int64_t cur_session;      // and the session it came in
    int cur_action;           // its index in the scene's actions
    double t_start;           // its start [s of sim time]
    int32_t timeout_ms;       // its timeout
    int nsink;                // status sinks
    vfFwSink sink[VF_FW_MAXSINK];
    void* sink_arg[VF_FW_MAXSINK];
    vfFwStatus last;                          // last status sent
    int64_t accepted, refused, done, failed;  // counters
    int64_t cancelled;                        // running commands stopped by vf_fwCancel
    vfFwCmd last_cmd;                         // the last command handed to vf_fwCommand
    int have_cmd;                             // last_cmd is valid
    int64_t repeats;                          // copies of last_cmd seen (vf_fwRepeat), never run
} vfFirmware;

// Initialise the firmware of sim.
void vf_fwInit(vfFirmware* fw, vfSim* sim);

// Register a status sink; 0, or -1 when VF_FW_MAXSINK are registered.
int vf_fwAddSink(vfFirmware* fw, vfFwSink sink, void* arg);

// 1 when cmd is a copy of the last command handed to vf_fwCommand (counted in fw->repeats, and
// logged: the first 10, then every 1000th), else 0. Its answer is the transport's: the latest
// status sent for that (session, seq).
int vf_fwRepeat(vfFirmware* fw, const vfFwCmd* cmd);

// Handle one command (from any transport), answering through the sinks; it becomes the last
// command vf_fwRepeat compares with.
void vf_fwCommand(vfFirmware* fw, const vfFwCmd* cmd);

// Stop the running command if its seq is seq (a transport's cancel: CAN's ARM_CANCEL after the
// executor's FAULT): the motion is aborted and FAILED E_MOTION "cancelled" reported for it.
// Returns 1 when it stopped one, 0 when none with that seq runs (nothing changes).
int vf_fwCancel(vfFirmware* fw, int64_t seq);

// Advance the running action after each sim tick; reports DONE or FAILED when it ends.
void vf_fwTick(vfFirmware* fw);

// Name of a status state ("IDLE", "BUSY", "DONE", "FAILED").
const char* vf_fwStateName(int state);

#endif  // VF_SIM_FIRMWARE_H_
