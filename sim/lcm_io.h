// LCM transport of vf-sim: VF_ARM_CMD in, VF_ARM_STATUS, VF_CAM_<NAME> and VF_SIM_TRUTH out
// (DESIGN.md section 9). The protocol itself lives in firmware.c.

#ifndef VF_SIM_LCM_IO_H_
#define VF_SIM_LCM_IO_H_

#include "firmware.h"
#include "vfsim.h"

typedef struct vfLcm_ vfLcm;

// Connect to url, subscribe VF_ARM_CMD into fw, and register a status sink on fw.
// Returns NULL and a message in err on failure.
vfLcm* vf_lcmMake(const char* url, vfFirmware* fw, char* err, int err_sz);

// Free the transport. Nullable: l.
void vf_lcmFree(vfLcm* l);

// Handle the messages that arrive within timeout [s] (0: only those waiting). Returns the number
// handled, or VF_ELCM.
int vf_lcmHandle(vfLcm* l, double timeout);

// Publish an RGB8 frame on VF_CAM_<CAMERA> (camera name upper-cased). VF_OK or VF_ELCM.
int vf_lcmImage(vfLcm* l, const char* camera, int64_t utime, int64_t seq, int width, int height,
                unsigned char* rgb);

// Publish the truth on VF_SIM_TRUTH. VF_OK or VF_ELCM.
int vf_lcmTruth(vfLcm* l, const vfSim* s, const vfTruth* t, int64_t seq);

// Messages published and publish failures so far.
int64_t vf_lcmPublished(const vfLcm* l);
int64_t vf_lcmErrors(const vfLcm* l);

#endif  // VF_SIM_LCM_IO_H_
