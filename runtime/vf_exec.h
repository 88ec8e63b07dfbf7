// vf_exec.h: the executor's state machine over one table (docs/design.md section 5), independent of
// the transport. Prefix vfe_ (executor layer). Sense -> decide -> act as three visible phases:
// vfe_onProps validates a proposition message (sense), steps the table (decide) and returns the
// command to send (act); vfe_onArmStatus and vfe_tick handle the actuator and the clock.
// No allocation, no I/O: the caller (vf_main.c) publishes and logs.
#ifndef VF_EXEC_H
#define VF_EXEC_H

#include <stdint.h>

#include "transport.h"
#include "vf_core.h"
#include "vf_drift.h"

// Modes (exec_status_t RUN, WAIT_ACTION, UNC, STALE, FAULT, BUDGET; vf_wire.h).
// RUN: props fresh, last decision certain. WAIT_ACTION: a command was sent; waiting for its DONE
// (or, with wait_arm, for the arm to be free). UNC: last decision was UNC (a relevant prop
// uncertain). STALE: no props captured within stale_ms (or none yet), or none accepted within
// stale_ms of the executor's monotonic clock (every message rejected: a wall clock stepped back,
// props stamped in the future with max_skew 0). FAULT: action timeout, FAILED, or a command that
// could not be sent: no further actions until restart. BUDGET: a decision on certain evaluations
// would have taken N_crit beyond the table's budget (on_budget halt): it was not taken, no further
// actions until restart. DRIFT: the drift monitor (vf_drift.h) fired with on_drift halt: the message
// that made it fire was not acted on, no further actions until restart. Priority: FAULT, BUDGET,
// DRIFT, WAIT_ACTION, STALE, UNC/RUN.
#define VFE_RUN         VF_EXEC_STATUS_T_RUN
#define VFE_WAIT_ACTION VF_EXEC_STATUS_T_WAIT_ACTION
#define VFE_UNC         VF_EXEC_STATUS_T_UNC
#define VFE_STALE       VF_EXEC_STATUS_T_STALE
#define VFE_FAULT       VF_EXEC_STATUS_T_FAULT
#define VFE_BUDGET      VF_EXEC_STATUS_T_BUDGET
#define VFE_DRIFT       VF_EXEC_STATUS_T_DRIFT

// Results of vfe_onProps (>= 0) and rejection reasons (negated; each has its counter).
#define VFE_DECIDED 0  // a decision was made (out->decision valid)
#define VFE_IGNORED 1  // valid, but not acted on: an action is running, FAULT, or BUDGET
#define VFE_HALTED  2  // valid, its decision would exceed the budget: not taken, now BUDGET (ignored++)
#define VFE_DRIFTED 3  // valid, the drift monitor fired on it (on_drift halt): not acted on, now DRIFT (ignored++)
#define VFE_RSCHEMA 1  // schema hash or nprops differ from the table   (rej_schema)
#define VFE_RDECODE 2  // undecodable: size, truncation, LCM type hash   (rej_decode)
#define VFE_RVALUE  3  // value not F/T/U, score NaN or outside [0,1], bad utime/seq (rej_value)
#define VFE_RSEQ    4  // seq not newer than the last accepted one     (rej_seq)
#define VFE_ROLD    5  // captured before the last action's DONE       (rej_old)
#define VFE_RCALIB  6  // calibration digest not the expected one       (rej_calib)

// Rejection reasons of vfe_onArmStatus (negated; all counted in rej_arm).
#define VFE_ABAD     1  // malformed, state not IDLE..FAILED, or seq of no command sent
#define VFE_ANOSEQ   2  // DONE or FAILED with seq 0 (a report on no command)
#define VFE_ATIME    3  // utime <= 0, before its command was sent, or beyond max_skew ahead
#define VFE_ASESSION 4  // on a command (seq > 0) of another session than this executor's

#define VFE_FAULT_MAX 64  // bytes of the fault reason (= exec_status_t.fault)

// Times of one event: wall clock for capture times, monotonic clock for deadlines.
typedef struct vfeTime_ {
    int64_t real_us;  // CLOCK_REALTIME [us, UNIX epoch] (compared with utime fields)
    int64_t mono_us;  // CLOCK_MONOTONIC [us] (deadlines, periods)
} vfeTime;

// Start-up configuration.
typedef struct vfeConfig_ {
    int64_t stale_us;           // props older than this count as U (> 0)
    int64_t max_skew_us;        // props / arm reports stamped further than this in the future: rejected; 0 off
    int32_t action_timeout_ms;  // > 0: overrides every action's table timeout; 0: the table's
    double p_min;               // per-evaluation rate of the running bound; < 0: the table's p_eval
    int allow_unverified;       // 1: accept a table marked unverified (reported in status)
    int calib_override;         // 1: expect calib_digest instead of the table's (what-if replays)
    uint64_t calib_digest;      // with calib_override: the props' calibration digest to accept
    int64_t session;            // sent in every command (vftCmd.session): this process's start [us]; 0 none
    int wait_arm;               // 1: no command until a report stamped after start says the arm is
                                // not BUSY (a previous session's command may still run; docs/run.md)
} vfeConfig;

// A decoded proposition message (props_t without the transport).
typedef struct vfeProps_ {
    int64_t utime;               // capture time [us, UNIX epoch]
    int64_t seq;                 // publisher sequence number, from 1
    int64_t schema;              // schema hash as the int64 on the wire
    int64_t calib;               // calibration digest as the int64 on the wire
    int32_t nprops;              // valid entries (= table nprops)
    int8_t value[VF_MAX_PROPS];  // VF_F, VF_T, VF_U
    float score[VF_MAX_PROPS];   // confidence in [0, 1]
} vfeProps;

// Counters (all monotonic from start).
typedef struct vfeCounters_ {
    int64_t received;                                             // props messages arrived (valid or not)
    int64_t rej_schema, rej_decode, rej_value, rej_seq, rej_old;  // props dropped, per reason
    int64_t rej_calib;     // props dropped: calibration digest not the expected one
    int64_t rej_arm;       // arm status reports dropped (undecodable, bad state, unknown seq, bad time, session)
    int64_t arm_received;  // arm status reports arrived (valid or not)
    int64_t arm_accepted;  // arm status reports not rejected (arm_received = arm_accepted + rej_arm)
    int64_t ignored;       // valid props not acted on (action running, FAULT, BUDGET, its command not sent)
    int64_t decisions;     // steps taken (one action_t each)
    int64_t unc_steps;     // decisions that were UNC
    int64_t blocked;       // decisions where no guard was true
    int64_t stale;         // stale props messages, plus entries into STALE mode
    int64_t actions;       // non-noop actions commanded
    int64_t n_certain;     // N: certain prop evaluations acted on (|R(q)| per TAKE or BLOCKED)
    int64_t n_crit;        // N_crit: those of critical props (|critical(q)| per TAKE or BLOCKED) <= n_certain
    int64_t restarts;      // publisher restarts accepted (seq went back after STALE)
} vfeCounters;

// What one event produced, for the caller to publish and log.
typedef struct vfeOut_ {
    int decided;          // 1: decision and props_seq valid (publish action_t)
    vfDecision decision;  // the step
    int64_t dec_seq;      // decision counter (action_t.seq), from 1
    int64_t props_seq;    // seq of the props decided on
    int stale;            // 1: the props were older than stale_ms (decided as all U)
    int command;          // 1: cmd valid (send it)
    vftCmd cmd;           // the command
    int mode_changed;     // 1: the mode changed (publish status now)
    int8_t mode_before;   // mode before the event
} vfeOut;

// The executor's whole state (static storage in the caller).
typedef struct vfeExec_ {
    const vfTable* table;      // the checked table
    vfeConfig cfg;             // configuration (p_min resolved)
    uint64_t calib;            // calibration digest props must carry (the table's, or the override)
    int32_t state;             // current controller state
    int8_t mode;               // VFE_* mode
    int have_seq;              // 1 once a props seq was accepted
    int64_t last_seq;          // last accepted props seq
    int64_t last_utime;        // capture time of the last accepted props (0: none)
    int64_t last_mono_us;      // when the last props were accepted [us, monotonic] (STALE after stale_us)
    int64_t start_mono_us;     // start time (STALE until the first fresh props)
    int64_t start_real_us;     // start time, wall clock (arm reports from before it say nothing of now)
    int8_t arm_wait;           // with cfg.wait_arm: 1 until the arm is seen free (WAIT_ACTION meanwhile)
    int64_t done_utime;        // props must be captured after this: max(DONE utime, its command's send time)
    int64_t dec_seq;           // decisions so far
    int64_t cmd_seq;           // last command seq (0: none)
    int32_t cmd_action;        // action index of the running command
    int64_t cmd_utime;         // wall time the last command was sent
    int8_t cmd_rejected;       // a DONE/FAILED for the running command was rejected (VFE_A* reason), 0 none
    int64_t deadline_mono_us;  // FAULT if no DONE by then
    struct {                   // the decision that made the last command, before it (vfe_sendFailed)
        int valid;             // 1 from a command until the next event
        int32_t state;
        int64_t dec_seq, n_certain, n_crit, cmd_utime;
        double bound;
        int8_t last_kind, beyond;
    } undo;
    int8_t last_kind;           // kind of the last decision (-1: none)
    double bound;               // p_min^N_crit
    int8_t beyond;              // 1 once n_crit > the table's budget (on_budget warn): beyond_guarantee
    vfeCounters n;              // counters
    char fault[VFE_FAULT_MAX];  // reason for FAULT, NUL-terminated
    int8_t halted;              // 1: BUDGET (on_budget halt), until restart
    int32_t halt_state;         // with halted: the state whose decision was not taken
    int64_t halt_n_crit;        // with halted: the N_crit that decision would have made (> budget)
    vfdMonitor drift;           // the drift monitor (vf_drift.h)
    int32_t effect_action;      // action whose DONE awaits its fresh look (effect check; 0 none)
    int8_t drifted;             // 1: DRIFT (the monitor fired, on_drift halt), until restart
    int64_t drift_decisions;    // decisions made before the monitor fired (with drift.fired)
} vfeExec;

// Check the table and initialise e. Refuses an unverified table unless cfg->allow_unverified.
// Returns 0 or a negated VF_E* code (table) / -VF_ELIMIT (config), message in err[errsz].
// Nullable: err.
int vfe_init(vfeExec* e, const vfTable* t, const vfeConfig* cfg, vfeTime now, char* err, int errsz);

// A props message arrived: validate, step, maybe command. Returns VFE_DECIDED, VFE_IGNORED, or a
// negated VFE_R* reason (counted). out is always filled. O(edges + cubes of the state).
// The budget (docs/runtime.md "Budget"): a decision that is not UNC adds |critical(q)| to n_crit;
// one that would take n_crit beyond the table's budget is, with on_budget halt, not taken
// (VFE_HALTED: no decision, no command, the state and every counter but ignored as before; mode
// BUDGET from then on, e->halt_state and e->halt_n_crit say which), with on_budget warn taken with e->beyond set.
// The drift monitor (docs/runtime.md "Drift monitor") observes every message about to be decided on
// that is not stale, and the first one after a DONE is the action's effect check; when it fires
// with on_drift halt that message is not acted on (VFE_DRIFTED, ignored; mode DRIFT from then on),
// with on_drift warn the decision is made and e->drift.fired flags every status.
int vfe_onProps(vfeExec* e, const vfeProps* p, vfeTime now, vfeOut* out);

// A props message arrived that the transport could not decode: count it (reason VFE_RDECODE or
// VFE_RSCHEMA when the LCM type hash differs).
void vfe_onPropsError(vfeExec* e, int reason);

// An arm status report arrived (st NULL and err < 0 when malformed). Returns 1 when it
// finished the running command (DONE), 0 when accepted otherwise, or a negated VFE_A* reason
// when rejected (counted in rej_arm, never acted on): malformed or seq of no command sent; DONE
// or FAILED with seq 0; utime <= 0, before the send time of the command it reports on, or more
// than max_skew_us ahead of now.real_us (when max_skew_us > 0); a report on a command (seq > 0)
// whose session is not cfg.session (a predecessor's, repeated: never DONE of this one's command).
int vfe_onArmStatus(vfeExec* e, const vftStatus* st, int err, vfeTime now, vfeOut* out);

// FAULT now, for a reason found outside the core (e.g. the transport could not send the command).
void vfe_fault(vfeExec* e, vfeTime now, const char* why, vfeOut* out);

// The command out->cmd of the last vfe_onProps could not be sent: undo that decision (state,
// decision and command counters, N and the bound as before it; the props count as ignored),
// clear out->decided and out->command (no action_t: nothing was done) and FAULT with why.
// Returns 0, or -1 when out holds no command of the last event (then it only FAULTs).
int vfe_sendFailed(vfeExec* e, vfeTime now, const char* why, vfeOut* out);

// Time passed: action deadline -> FAULT, props too old -> STALE. out->mode_changed says.
void vfe_tick(vfeExec* e, vfeTime now, vfeOut* out);

// Why nothing acts any more, for status and log (truncated to n bytes, NUL-terminated): the FAULT
// reason, in BUDGET "budget B: q would make N_crit K", once the drift monitor fired (DRIFT, or
// on_drift warn) its reason (vfd_why), else "".
void vfe_why(const vfeExec* e, char* buf, int n);

// Total rejected messages (sum of the rej_* counters).
int64_t vfe_rejected(const vfeExec* e);

// Name of a mode ("RUN", ...), of a decision kind ("TAKE", ...), of a rejection reason.
const char* vfe_modeName(int mode);
const char* vfe_kindName(int kind);
const char* vfe_reasonName(int reason);
const char* vfe_armReasonName(int reason);

#endif  // VF_EXEC_H
