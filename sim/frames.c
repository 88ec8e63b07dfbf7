// vf-sim's camera frames, shared by the modes: the camera list, the renderer and its buffers, one
// labelled shot with the level's jitter and image effects, and the level's distractors (modes.h).

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "args.h"
#include "modes.h"

// Resolve the camera list into ids; the count, or -1 (message printed).
static int parseCameras(const vfSim* s, const char* list, int* cam, char names[][32]) {
    const char* src = list[0] ? list : s->scene->cameras;
    if (!strcmp(src, "none")) {
        return 0;
    }
    char buf[128];
    snprintf(buf, sizeof(buf), "%s", src);
    int n = 0;
    for (char* tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        if (n == VF_MAXCAM) {
            fprintf(stderr, "vf-sim: at most %d cameras\n", VF_MAXCAM);
            return -1;
        }
        cam[n] = mj_name2id(s->m, mjOBJ_CAMERA, tok);
        if (cam[n] < 0) {
            fprintf(stderr, "vf-sim: scene %s has no camera '%s' (has: %s)\n", s->scene->name, tok, s->scene->cameras);
            return -1;
        }
        snprintf(names[n], 32, "%s", tok);
        n++;
    }
    return n;
}

// mkdir -p: make dir and its missing parents; 0, or -1 with errno set.
int vf_makeDirs(const char* dir) {
    char buf[VF_PATHLEN];
    if (vf_copyStr(buf, sizeof(buf), dir) != 0) {
        errno = ENAMETOOLONG;
        return -1;
    }
    for (char* p = buf + 1;; p++) {
        if (*p == '/' || *p == 0) {
            char c = *p;
            *p = 0;
            if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
                return -1;
            }
            *p = c;
            if (!c) {
                return 0;
            }
        }
    }
}


int vf_framesMake(vfFrames* fr, vfSim* s, int need_seg) {
    memset(fr, 0, sizeof(*fr));
    fr->ncam = parseCameras(s, s->opt.cameras, fr->cam, fr->name);
    if (fr->ncam < 0) {
        return VF_EARG;
    }
    vf_rngSeed(&fr->vrng, s->opt.seed, 2);
    vf_rngSeed(&fr->lrng, s->opt.seed, 4);
    if (fr->ncam == 0) {
        return VF_OK;
    }
    for (int i = 0; i < s->m->nlight; i++) {
        s->m->light_castshadow[i] = (mjtByte)s->opt.shadows;
    }
    char err[256];
    fr->render = vf_renderMake(s->m, s->opt.gl, s->opt.shadows, err, sizeof(err));
    if (!fr->render) {
        fprintf(stderr, "vf-sim: rendering (%s): %s\n", s->opt.gl == VF_GL_EGL ? "egl" : "osmesa", err);
        return VF_EGL;
    }
    fr->rgb = malloc((size_t)VF_MAXW * VF_MAXH * 3);
    fr->seg = need_seg ? malloc((size_t)VF_MAXW * VF_MAXH * sizeof(int)) : NULL;
    if (!fr->rgb || (need_seg && !fr->seg)) {
        fprintf(stderr, "vf-sim: out of memory\n");
        return VF_EGL;
    }
    return VF_OK;
}

void vf_framesFree(vfFrames* fr) {
    vf_renderFree(fr->render);
    free(fr->rgb);
    free(fr->seg);
    memset(fr, 0, sizeof(*fr));
}

// Render camera k with labels into fr->rgb and obj; the number of objects, or VF_EGL.
int vf_framesShoot(vfFrames* fr, vfSim* s, int k, vfObject* obj) {
    int w = s->opt.width, h = s->opt.height, c = fr->cam[k];
    mjtNum* pos = s->d->cam_xpos + 3 * c;
    mjtNum* mat = s->d->cam_xmat + 9 * c;
    // camera jitter (levels): the frame and its labels see the jittered pose, the truth never
    double keep_pos[3], keep_mat[9];
    mju_copy(keep_pos, pos, 3);
    mju_copy(keep_mat, mat, 9);
    if (s->opt.level > 0) {
        vf_renderJitter(pos, mat, s->opt.level, &fr->lrng);
    }
    mju_copy(fr->shot_pos[k], pos, 3);
    mju_copy(fr->shot_mat[k], mat, 9);
    int rc = vf_renderCamera(fr->render, s->m, s->d, c, w, h, fr->rgb, fr->seg);
    int n = rc < 0 ? 0 : s->scene->objects(s, obj, VF_MAXOBJ);
    if (rc >= 0) {
        vf_labelObjects(s, c, w, h, fr->seg, obj, n);
    }
    mju_copy(pos, keep_pos, 3);
    mju_copy(mat, keep_mat, 9);
    if (rc < 0) {
        fprintf(stderr, "vf-sim: rendering camera %s failed\n", fr->name[k]);
        return VF_EGL;
    }
    if (s->opt.variation) {
        vf_renderVary(fr->rgb, w, h, &fr->vrng, obj, n);
    }
    vf_renderLevel(fr->rgb, w, h, s->opt.level, s->scene->outdoor, &fr->lrng, obj, n);
    return n;
}

// The level's distractors (scene hook), from their own stream: (seed, 3) once per run, or
// (seed, 0x300000000 + state) per dataset state; the set-up and disturbance streams never change.
void vf_placeDistractors(vfSim* s, int64_t state) {
    if (s->opt.level <= 0 || !s->scene->distract) {
        return;
    }
    vfRng r;
    vf_rngSeed(&r, s->opt.seed, state < 0 ? 3 : 0x300000000ULL + (uint64_t)state);
    s->scene->distract(s, &r, s->opt.level);
}
