// transport.h: the executor's actuator side (send a command, receive its status), behind one
// small interface so that backends plug in beside each other. Prefix vft_ (transport layer).
//
// Backends: "lcm" (runtime/vf_lcm.c, VF_ARM_CMD / VF_ARM_STATUS over LCM) and "can" (SocketCAN,
// runtime/can_*.c, written by the CAN engineer against this header). The executor chooses one by
// name at start (vf_main.c: --transport NAME, --can IFACE); see vft_find() below.
//
// Contract (every backend):
// - open() is the only call that may allocate; send/handle/heartbeat never allocate.
// - handle() never blocks: it processes what is ready on fd() and returns.
// - Every status report, valid or not, reaches the executor through on_status: valid ones with
//   err == 0, malformed ones with st == NULL and err < 0 (a VFT_E* code), so that the executor
//   counts them. The executor decides what a valid report means (seq, state); backends do not.
// - A backend that watches the actuator's heartbeat (can) reports its silence once through
//   on_status with st == NULL and err == -VFT_ESILENT; the executor declares FAULT.
// - FAULT is for good: the executor calls cancel() once when it enters FAULT; from then on the
//   backend resends nothing and the actuator is told to stop the open command where the wire
//   has a way to say so (CAN: ARM_CANCEL).
// - Non-negative return = success; negative = one of the VFT_E* codes below. On VFT_EIO, errno
//   is the syscall's.
#ifndef VF_TRANSPORT_H
#define VF_TRANSPORT_H

#include <stdint.h>

#include "vf_wire.h"  // the wire's constants, from lcmtypes/*.lcm (gen/lcmtypes/c, made by make lcmgen)

#define VFT_NAME_MAX   32  // bytes of an action name, NUL included
#define VFT_REASON_MAX 64  // bytes of a failure reason, NUL included (= arm_status_t.reason)

// Arm states (arm_status_t.IDLE ... FAILED).
#define VFT_IDLE   VF_ARM_STATUS_T_IDLE
#define VFT_BUSY   VF_ARM_STATUS_T_BUSY
#define VFT_DONE   VF_ARM_STATUS_T_DONE
#define VFT_FAILED VF_ARM_STATUS_T_FAILED

// Error codes (negated on return).
#define VFT_EARG    1  // bad argument (unknown backend, interface or URL, NULL where not allowed)
#define VFT_EIO     2  // a syscall or library call failed (errno kept where there is one)
#define VFT_ESIZE   3  // frame or message of the wrong size (truncated, padded)
#define VFT_EDECODE 4  // frame or message does not decode (LCM type hash, CAN id, checksum)
#define VFT_ERANGE  5  // a field is out of range (state not IDLE..FAILED, seq < 0, id > 255)
#define VFT_ESILENT 6  // the actuator went silent (its heartbeat stopped): the executor FAULTs

// One command to the actuator (executor -> arm). Mirrors vf_arm_cmd_t.
typedef struct vftCmd_ {
    int64_t utime;            // time the command is sent [us, UNIX epoch]
    int64_t seq;              // command sequence number, strictly increasing from 1
    int32_t action;           // action id from the task package (1..255, never 0 = noop)
    int32_t timeout_ms;       // the executor declares FAULT without DONE within this [ms]
    char name[VFT_NAME_MAX];  // action name, NUL-terminated
    int64_t session;          // the executor's session (its start time [us]); 0 none. LCM
                              // sends it (arm_cmd_t.session); CAN an 8-bit tag for it (docs/can.md)
} vftCmd;

// One status report of the actuator (arm -> executor). Mirrors vf_arm_status_t.
typedef struct vftStatus_ {
    int64_t utime;                // time of the report [us, UNIX epoch]
    int64_t seq;                  // seq of the command it refers to (0: none yet)
    int8_t state;                 // VFT_IDLE, VFT_BUSY, VFT_DONE or VFT_FAILED
    int32_t error;                // 0, or an arm_status_t E_* code
    char reason[VFT_REASON_MAX];  // reason for FAILED, NUL-terminated
    int64_t session;              // session of the command the report answers (vftCmd.session; 0: none):
                                  // the executor takes it as its command's only for (its session, its seq)
} vftStatus;

// What the executor tells the actuator side with each heartbeat (>= 5 Hz).
typedef struct vftHeartbeat_ {
    int64_t utime;    // now [us, UNIX epoch]
    int32_t state;    // controller state (index into the table)
    int8_t mode;      // exec_status_t mode: RUN, WAIT_ACTION, UNC, STALE, FAULT
    int64_t cmd_seq;  // seq of the last command sent (0: none)
} vftHeartbeat;

// Called by handle() for every status report the backend read.
// st is NULL when err < 0 (malformed report, err a VFT_E* code); err is 0 otherwise.
// Returns 1 when the executor accepted the report, 0 when it rejected it: a backend that follows
// a sender or keeps a replay mark moves them only on an accepted report (judge first, then admit).
typedef int (*vftStatusFn)(void* user, const vftStatus* st, int err);

// How to open a backend.
typedef struct vftOptions_ {
    const char* arg;             // backend argument: LCM URL, CAN interface; NULL: default
    const char* cmd_channel;     // LCM channel for commands (default "VF_ARM_CMD")
    const char* status_channel;  // LCM channel for status (default "VF_ARM_STATUS")
    void* lcm;                   // the executor's lcm_t to share (LCM backend); NULL: own one
    vftStatusFn on_status;       // required
    void* user;                  // passed to on_status
    int verbose;                 // 0 errors only, 1 normal, 2 every frame
    const struct vfkKey_* key;   // the deployment key its caller loaded (vf_key.h), NULL: unauthenticated (CAN)
} vftOptions;

struct vftBackend_;

// An open backend. The backend keeps its state in static storage (one link per process).
typedef struct vftLink_ {
    const struct vftBackend_* backend;  // which backend opened it
    void* impl;                         // the backend's static state
} vftLink;

// A backend: a name and its operations.
typedef struct vftBackend_ {
    const char* name;      // chosen by this name: "lcm", "can"
    const char* arg_help;  // one line for --help: what its argument is

    // Open the backend into link. May allocate (start-up). Returns 0 or -VFT_EARG/-VFT_EIO.
    int (*open)(vftLink* link, const vftOptions* opt);

    // Send one command. Returns 0, or -VFT_EARG (bad cmd), -VFT_EIO (send failed).
    int (*send)(vftLink* link, const vftCmd* cmd);

    // The pollable fd that becomes readable when handle() has work; -1 when the backend has
    // none of its own (the LCM backend sharing the executor's lcm_t: its input arrives there).
    int (*fd)(const vftLink* link);

    // Process ready input without blocking; calls on_status for each report.
    // Returns the number of reports (>= 0) or -VFT_EIO.
    int (*handle)(vftLink* link);

    // Heartbeat hook, called by the executor at its status rate (>= 5 Hz).
    // Returns 0 or -VFT_EIO. Backends without a heartbeat return 0.
    int (*heartbeat)(vftLink* link, const vftHeartbeat* hb);

    // FAULT: forget the open command (never resend it) and tell the actuator to stop it.
    // Returns 0 or -VFT_EIO. NULL: the backend resends nothing and its wire has no cancel (lcm:
    // a command is published once; the arm ends it by its own timeout_ms).
    int (*cancel)(vftLink* link);

    // Close; link is unusable afterwards. Nullable: link (no-op).
    void (*close)(vftLink* link);
} vftBackend;

// The LCM backend (runtime/vf_lcm.c).
extern const vftBackend vft_lcm;

// The SocketCAN backend (runtime/can_*.c). Weak: NULL when the executor is built without it.
extern const vftBackend vft_can __attribute__((weak));

// The backend of this name, or NULL when unknown or not built in. Nullable: name (NULL = "lcm").
const vftBackend* vft_find(const char* name);

// Copy src into dst[size] with NUL termination, truncating; returns strlen of the result.
int vft_copyString(char* dst, int size, const char* src);

#endif  // VF_TRANSPORT_H
