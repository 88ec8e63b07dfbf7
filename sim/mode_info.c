// vf-sim info mode: the scene's props, schema hash, actions, truth counters and cameras as one JSON
// line (modes.h).

#include <stdio.h>

#include "modes.h"

int vf_infoMode(const vfSim* s, const vfArgs* a) {
    (void)a;
    const vfScene* sc = s->scene;
    uint64_t h = vf_schemaHash(sc);
    printf("{\"scene\": \"%s\", \"model\": \"%s\", \"mujoco\": \"%s\", \"props\": [", sc->name, sc->model,
           mj_versionString());
    for (int i = 0; i < sc->nprops; i++) {
        printf("%s\"%s\"", i ? ", " : "", sc->props[i]);
    }
    printf("], \"schema\": \"0x%016llx\", \"schema_signed\": %lld, \"actions\": [", (unsigned long long)h,
           (long long)(int64_t)h);
    for (int i = 0; i < sc->naction; i++) {
        printf("%s{\"name\": \"%s\", \"id\": %d}", i ? ", " : "", sc->action[i], sc->action_id[i]);
    }
    printf("], \"counters\": [");
    for (int i = 0; i < sc->ncounters; i++) {
        printf("%s\"%s\"", i ? ", " : "", sc->counter[i]);
    }
    printf("], \"cameras\": \"%s\", \"timestep\": %g}\n", sc->cameras, s->m->opt.timestep);
    return 0;
}
