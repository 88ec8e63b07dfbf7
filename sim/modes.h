// vf-sim's modes (one file each, main.c dispatches) and the camera frames they share (frames.c).
// A mode returns the process exit status: 0 ok, 1 runtime failure, 2 bad usage.
#ifndef VF_SIM_MODES_H
#define VF_SIM_MODES_H

#include <signal.h>

#include "args.h"
#include "vfsim.h"

// Set by SIGINT/SIGTERM (main.c): the modes end their loops cleanly.
extern volatile sig_atomic_t vf_stop;

//---------------------------------- frames --------------------------------------------------------

typedef struct {
    int ncam;                       // cameras
    int cam[VF_MAXCAM];             // their ids
    char name[VF_MAXCAM][32];       // their names
    vfRender* render;               // renderer, NULL without cameras
    unsigned char* rgb;             // frame buffer (VF_MAXW x VF_MAXH x 3)
    int* seg;                       // segmentation buffer (VF_MAXW x VF_MAXH)
    vfRng vrng;                     // variation stream
    vfRng lrng;                     // difficulty level stream (jitter, image effects)
    double shot_pos[VF_MAXCAM][3];  // camera pose of each camera's last frame (jitter included)
    double shot_mat[VF_MAXCAM][9];
} vfFrames;

// Resolve s->opt.cameras into fr, make the renderer and buffers (seg too with need_seg), seed the
// variation (seed, 2) and level (seed, 4) streams. VF_OK, or VF_EARG / VF_EGL (message printed).
int vf_framesMake(vfFrames* fr, vfSim* s, int need_seg);
// Free the renderer and buffers; fr is zeroed.
void vf_framesFree(vfFrames* fr);
// Render camera k with labels into fr->rgb and obj; the number of objects, or VF_EGL.
int vf_framesShoot(vfFrames* fr, vfSim* s, int k, vfObject* obj);
// The level's distractors (scene hook), from their own stream: (seed, 3) once per run, or
// (seed, 0x300000000 + state) per dataset state; the set-up and disturbance streams never change.
void vf_placeDistractors(vfSim* s, int64_t state);
// mkdir -p: make dir and its missing parents; 0, or -1 with errno set.
int vf_makeDirs(const char* dir);

//---------------------------------- modes ---------------------------------------------------------

int vf_runMode(vfSim* s, const vfArgs* a);         // run (mode_run.c)
int vf_scriptMode(vfSim* s, const vfArgs* a);      // script (mode_script.c)
int vf_datasetMode(vfSim* s, const vfArgs* a);     // dataset (mode_dataset.c)
int vf_benchMode(vfSim* s, const vfArgs* a);       // bench (mode_bench.c)
int vf_infoMode(const vfSim* s, const vfArgs* a);  // info (mode_info.c)
int vf_statesMode(vfSim* s, const vfArgs* a);      // states (scene_decl.c): a declarative scene's random states

#endif
