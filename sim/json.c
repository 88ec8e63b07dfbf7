// JSON lines of vf-sim's script and dataset modes (see json.h).

#include "json.h"

#include <stdio.h>

void vf_jsonStr(FILE* f, const char* str) {
    fputc('"', f);
    for (const unsigned char* c = (const unsigned char*)str; *c; c++) {
        if (*c == '"' || *c == '\\') {
            fprintf(f, "\\%c", *c);
        } else if (*c < 0x20) {
            fprintf(f, "\\u%04x", *c);
        } else {
            fputc(*c, f);
        }
    }
    fputc('"', f);
}

void vf_jsonProps(FILE* f, const vfScene* sc, const vfTruth* t) {
    fprintf(f, "\"props\": {");
    for (int i = 0; i < sc->nprops; i++) {
        fprintf(f, "%s\"%s\": %s", i ? ", " : "", sc->props[i], t->value[i] ? "true" : "false");
    }
    fprintf(f, "}, \"value\": [");
    for (int i = 0; i < sc->nprops; i++) {
        fprintf(f, "%s%d", i ? ", " : "", t->value[i]);
    }
    fprintf(f, "]");
}

void vf_jsonObjects(FILE* f, const vfObject* obj, int n, int boxes) {
    fprintf(f, "\"objects\": [");
    for (int i = 0; i < n; i++) {
        const vfObject* o = obj + i;
        fprintf(f, "%s{\"id\": %d, \"kind\": \"%s\", \"pos\": [%.5f, %.5f, %.5f]", i ? ", " : "", o->id, o->kind,
                o->pos[0], o->pos[1], o->pos[2]);
        if (boxes) {
            int in = o->box[2] > o->box[0];
            if (in) {
                fprintf(f, ", \"box\": [%.1f, %.1f, %.1f, %.1f]", o->box[0], o->box[1], o->box[2], o->box[3]);
            } else {
                fprintf(f, ", \"box\": null");
            }
            fprintf(f, ", \"in_view\": %s, \"pixels\": %d, \"occluded\": %s, \"glare\": %s", in ? "true" : "false",
                    o->pixels, o->occluded ? "true" : "false", o->glare ? "true" : "false");
        }
        fprintf(f, "}");
    }
    fprintf(f, "]");
}

// The pose of the camera a frame was shot with (pos, R: with --level, its jittered pose).
void vf_jsonCamera(FILE* f, const vfSim* s, int cam, const double* p, const double* R, int w, int h) {
    fprintf(f, "\"cam\": {\"pos\": [%.6f, %.6f, %.6f], \"mat\": [", p[0], p[1], p[2]);
    for (int i = 0; i < 9; i++) {
        fprintf(f, "%s%.6f", i ? ", " : "", R[i]);
    }
    fprintf(f, "], \"fovy\": %.3f, \"width\": %d, \"height\": %d}", s->m->cam_fovy[cam], w, h);
}

void vf_jsonCounters(FILE* f, const vfScene* sc, const vfTruth* t) {
    for (int i = 0; i < t->ncounters; i++) {
        fprintf(f, "\"%s\": %d, ", sc->counter[i], t->counter[i]);
    }
}

void vf_printTruth(vfSim* s) {
    vfTruth t;
    vf_simTruth(s, &t);
    vfObject obj[VF_MAXOBJ];
    int n = s->scene->objects(s, obj, VF_MAXOBJ);
    printf("{\"type\": \"truth\", \"t\": %.3f, \"schema\": \"0x%016llx\", ", t.time,
           (unsigned long long)vf_schemaHash(s->scene));
    vf_jsonProps(stdout, s->scene, &t);
    printf(", ");
    vf_jsonCounters(stdout, s->scene, &t);
    printf("\"nevents\": %d, \"unsafe\": %d, \"event\": ", t.nevents, t.unsafe);
    vf_jsonStr(stdout, t.event);
    printf(", ");
    vf_jsonObjects(stdout, obj, n, 0);
    printf("}\n");
    s->dirty = 0;
}
