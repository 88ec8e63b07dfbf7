// vf-sim bench mode: frames/s and physics steps/s of the start state, one JSON line (modes.h).

#include <stdio.h>

#include "modes.h"

int vf_benchMode(vfSim* s, const vfArgs* a) {
    vfFrames fr;
    if (vf_framesMake(&fr, s, 0) < 0) {
        return 1;
    }
    double fps = 0;
    if (fr.ncam > 0) {
        vfObject obj[VF_MAXOBJ];
        if (vf_framesShoot(&fr, s, 0, obj) < 0) {  // warm-up: shaders, textures
            vf_framesFree(&fr);
            return 1;
        }
        double t0 = vf_monoS();
        for (int i = 0; i < a->n && !vf_stop; i++) {
            if (vf_framesShoot(&fr, s, i % fr.ncam, obj) < 0) {
                vf_framesFree(&fr);
                return 1;
            }
        }
        double dt = vf_monoS() - t0;
        fps = dt > 0 ? a->n / dt : 0;
    }
    int ncam = fr.ncam;
    vf_framesFree(&fr);
    double steps = 0;
    if (s->opt.duration > 0) {
        double t0 = vf_monoS(), sim0 = s->d->time;
        while (!vf_stop && s->d->time - sim0 < s->opt.duration) {
            if (vf_simTick(s) < 0) {
                return 1;
            }
        }
        double dt = vf_monoS() - t0;
        steps = dt > 0 ? (s->d->time - sim0) / s->m->opt.timestep / dt : 0;
    }
    printf("{\"type\": \"bench\", \"frames\": %d, \"fps\": %.1f, \"steps_per_s\": %.0f, "
           "\"width\": %d, \"height\": %d, \"shadows\": %s, \"cameras\": %d}\n",
           ncam > 0 ? a->n : 0, fps, steps, s->opt.width, s->opt.height, s->opt.shadows ? "true" : "false", ncam);
    return 0;
}
