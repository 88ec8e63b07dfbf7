// vf-sim dataset mode: N labelled frames (PNG, labels.jsonl, meta.json) with the visual variation
// and the level's effects, each frame a function of (seed, index) only (modes.h).

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json.h"
#include "modes.h"

int vf_datasetMode(vfSim* s, const vfArgs* a) {
    if (!a->out[0]) {
        fprintf(stderr, "vf-sim: dataset needs --out DIR\n");
        return 2;
    }
    if (vf_makeDirs(a->out) != 0) {
        fprintf(stderr, "vf-sim: cannot make %s: %s\n", a->out, strerror(errno));
        return 1;
    }
    vfFrames fr;
    if (vf_framesMake(&fr, s, 1) < 0) {
        return 1;
    }
    if (fr.ncam == 0) {
        fprintf(stderr, "vf-sim: dataset needs a camera\n");
        return 2;
    }
    char path[VF_PATHLEN + 64];
    snprintf(path, sizeof(path), "%s/meta.json", a->out);
    FILE* meta = fopen(path, "w");
    if (!meta) {
        fprintf(stderr, "vf-sim: cannot write %s\n", path);
        vf_framesFree(&fr);
        return 1;
    }
    fprintf(meta,
            "{\"format\": \"verifsa.simdata/1\", \"scene\": \"%s\", \"n\": %d, \"seed\": %llu, "
            "\"variation\": %s, \"level\": %d, \"poses\": \"%s\", \"width\": %d, \"height\": %d, "
            "\"schema\": \"0x%016llx\", \"props\": [",
            s->scene->name, a->n, (unsigned long long)s->opt.seed, s->opt.variation ? "true" : "false", s->opt.level,
            a->rest ? "rest" : "random", s->opt.width, s->opt.height, (unsigned long long)vf_schemaHash(s->scene));
    for (int i = 0; i < s->scene->nprops; i++) {
        fprintf(meta, "%s\"%s\"", i ? ", " : "", s->scene->props[i]);
    }
    fprintf(meta, "], \"cameras\": [");
    for (int k = 0; k < fr.ncam; k++) {
        fprintf(meta, "%s\"%s\"", k ? ", " : "", fr.name[k]);
    }
    fprintf(meta, "], \"mujoco\": \"%s\"}\n", mj_versionString());
    if (fclose(meta) != 0) {
        fprintf(stderr, "vf-sim: cannot write %s\n", path);
        vf_framesFree(&fr);
        return 1;
    }
    snprintf(path, sizeof(path), "%s/labels.jsonl", a->out);
    FILE* lab = fopen(path, "w");
    if (!lab) {
        fprintf(stderr, "vf-sim: cannot write %s\n", path);
        vf_framesFree(&fr);
        return 1;
    }
    int rc = 0;
    double t0 = vf_monoS();
    vfObject obj[VF_MAXOBJ];
    for (int i = 0; i < a->n && !vf_stop; i++) {
        // frame i depends on (seed, i) only; with --poses rest, the cameras see state i / ncam in turn
        int state = a->rest ? i / fr.ncam : i;
        vf_rngSeed(&fr.vrng, s->opt.seed, 0x100000000ULL + (uint64_t)i);
        vf_rngSeed(&fr.lrng, s->opt.seed, 0x200000000ULL + (uint64_t)i);
        if (!a->rest || i % fr.ncam == 0) {
            vfRng r;
            vf_rngSeed(&r, s->opt.seed, (a->rest ? 0x400000000ULL : 1000) + (uint64_t)state);
            if (s->opt.variation) {
                s->scene->vary(s, &r);
            }
            if ((a->rest ? s->scene->rest(s, &r) : s->scene->randomize(s, &r)) < 0) {
                fprintf(stderr, "vf-sim: scene state %d failed\n", state);
                rc = 1;
                break;
            }
            vf_placeDistractors(s, state);
        }
        int k = i % fr.ncam;
        int n = vf_framesShoot(&fr, s, k, obj);
        if (n < 0) {
            rc = 1;
            break;
        }
        char file[64];
        snprintf(file, sizeof(file), "%06d_%s.png", i, fr.name[k]);
        snprintf(path, sizeof(path), "%s/%s", a->out, file);
        if (vf_writePNG(path, fr.rgb, s->opt.width, s->opt.height) < 0) {
            fprintf(stderr, "vf-sim: cannot write %s\n", path);
            rc = 1;
            break;
        }
        vfTruth t;
        vf_simTruth(s, &t);
        fprintf(lab,
                "{\"file\": \"%s\", \"frame\": %d, \"state\": %d, \"camera\": \"%s\", "
                "\"variation\": %s, \"level\": %d, ",
                file, i, state, fr.name[k], s->opt.variation ? "true" : "false", s->opt.level);
        vf_jsonProps(lab, s->scene, &t);
        fprintf(lab, ", ");
        vf_jsonCounters(lab, s->scene, &t);
        vf_jsonObjects(lab, obj, n, 1);
        fprintf(lab, ", ");
        vf_jsonCamera(lab, s, fr.cam[k], fr.shot_pos[k], fr.shot_mat[k], s->opt.width, s->opt.height);
        fprintf(lab, "}\n");
    }
    if (fclose(lab) != 0) {
        fprintf(stderr, "vf-sim: cannot write labels\n");
        rc = 1;
    }
    double dt = vf_monoS() - t0;
    printf("{\"type\": \"dataset\", \"frames\": %d, \"seconds\": %.3f, \"fps\": %.1f, \"out\": ", a->n, dt,
           dt > 0 ? a->n / dt : 0);
    vf_jsonStr(stdout, a->out);
    printf("}\n");
    vf_framesFree(&fr);
    return rc;
}
