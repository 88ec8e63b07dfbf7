// LCM transport of vf-sim: VF_ARM_CMD in, VF_ARM_STATUS, VF_CAM_<NAME> and VF_SIM_TRUTH out
// (docs/design.md section 9). The protocol itself lives in firmware.c.

#ifndef VF_SIM_LCM_IO_H_
#define VF_SIM_LCM_IO_H_

#include "firmware.h"
#include "vfsim.h"

typedef struct vfLcm_ vfLcm;

// Connect to url, subscribe VF_ARM_CMD into fw, and register a status sink on fw.
// Returns NULL and a message in err on failure.
vfLcm* vf_lcmMake(const char* url, vfFirmware* fw, char* err, int err_sz);

// Authenticate VF_ARM_CMD and tag VF_ARM_STATUS with the key in key_path (NULL: none; the
// caller says UNAUTHENTICATED), sending as sender (>= 1). fresh_us > 0: with a key, commands sent
// longer ago are replays. Call before any message is handled. 0, or -1 with a message in err
// (the key file's problem; the key itself is never in it).
int vf_lcmAuth(vfLcm* l, const char* key_path, int32_t sender, int64_t fresh_us, char* err, int err_sz);

// Commands dropped by the authentication: no tag / sender 0, wrong tag, replayed (none is run).
typedef struct vfLcmRejects_ {
    int64_t auth, mac, replay;
} vfLcmRejects;
vfLcmRejects vf_lcmRejects(const vfLcm* l);

// Free the transport. Nullable: l.
void vf_lcmFree(vfLcm* l);

// Handle the messages that arrive within timeout [s] (0: only those waiting). Returns the number
// handled, or VF_ELCM.
int vf_lcmHandle(vfLcm* l, double timeout);

// Publish an RGB8 frame on VF_CAM_<CAMERA> (camera name upper-cased). VF_OK or VF_ELCM.
int vf_lcmImage(vfLcm* l, const char* camera, int64_t utime, int64_t seq, int width, int height, unsigned char* rgb);

// Repeat the firmware's latest status on VF_ARM_STATUS, stamped utime (now): what the arm is
// doing as of now, for an executor that started after the report was first sent (--status-ms).
// It keeps the (session, seq) of the command it answers: a restarted executor's command with the
// same seq is another command (firmware.h).
void vf_lcmStatusRepeat(vfLcm* l, int64_t utime);

// Publish the truth on VF_SIM_TRUTH. VF_OK or VF_ELCM.
int vf_lcmTruth(vfLcm* l, const vfSim* s, const vfTruth* t, int64_t seq);

// Messages published and publish failures so far.
int64_t vf_lcmPublished(const vfLcm* l);
int64_t vf_lcmErrors(const vfLcm* l);

#endif  // VF_SIM_LCM_IO_H_
