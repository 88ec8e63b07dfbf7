// The simulator core: random streams, options, MuJoCo handlers, model life cycle, the physics
// tick with gravity compensation, events, truth, projection.

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vfsim.h"

#ifndef VF_MODEL_DIR
#define VF_MODEL_DIR "sim/models"
#endif

//---------------------------------- random numbers ------------------------------------------------

void vf_rngSeed(vfRng* r, uint64_t seed, uint64_t tag) {
    r->s = seed * 0x9E3779B97F4A7C15ULL ^ (tag + 0x632BE59BD9B4E019ULL) * 0xD1B54A32D192ED03ULL;
    (void)vf_rngNext(r);
}

uint64_t vf_rngNext(vfRng* r) {
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

double vf_rngUniform(vfRng* r) { return (double)(vf_rngNext(r) >> 11) * (1.0 / 9007199254740992.0); }

double vf_rngRange(vfRng* r, double lo, double hi) { return lo + (hi - lo) * vf_rngUniform(r); }

int vf_rngInt(vfRng* r, int n) {
    if (n <= 0) {
        return 0;
    }
    return (int)(vf_rngNext(r) % (uint64_t)n);
}

double vf_rngNormal(vfRng* r) {
    double u1 = vf_rngUniform(r), u2 = vf_rngUniform(r);
    if (u1 < 1e-300) {
        u1 = 1e-300;
    }
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

double vf_rngExp(vfRng* r, double mean) {
    double u = vf_rngUniform(r);
    return -mean * log(1.0 - u);
}

//---------------------------------- options -------------------------------------------------------

void vf_defaultOptions(vfOptions* o) {
    memset(o, 0, sizeof(*o));
    snprintf(o->scene, sizeof(o->scene), "red_blocks");
    o->seed = 1;
    o->red = -1;
    o->yellow = -1;
    o->add_rate = -1;
    o->variation = 0;
    o->width = 320;
    o->height = 240;
    o->fps = 15;
    o->realtime = 1.0;
    o->duration = 0;
    snprintf(o->lcm_url, sizeof(o->lcm_url), "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304");
    o->gl = VF_GL_OSMESA;
    o->shadows = 0;
    const char* env = getenv("VF_SIM_MODELS");
    snprintf(o->models, sizeof(o->models), "%s", env && env[0] ? env : VF_MODEL_DIR);
}

//---------------------------------- MuJoCo handlers -----------------------------------------------

static char mj_error_msg[512];
static int mj_failed = 0;
static int mj_nwarning = 0;

// MuJoCo error: MuJoCo does not expect this handler to return, so report and exit.
static void onMujocoError(const char* msg) {
    mj_failed = 1;
    snprintf(mj_error_msg, sizeof(mj_error_msg), "%s", msg);
    fprintf(stderr, "vf-sim: MuJoCo error: %s\n", msg);
    fflush(stderr);
    exit(70);
}

// MuJoCo warning: counted, the first 20 printed.
static void onMujocoWarning(const char* msg) {
    if (mj_nwarning++ < 20) {
        fprintf(stderr, "vf-sim: MuJoCo warning: %s\n", msg);
    }
}

void vf_installHandlers(void) {
    mju_user_error = onMujocoError;
    mju_user_warning = onMujocoWarning;
}

int vf_mujocoFailed(void) { return mj_failed; }

const char* vf_mujocoError(void) { return mj_error_msg; }

//---------------------------------- ids -----------------------------------------------------------

static int idOf(const mjModel* m, int type, const char* what, const char* name, char* err, int err_sz) {
    int id = mj_name2id(m, type, name);
    if (id < 0) {
        snprintf(err, err_sz, "model has no %s named '%s'", what, name);
        return VF_EMODEL;
    }
    return id;
}

int vf_bodyId(const mjModel* m, const char* name, char* err, int err_sz) {
    return idOf(m, mjOBJ_BODY, "body", name, err, err_sz);
}

int vf_geomId(const mjModel* m, const char* name, char* err, int err_sz) {
    return idOf(m, mjOBJ_GEOM, "geom", name, err, err_sz);
}

int vf_camId(const mjModel* m, const char* name, char* err, int err_sz) {
    return idOf(m, mjOBJ_CAMERA, "camera", name, err, err_sz);
}

//---------------------------------- scenes --------------------------------------------------------

const vfScene* vf_findScene(const char* name) {
    if (!strcmp(name, vf_sceneBlocks.name)) {
        return &vf_sceneBlocks;
    }
    if (!strcmp(name, vf_sceneRoad.name)) {
        return &vf_sceneRoad;
    }
    return NULL;
}

uint64_t vf_schemaHash(const vfScene* scene) {
    uint64_t h = 0xCBF29CE484222325ULL;
    for (int i = 0; i < scene->nprops; i++) {
        if (i > 0) {
            h ^= (unsigned char)'\n';
            h *= 0x100000001B3ULL;
        }
        for (const unsigned char* c = (const unsigned char*)scene->props[i]; *c; c++) {
            h ^= *c;
            h *= 0x100000001B3ULL;
        }
    }
    return h;
}

//---------------------------------- life cycle ----------------------------------------------------

int vf_simMake(vfSim* s, const vfScene* scene, const vfOptions* opt, char* err, int err_sz) {
    memset(s, 0, sizeof(*s));
    s->scene = scene;
    s->opt = *opt;
    s->ctrl_dt = 0.01;

    char path[VF_PATHLEN + 64];
    int n = snprintf(path, sizeof(path), "%s/%s", opt->models, scene->model);
    if (n < 0 || n >= (int)sizeof(path)) {
        snprintf(err, err_sz, "model path too long");
        return VF_EARG;
    }
    char mjerr[1000] = "";
    s->m = mj_loadXML(path, NULL, mjerr, sizeof(mjerr));
    if (!s->m) {
        snprintf(err, err_sz, "cannot load %s: %s", path, mjerr);
        return VF_EMODEL;
    }
    if (s->m->vis.global.offwidth < opt->width || s->m->vis.global.offheight < opt->height) {
        snprintf(err, err_sz, "frame %dx%d exceeds the model's offscreen buffer %dx%d", opt->width, opt->height,
                 s->m->vis.global.offwidth, s->m->vis.global.offheight);
        return VF_EARG;
    }
    s->d = mj_makeData(s->m);
    if (!s->d) {
        snprintf(err, err_sz, "mj_makeData failed");
        return VF_EMODEL;
    }
    vf_rngSeed(&s->rng, opt->seed, 1);
    int r = scene->init(s);
    if (r < 0) {
        snprintf(err, err_sz, "scene %s: set-up failed (%s)", scene->name, s->event[0] ? s->event : "see above");
        return r;
    }
    mj_forward(s->m, s->d);
    if (vf_mujocoFailed()) {
        snprintf(err, err_sz, "MuJoCo: %s", vf_mujocoError());
        return VF_EMUJOCO;
    }
    return VF_OK;
}

void vf_simFree(vfSim* s) {
    if (s->scene && s->sc) {
        s->scene->free(s);
    }
    s->sc = NULL;
    if (s->d) {
        mj_deleteData(s->d);
    }
    if (s->m) {
        mj_deleteModel(s->m);
    }
    s->d = NULL;
    s->m = NULL;
}

int vf_simTick(vfSim* s) {
    s->scene->control(s);
    int nstep = (int)lround(s->ctrl_dt / s->m->opt.timestep);
    for (int k = 0; k < nstep; k++) {  // bounded: ctrl_dt / timestep steps
        mj_step1(s->m, s->d);
        // gravity compensation of the arm: cancel the bias force (gravity, Coriolis) on its dofs
        for (int i = 0; i < s->narm; i++) {
            s->d->qfrc_applied[s->arm_dof[i]] = s->d->qfrc_bias[s->arm_dof[i]] + s->arm_extra[i];
        }
        mj_step2(s->m, s->d);
    }
    if (vf_mujocoFailed()) {
        return VF_EMUJOCO;
    }
    // a bad number or a full buffer makes MuJoCo reset the data or drop contacts: the run would
    // go on with a teleported or broken scene, so it is an error here
    static const int fatal[] = {mjWARN_CONTACTFULL, mjWARN_CNSTRFULL, mjWARN_BADQPOS,
                                mjWARN_BADQVEL,     mjWARN_BADQACC,   mjWARN_BADCTRL};
    for (int i = 0; i < (int)(sizeof(fatal) / sizeof(fatal[0])); i++) {
        if (s->d->warning[fatal[i]].number > 0) {
            fprintf(stderr, "vf-sim: simulation broke at t = %.3f s: MuJoCo warning %d (info %d)\n", s->d->time,
                    fatal[i], s->d->warning[fatal[i]].lastinfo);
            return VF_EMUJOCO;
        }
    }
    return VF_OK;
}

void vf_simEvent(vfSim* s, const char* fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(s->event, sizeof(s->event), fmt, ap);
    va_end(ap);
    s->nevents++;
    s->dirty = 1;
    if (s->on_event) {
        s->on_event(s, s->event, s->event_arg);
    }
}

void vf_simTruth(vfSim* s, vfTruth* t) {
    memset(t, 0, sizeof(*t));
    t->time = s->d->time;
    t->nprops = s->scene->nprops;
    t->ncounters = s->scene->ncounters;
    s->scene->truth(s, t);
    t->nevents = s->nevents;
    t->unsafe = s->unsafe;
    snprintf(t->event, sizeof(t->event), "%s", s->event);
}

//---------------------------------- projection ----------------------------------------------------

int vf_project(const mjModel* m, const mjData* d, int cam, int width, int height, const double p[3], double* px,
               double* py) {
    const mjtNum* c = d->cam_xpos + 3 * cam;
    const mjtNum* R = d->cam_xmat + 9 * cam;  // columns: camera axes in world
    double dp[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
    double v[3];
    for (int j = 0; j < 3; j++) {
        v[j] = R[j] * dp[0] + R[3 + j] * dp[1] + R[6 + j] * dp[2];
    }
    if (v[2] > -1e-6) {
        *px = *py = -1;
        return -1;  // behind the camera (it looks along -z)
    }
    double f = 0.5 * height / tan(0.5 * m->cam_fovy[cam] * M_PI / 180.0);
    *px = 0.5 * width + f * v[0] / -v[2];
    *py = 0.5 * height - f * v[1] / -v[2];
    return 0;
}

//---------------------------------- time ----------------------------------------------------------

int64_t vf_wallUs(void) {
    struct timespec ts;
    if (clock_gettime(CLOCK_REALTIME, &ts) != 0) {
        return 0;
    }
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

double vf_monoS(void) {
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0;
    }
    return (double)ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int64_t vf_simUtime(const vfSim* s) {
    if (s->wall_stamps) {
        return s->tick_us;
    }
    return s->epoch_us + (int64_t)llround(s->d->time * 1e6);
}

//---------------------------------- labels --------------------------------------------------------

void vf_labelObjects(const vfSim* s, int cam, int width, int height, const int* seg, vfObject* obj, int nobj) {
    const mjModel* m = s->m;
    for (int i = 0; i < nobj; i++) {
        vfObject* o = obj + i;
        double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
        int behind = 0;
        for (int c = 0; c < 8; c++) {  // the 8 corners of the bounding box
            double l[3] = {(c & 1 ? 1 : -1) * o->half[0], (c & 2 ? 1 : -1) * o->half[1], (c & 4 ? 1 : -1) * o->half[2]};
            double p[3], px, py;
            for (int k = 0; k < 3; k++) {
                p[k] = o->pos[k] + o->mat[3 * k] * l[0] + o->mat[3 * k + 1] * l[1] + o->mat[3 * k + 2] * l[2];
            }
            if (vf_project(m, s->d, cam, width, height, p, &px, &py) != 0) {
                behind = 1;
                break;
            }
            x0 = fmin(x0, px);
            y0 = fmin(y0, py);
            x1 = fmax(x1, px);
            y1 = fmax(y1, py);
        }
        o->pixels = -1;
        if (behind || x1 <= 0 || y1 <= 0 || x0 >= width || y0 >= height) {
            o->box[0] = o->box[1] = o->box[2] = o->box[3] = -1;
            continue;
        }
        if (x0 < 0 || y0 < 0 || x1 > width || y1 > height) {
            o->occluded = 1;  // cut by the frame edge
        }
        o->box[0] = fmax(0, x0);
        o->box[1] = fmax(0, y0);
        o->box[2] = fmin(width, x1);
        o->box[3] = fmin(height, y1);
        if (!seg) {
            continue;
        }
        int own = 0, hidden = 0, area = 0;
        for (int y = (int)o->box[1]; y < (int)ceil(o->box[3]) && y < height; y++) {
            for (int x = (int)o->box[0]; x < (int)ceil(o->box[2]) && x < width; x++) {
                int g = seg[y * width + x] - 1;
                area++;
                if (g == o->geom) {
                    own++;
                } else if (g >= 0 && s->occluder_root >= 0 && m->body_rootid[m->geom_bodyid[g]] == s->occluder_root) {
                    hidden++;
                }
            }
        }
        o->pixels = own;
        if (hidden > 0.03 * area || own == 0) {
            o->occluded = 1;  // covered by the arm (or not visible)
        }
    }
}
