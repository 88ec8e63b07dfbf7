// vf_lcm.h: the executor's LCM I/O. Prefix vfl_ (LCM layer). Proposition messages in, decisions
// and status out, decoded and encoded in static buffers (no allocation after vfl_open). The
// actuator side over LCM is the vft_lcm backend of transport.h (also in vf_lcm.c).
#ifndef VF_LCM_H
#define VF_LCM_H

#include <stdint.h>

#include "vf_exec.h"
#include "vf_key.h"

#define VFL_URL_DEFAULT "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
#define VFL_CHANNEL_MAX 64  // bytes of a channel name, NUL included

// liblcm's queue of each subscription (its default is 30): messages received by liblcm's thread
// and not yet handled. A message arriving while the queue is full is dropped by liblcm without a
// trace (lcm.c lcm_try_enqueue_message); props lost so show as props_gap (the publisher's seq).
// Both queues full take at most 200 x 288 + 64 x 192 bytes (about 70 KB) of liblcm's 200 KB
// receive ring, which leaves two 64 KB receive slots free: the ring never grows (no allocation
// after start-up). docs/runtime.md "Counters add up".
#define VFL_QUEUE_PROPS 200
#define VFL_QUEUE_ARM   64

// Called for every message on the props channel: p valid when err == 0; else p is NULL and
// err is a negated VFE_R* reason (VFE_RDECODE: size/truncation/type hash). Returns 1 when the
// executor accepted p (acted on or ignored, not rejected), else 0: only accepted props move the
// followed publisher, the replay high-water mark and the seq-gap count.
typedef int (*vflPropsFn)(void* user, const vfeProps* p, int err);

// Authentication and publisher following (docs/runtime.md "Security model"). The transport
// layer, not vf_core/vf_exec (they also build bare-metal and under Frama-C, without libsodium):
// messages it drops never reach the executor's core.
typedef struct vflAuth_ {
    const vfkKey* key;  // NULL: UNAUTHENTICATED (tags all zero, not checked)
    int32_t sender;     // this executor's id in action/status/arm_cmd (>= 1)
    int64_t fresh_us;   // with a key: a message captured longer ago is a replay (<= 0: off)
    int64_t follow_us;  // the followed publisher silent this long: another may take over
    void (*now)(int64_t* real_us, int64_t* mono_us);  // the executor's clocks
} vflAuth;

// What the transport layer dropped (all in exec_status_t.rejected) and saw, per channel.
typedef struct vflCounters_ {
    int64_t rej_auth;      // props, key set: no tag or sender 0
    int64_t rej_mac;       // props, key set: wrong tag
    int64_t rej_replay;    // props, key set: authentic, not newer than the last accepted, or too old
    int64_t rej_sender;    // props from another publisher than the one followed
    int64_t arm_rej_auth;  // arm status, likewise (replay: the same tag again, or too old)
    int64_t arm_rej_mac;
    int64_t arm_rej_replay;
    int64_t arm_rej_sender;
    int64_t arm_dropped_final;  // of those, DONE or FAILED reports (each logged with why)
    int64_t props_gap;          // props lost: seq numbers of the followed publisher that never reached the handler
    int32_t props_sender;       // the props publisher followed (0: none yet)
    int32_t arm_sender;         // the arm status publisher followed (0: none yet)
} vflCounters;

// Set before vfl_open (copied; a->key must stay valid until vfl_close).
void vfl_setAuth(const vflAuth* a);

// The transport layer's counters.
const vflCounters* vfl_counters(void);

// Props, arm status dropped by the transport (the sums of their rej_* counters above).
int64_t vfl_propsDropped(void);
int64_t vfl_armDropped(void);

// Channel names (each [A-Za-z0-9_-], 1..VFL_CHANNEL_MAX-1 bytes; LCM subscribes by regex).
typedef struct vflChannels_ {
    const char* props;       // VF_PROPS (in)
    const char* action;      // VF_ACTION (out)
    const char* status;      // VF_EXEC_STATUS (out)
    const char* arm_cmd;     // VF_ARM_CMD (out, LCM actuator backend)
    const char* arm_status;  // VF_ARM_STATUS (in, LCM actuator backend)
} vflChannels;

// 1 if name is a usable channel name (see vflChannels). Nullable: name (0).
int vfl_channelOk(const char* name);

// Create the LCM instance for url (NULL: VFL_URL_DEFAULT) and subscribe to the props channel.
// Returns 0 or -VFT_EIO (lcm_create / subscribe failed). Start-up only: may allocate.
int vfl_open(const char* url, const vflChannels* ch, vflPropsFn fn, void* user);

// The lcm_t (for the LCM actuator backend to share), or NULL before vfl_open.
void* vfl_lcm(void);

// The LCM fd to poll (readable when vfl_handle has a message), or -1.
int vfl_fd(void);

// Dispatch one ready message without blocking. Returns 1 handled, 0 none, -VFT_EIO on error.
int vfl_handle(void);

// Publish one decision on the action channel. Returns 0 or -VFT_EIO.
int vfl_publishAction(int64_t utime, const vfeOut* out);

// Publish the executor's status on the status channel. Returns 0 or -VFT_EIO.
int vfl_publishStatus(int64_t utime, const vfeExec* e);

// Unsubscribe and destroy the LCM instance.
void vfl_close(void);

#endif  // VF_LCM_H
