// vf-sim's command line: the mode and its options (usage: vf-sim --help; docs/sim.md).
#ifndef VF_SIM_ARGS_H
#define VF_SIM_ARGS_H

#include <stddef.h>

#include "vfsim.h"

typedef struct {
    vfOptions opt;            // common options
    char mode[16];            // run | script | dataset | info | bench
    char cmds[4096];          // script: steps
    double truth_every;       // script: [s], 0 = only after steps
    char frames[VF_PATHLEN];  // script: frame folder, "" none
    int n;                    // dataset: frames
    char out[VF_PATHLEN];     // dataset: folder
    char can[32];             // run: SocketCAN interface for the firmware, "" = LCM only
    char key[VF_PATHLEN];     // run: --key file, "" = UNAUTHENTICATED
    int sender_id;            // run: --sender-id
    int rest;                 // dataset: 1 = states at rest after an action (--poses rest)
    int variation_given;      // --variation was on the command line
    double status_ms;         // run: repeat the latest arm status every [ms], 0 = never
} vfArgs;

// Parse argv into a; 0, 1 (help printed), or -1 (message printed).
int vf_parseArgs(int argc, char** argv, vfArgs* a);
// v as a number in [lo, hi] into out; 0, or -1 (not a number, trailing text, out of range).
int vf_parseNum(const char* v, double lo, double hi, double* out);
// v into dst[n]; 0, or -1 if it does not fit.
int vf_copyStr(char* dst, size_t n, const char* v);

#endif
