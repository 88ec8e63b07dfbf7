// vf_lcm.h: the executor's LCM I/O. Prefix vfl_ (LCM layer). Proposition messages in, decisions
// and status out, decoded and encoded in static buffers (no allocation after vfl_open). The
// actuator side over LCM is the vft_lcm backend of transport.h (also in vf_lcm.c).
#ifndef VF_LCM_H
#define VF_LCM_H

#include <stdint.h>

#include "vf_exec.h"

#define VFL_URL_DEFAULT "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
#define VFL_CHANNEL_MAX 64          // bytes of a channel name, NUL included

// Called for every message on the props channel: p valid when err == 0; else p is NULL and
// err is a negated VFE_R* reason (VFE_RDECODE: size/truncation/type hash).
typedef void (*vflPropsFn)(void* user, const vfeProps* p, int err);

// Channel names (each [A-Za-z0-9_-], 1..VFL_CHANNEL_MAX-1 bytes; LCM subscribes by regex).
typedef struct vflChannels_ {
    const char* props;              // VF_PROPS (in)
    const char* action;             // VF_ACTION (out)
    const char* status;             // VF_EXEC_STATUS (out)
    const char* arm_cmd;            // VF_ARM_CMD (out, LCM actuator backend)
    const char* arm_status;         // VF_ARM_STATUS (in, LCM actuator backend)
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
