// JSON writer of vf-sim: the truth line of script mode and the pieces of dataset mode's labels
// (docs/sim.md has the formats). Writes to a FILE; no allocation.
#ifndef VF_SIM_JSON_H
#define VF_SIM_JSON_H

#include <stdio.h>

#include "vfsim.h"

// str as a JSON string literal (quotes, backslashes and control characters escaped).
void vf_jsonStr(FILE* f, const char* str);
// "props": {name: bool, ...}, "value": [0/1, ...] of t, in the scene's props order.
void vf_jsonProps(FILE* f, const vfScene* sc, const vfTruth* t);
// "objects": [...] of obj[0..n); boxes: also the projected box, visibility, pixels, occlusion, glare.
void vf_jsonObjects(FILE* f, const vfObject* obj, int n, int boxes);
// The pose of the camera a frame was shot with (pos, R: with --level, its jittered pose).
void vf_jsonCamera(FILE* f, const vfSim* s, int cam, const double* p, const double* R, int w, int h);
// The scene's counters of t as `"name": value, ` each (nothing when the scene has none).
void vf_jsonCounters(FILE* f, const vfScene* sc, const vfTruth* t);
// One {"type": "truth", ...} line of the simulation's current truth on stdout; clears s->dirty.
void vf_printTruth(vfSim* s);

#endif
