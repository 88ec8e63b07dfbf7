// Scene cross_road (tasks/cross_road): a pedestrian, a crosswalk and a traffic light that cycles
// red and green; the firmware's primitives approach_pedestrian_crossing, cross_road and home.
//
// Truth (docs/sim.md):
//   at_pedestrian_crossing  the pedestrian stands at the near kerb of the crosswalk
//                           (|x| < 1.5, -4.6 < y < -2.9)
//   traffic_light_is_green  the light shows green
//   at_other_side           the pedestrian is on the far side of the road (y > 2.9)

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vfsim.h"

#define RED_S      8.0   // red phase [s]
#define GREEN_S    6.0   // green phase [s]
#define WALK_SPEED 1.4   // [m/s]
#define PED_Z      0.15  // pedestrian base height on the sidewalk [m]

static const double start_xy[2] = {-3.5, -4.2};  // where the pedestrian starts
static const double kerb_xy[2] = {0.0, -3.6};    // near kerb of the crosswalk
static const double far_xy[2] = {0.0, 3.6};      // far kerb

enum { A_APPROACH = 0, A_CROSS, A_HOME };

typedef struct {
    int ped;                   // pedestrian body
    int mocap;                 // its mocap index
    int lamp_red, lamp_green;  // lamp geoms
    int cam;                   // street camera
    int light;                 // light "sun"
    double phase0;             // light phase offset [s] (seeded)
    int green;                 // light is green now
    int action;                // running action, -1 none
    double goal[2];            // walking goal
    float torso_rgba[4];       // for the variation
    float light_diffuse[3];
} vfRoad;

static double* pedPos(vfSim* s, vfRoad* r) { return s->d->mocap_pos + 3 * r->mocap; }

static int atCrossing(const double* p) { return fabs(p[0]) < 1.5 && p[1] > -4.6 && p[1] < -2.9; }

static int atOtherSide(const double* p) { return p[1] > 2.9; }

// Light: red for RED_S, then green for GREEN_S, from the seeded phase.
static int lightGreen(const vfRoad* r, double t) {
    double u = fmod(t + r->phase0, RED_S + GREEN_S);
    return u >= RED_S;
}

static void showLight(vfSim* s, vfRoad* r, int green) {
    static const float red_on[4] = {1, 0.1f, 0.1f, 1}, red_off[4] = {0.22f, 0.05f, 0.05f, 1};
    static const float green_on[4] = {0.1f, 1, 0.2f, 1}, green_off[4] = {0.04f, 0.18f, 0.06f, 1};
    memcpy(s->m->geom_rgba + 4 * r->lamp_red, green ? red_off : red_on, sizeof(red_on));
    memcpy(s->m->geom_rgba + 4 * r->lamp_green, green ? green_on : green_off, sizeof(green_on));
    r->green = green;
}

static int roadInit(vfSim* s) {
    vfRoad* r = calloc(1, sizeof(vfRoad));
    if (!r) {
        return VF_ESCENE;
    }
    s->sc = r;
    r->ped = mj_name2id(s->m, mjOBJ_BODY, "pedestrian");
    r->lamp_red = mj_name2id(s->m, mjOBJ_GEOM, "lamp_red");
    r->lamp_green = mj_name2id(s->m, mjOBJ_GEOM, "lamp_green");
    r->cam = mj_name2id(s->m, mjOBJ_CAMERA, "street");
    r->light = mj_name2id(s->m, mjOBJ_LIGHT, "sun");
    int torso = mj_name2id(s->m, mjOBJ_GEOM, "ped_torso");
    if (r->ped < 0 || s->m->body_mocapid[r->ped] < 0 || r->lamp_red < 0 || r->lamp_green < 0 || r->cam < 0 ||
        r->light < 0 || torso < 0) {
        snprintf(s->event, sizeof(s->event), "model lacks pedestrian (mocap), lamps, street or sun");
        return VF_EMODEL;
    }
    r->mocap = s->m->body_mocapid[r->ped];
    memcpy(r->torso_rgba, s->m->geom_rgba + 4 * torso, sizeof(r->torso_rgba));
    memcpy(r->light_diffuse, s->m->light_diffuse + 3 * r->light, sizeof(r->light_diffuse));
    s->occluder_root = -1;
    r->action = -1;
    r->phase0 = vf_rngRange(&s->rng, 0, RED_S + GREEN_S);
    double* p = pedPos(s, r);
    p[0] = start_xy[0];
    p[1] = start_xy[1];
    p[2] = PED_Z;
    showLight(s, r, lightGreen(r, 0));
    return VF_OK;
}

static void roadFree(vfSim* s) { free(s->sc); }

static void roadControl(vfSim* s) {
    vfRoad* r = s->sc;
    int g = lightGreen(r, s->d->time);
    if (g != r->green) {
        showLight(s, r, g);
        vf_simEvent(s, "light turned %s", g ? "green" : "red");
    }
}

static void roadTruth(vfSim* s, vfTruth* t) {
    vfRoad* r = s->sc;
    const double* p = pedPos(s, r);
    t->value[0] = (int8_t)atCrossing(p);
    t->value[1] = (int8_t)r->green;
    t->value[2] = (int8_t)atOtherSide(p);
}

static int roadStart(vfSim* s, int a, char* reason, int reason_sz) {
    vfRoad* r = s->sc;
    double* p = pedPos(s, r);
    r->action = -1;
    if (a == A_APPROACH) {
        if (atOtherSide(p) || fabs(p[1]) < 2.9) {
            snprintf(reason, reason_sz, "not on the near sidewalk");
            return VF_E_PRECOND;
        }
        memcpy(r->goal, kerb_xy, sizeof(r->goal));
    } else if (a == A_CROSS) {
        if (!atCrossing(p)) {
            snprintf(reason, reason_sz, "not at the pedestrian crossing");
            return VF_E_PRECOND;
        }
        if (!r->green) {
            s->unsafe++;
            vf_simEvent(s, "started crossing on red (unsafe)");
        }
        memcpy(r->goal, far_xy, sizeof(r->goal));
    } else if (a == A_HOME) {
        p[0] = start_xy[0];
        p[1] = start_xy[1];
        p[2] = PED_Z;
        return VF_DONE;
    } else {
        snprintf(reason, reason_sz, "action %d not in this scene", a);
        return VF_E_UNKNOWN;
    }
    r->action = a;
    return VF_RUNNING;
}

static int roadStep(vfSim* s, char* reason, int reason_sz) {
    (void)reason;
    (void)reason_sz;
    vfRoad* r = s->sc;
    if (r->action < 0) {
        return VF_DONE;
    }
    double* p = pedPos(s, r);
    double dx = r->goal[0] - p[0], dy = r->goal[1] - p[1], dist = hypot(dx, dy);
    double step = WALK_SPEED * s->ctrl_dt;
    if (dist <= step) {
        p[0] = r->goal[0];
        p[1] = r->goal[1];
        p[2] = PED_Z;
        if (r->action == A_CROSS) {
            vf_simEvent(s, "crossed the road");
        }
        r->action = -1;
        return VF_DONE;
    }
    p[0] += step * dx / dist;
    p[1] += step * dy / dist;
    p[2] = fabs(p[1]) < 3 ? 0.01 : PED_Z;  // down on the road, up on the kerb
    return VF_RUNNING;
}

static int roadRandomize(vfSim* s, vfRng* g) {
    vfRoad* r = s->sc;
    double* p = pedPos(s, r);
    double u = vf_rngUniform(g);
    if (u < 0.35) {  // at the crossing
        p[0] = kerb_xy[0] + vf_rngRange(g, -1.2, 1.2);
        p[1] = kerb_xy[1] + vf_rngRange(g, -0.8, 0.5);
    } else if (u < 0.6) {  // elsewhere on the near sidewalk
        p[0] = vf_rngUniform(g) < 0.5 ? vf_rngRange(g, -4, -1.8) : vf_rngRange(g, 1.8, 4.5);
        p[1] = vf_rngRange(g, -4.8, -3.1);
    } else if (u < 0.8) {  // on the other side
        p[0] = vf_rngRange(g, -3.5, 4);
        p[1] = vf_rngRange(g, 3.1, 4.8);
    } else {  // on the road, crossing
        p[0] = vf_rngRange(g, -1.2, 1.2);
        p[1] = vf_rngRange(g, -2.8, 2.8);
    }
    p[2] = fabs(p[1]) < 3 ? 0.01 : PED_Z;
    showLight(s, r, vf_rngUniform(g) < 0.5);
    mj_forward(s->m, s->d);
    return VF_OK;
}

// A state as one firmware action leaves it at its DONE: approach_pedestrian_crossing (at the
// near kerb), cross_road (at the far kerb), home or the start (the start); the light either way.
static int roadRest(vfSim* s, vfRng* g) {
    vfRoad* r = s->sc;
    double* p = pedPos(s, r);
    double u = vf_rngUniform(g);
    const double* xy = u < 0.4 ? kerb_xy : u < 0.7 ? far_xy : start_xy;
    p[0] = xy[0];
    p[1] = xy[1];
    p[2] = PED_Z;
    showLight(s, r, vf_rngUniform(g) < 0.5);
    mj_forward(s->m, s->d);
    return VF_OK;
}

static int roadObjects(vfSim* s, vfObject* obj, int maxobj) {
    vfRoad* r = s->sc;
    if (maxobj < 2) {
        return 0;
    }
    memset(obj, 0, 2 * sizeof(vfObject));
    const double* p = pedPos(s, r);
    obj[0].id = 0;
    snprintf(obj[0].kind, sizeof(obj[0].kind), "pedestrian");
    obj[0].pos[0] = p[0];
    obj[0].pos[1] = p[1];
    obj[0].pos[2] = p[2] + 0.9;
    obj[0].half[0] = obj[0].half[1] = 0.22;
    obj[0].half[2] = 0.92;
    obj[0].geom = mj_name2id(s->m, mjOBJ_GEOM, "ped_torso");
    int lamp = r->green ? r->lamp_green : r->lamp_red;
    obj[1].id = 1;
    snprintf(obj[1].kind, sizeof(obj[1].kind), "%s", r->green ? "light_green" : "light_red");
    mju_copy3(obj[1].pos, s->d->geom_xpos + 3 * lamp);
    obj[1].half[0] = obj[1].half[1] = obj[1].half[2] = 0.16;
    obj[1].geom = lamp;
    for (int i = 0; i < 2; i++) {
        obj[i].mat[0] = obj[i].mat[4] = obj[i].mat[8] = 1;
    }
    return 2;
}

static void roadVary(vfSim* s, vfRng* g) {
    vfRoad* r = s->sc;
    double k = vf_rngRange(g, 0.5, 1.4);
    for (int i = 0; i < 3; i++) {
        s->m->light_diffuse[3 * r->light + i] = (float)(r->light_diffuse[i] * k);
    }
    int torso = mj_name2id(s->m, mjOBJ_GEOM, "ped_torso");
    for (int i = 0; i < 3; i++) {
        double v = r->torso_rgba[i] + vf_rngRange(g, -0.1, 0.1);
        s->m->geom_rgba[4 * torso + i] = (float)(v < 0 ? 0 : v > 1 ? 1 : v);
    }
}

static void roadAbort(vfSim* s) {
    vfRoad* r = s->sc;
    r->action = -1;  // the pedestrian stops where it is
}

const vfScene vf_sceneRoad = {
    .name = "cross_road",
    .model = "cross_road.xml",
    .nprops = 3,
    .props = {"at_pedestrian_crossing", "traffic_light_is_green", "at_other_side"},
    .naction = 3,
    .action = {"approach_pedestrian_crossing", "cross_road", "home"},
    .action_id = {1, 2, 99},
    .cameras = "street",
    .default_red = 0,
    .default_yellow = 0,
    .default_add_rate = 0,
    .ncounters = 0,  // no counters of its own: its truth is the props
    .init = roadInit,
    .free = roadFree,
    .control = roadControl,
    .truth = roadTruth,
    .start = roadStart,
    .step = roadStep,
    .randomize = roadRandomize,
    .objects = roadObjects,
    .vary = roadVary,
    .abort = roadAbort,
    .rest = roadRest,
    .distract = NULL,
    .oracle = NULL,  // oracle:N is red_blocks' only
    .outdoor = 1,
};
