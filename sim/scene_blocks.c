// Scene red_blocks (tasks/red_blocks): red and yellow blocks on a table, an arm with a wrist
// camera, bin B off the table; the seeded disturbance adds blocks; the firmware's primitives
// target_one_block, classify_color, place_block, leave_block and home.
//
// Truth (docs/sim.md):
//   block_on_table  some block rests on the table (not grasped)
//   block_targeted  the firmware has a targeted block, it is on the table, and the wrist camera
//                   looks down at it from above within VF_OVER_TOL horizontally
//   block_red       block_targeted and the targeted block is red
//   block_yellow    block_targeted and the targeted block is yellow

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "arm.h"
#include "vfsim.h"

//---------------------------------- geometry of red_blocks.xml ------------------------------------

#define TABLE_Z      0.40  // table top [m]
#define TABLE_X0     0.20  // table extent [m]
#define TABLE_X1     0.90
#define TABLE_Y0     -0.45
#define TABLE_Y1     0.45
#define AREA_X0      0.36  // where blocks are put [m] (reachable, in the overhead view)
#define AREA_X1      0.76
#define AREA_Y0      -0.30
#define AREA_Y1      0.30
#define BLOCK_H      0.025  // block half size [m]
#define BLOCK_GAP    0.08   // minimal distance between block centres at set-up [m]
#define BIN_X        0.25   // bin B centre [m]
#define BIN_Y        -0.75
#define BIN_HALF     0.11  // inner half size, walls included [m]
#define BIN_TOP      0.40  // top of the walls [m]
#define HOVER        0.22  // tool tip above the block centre when targeting [m]
#define CLOSE        0.07  // tool tip above the block centre when classifying [m]
#define VF_OVER_TOL  0.02  // wrist camera over the block: horizontal distance [m]
#define MAX_START    12    // blocks at the start (the rest of the pool is for additions)
#define VF_NDISTRACT 3     // distractor blocks in the model (distract0..2)

static const double home_tip[3] = {0.15, 0.25, 0.75};  // home: tool tip up and aside

enum { A_TARGET = 0, A_CLASSIFY, A_PLACE, A_LEAVE, A_HOME };
enum { MARK_GRASP = 2, MARK_RELEASE = 3 };
enum { B_PARKED = 0, B_PLAY, B_BIN };
enum { C_RED = 0, C_YELLOW = 1 };
enum { P_ON_TABLE = 0, P_TARGETED, P_RED, P_YELLOW };  // indices into props[] (vf_sceneBlocks)

typedef struct {
    vfArm arm;                // the arm
    int body[VF_MAXBLOCK];    // block bodies
    int geom[VF_MAXBLOCK];    // block geoms
    int qadr[VF_MAXBLOCK];    // free joint qpos address
    int dadr[VF_MAXBLOCK];    // free joint dof address
    int weld[VF_MAXBLOCK];    // grasp weld equality ids
    int state[VF_MAXBLOCK];   // B_PARKED, B_PLAY or B_BIN
    int color[VF_MAXBLOCK];   // C_RED or C_YELLOW
    int stamp[VF_MAXBLOCK];   // when last targeted (0 never)
    int nstamp;               // targeting counter
    int targeted;             // targeted block, -1 none
    int grasped;              // block held by the weld, -1 none
    int added;                // blocks added by the disturbance
    double rate;              // disturbance [1/min]
    double next_add;          // sim time of the next addition [s]
    int cam_wrist, cam_over;  // cameras
    int table_geom;           // table top geom
    int light;                // light "sun"
    int action;               // running action, -1 none
    int phase;                // 0 moving, 1 waiting for the block to land
    double phase_t;           // phase start [s]
    float rgba[2][4];         // block colours now (after variation)
    float table_rgba[4];      // table colour in the model
    float light_diffuse[3];   // light in the model
    float head_ambient[3], head_diffuse[3];
    int distract[VF_NDISTRACT];                 // distractor geoms (difficulty levels): orange, amber blocks
    int distract_edge;                          // and a red bin edge
    double distract_park[VF_NDISTRACT + 1][3];  // where they wait (the model's positions)
} vfBlocks;

static const float red_rgba[4] = {0.85f, 0.10f, 0.10f, 1};
static const float yellow_rgba[4] = {0.95f, 0.80f, 0.10f, 1};
static const char* const color_name[2] = {"red", "yellow"};

//---------------------------------- block state ---------------------------------------------------

static const mjtNum* blockPos(const vfSim* s, const vfBlocks* b, int i) { return s->d->xpos + 3 * b->body[i]; }

static int onTable(const vfSim* s, const vfBlocks* b, int i) {
    if (b->state[i] != B_PLAY || b->grasped == i) {
        return 0;
    }
    const mjtNum* p = blockPos(s, b, i);
    return p[0] > TABLE_X0 && p[0] < TABLE_X1 && p[1] > TABLE_Y0 && p[1] < TABLE_Y1 && p[2] > TABLE_Z &&
        p[2] < TABLE_Z + 0.05;
}

static int inBin(const vfSim* s, const vfBlocks* b, int i) {
    const mjtNum* p = blockPos(s, b, i);
    return b->grasped != i && fabs(p[0] - BIN_X) < BIN_HALF && fabs(p[1] - BIN_Y) < BIN_HALF && p[2] < BIN_TOP + 0.10 &&
        p[2] > 0.25;
}

// Set a block's free joint to rest at (x, y) on a surface of height z with yaw, at rest.
static void putBlock(vfSim* s, vfBlocks* b, int i, double x, double y, double z, double yaw) {
    mjtNum* q = s->d->qpos + b->qadr[i];
    q[0] = x;
    q[1] = y;
    q[2] = z + BLOCK_H + 0.0005;
    q[3] = cos(yaw / 2);
    q[4] = 0;
    q[5] = 0;
    q[6] = sin(yaw / 2);
    for (int k = 0; k < 6; k++) {
        s->d->qvel[b->dadr[i] + k] = 0;
    }
}

// Park block i on the floor behind the arm, out of every camera, without contacts (held there
// by blocksControl): parked blocks cost no collision work.
static void parkBlock(vfSim* s, vfBlocks* b, int i) {
    putBlock(s, b, i, -1.6 - 0.12 * (i % 4), -0.6 + 0.12 * (i / 4), 0, 0);
    b->state[i] = B_PARKED;
    b->stamp[i] = 0;
    s->m->geom_contype[b->geom[i]] = 0;
    s->m->geom_conaffinity[b->geom[i]] = 0;
}

// Give a block its contacts back when it comes into play.
static void unparkBlock(vfSim* s, vfBlocks* b, int i) {
    b->state[i] = B_PLAY;
    s->m->geom_contype[b->geom[i]] = 1;
    s->m->geom_conaffinity[b->geom[i]] = 1;
}

static void colorBlock(vfSim* s, vfBlocks* b, int i, int c) {
    b->color[i] = c;
    memcpy(s->m->geom_rgba + 4 * b->geom[i], b->rgba[c], 4 * sizeof(float));
}

// A free spot in the block area, away from blocks in play and (optionally) from the tool tip.
static int freeSpot(vfSim* s, vfBlocks* b, vfRng* r, const double* avoid, double xy[2]) {
    for (int tries = 0; tries < 200; tries++) {  // bounded search
        xy[0] = vf_rngRange(r, AREA_X0, AREA_X1);
        xy[1] = vf_rngRange(r, AREA_Y0, AREA_Y1);
        int ok = 1;
        for (int i = 0; i < VF_MAXBLOCK && ok; i++) {
            if (b->state[i] == B_PLAY) {
                const mjtNum* p = blockPos(s, b, i);
                ok = hypot(p[0] - xy[0], p[1] - xy[1]) >= BLOCK_GAP;
            }
        }
        if (ok && avoid) {
            ok = hypot(avoid[0] - xy[0], avoid[1] - xy[1]) >= 0.10;
        }
        if (ok) {
            return 0;
        }
    }
    return -1;
}

// Bring a parked block into play at a free spot; its index, or -1 if none is possible.
static int addBlock(vfSim* s, vfBlocks* b, vfRng* r, int c, const double* avoid) {
    int i = 0;
    while (i < VF_MAXBLOCK && b->state[i] != B_PARKED) {
        i++;
    }
    double xy[2];
    if (i == VF_MAXBLOCK || freeSpot(s, b, r, avoid, xy) != 0) {
        return -1;
    }
    putBlock(s, b, i, xy[0], xy[1], TABLE_Z, vf_rngRange(r, 0, M_PI));
    unparkBlock(s, b, i);
    colorBlock(s, b, i, c);
    mj_kinematics(s->m, s->d);
    return i;
}

// The wrist camera looks down at block i from above, within VF_OVER_TOL horizontally.
static int cameraOver(const vfSim* s, const vfBlocks* b, int i) {
    const mjtNum* c = s->d->cam_xpos + 3 * b->cam_wrist;
    const mjtNum* R = s->d->cam_xmat + 9 * b->cam_wrist;
    const mjtNum* p = blockPos(s, b, i);
    double h = c[2] - p[2];
    return R[8] > 0.97 && hypot(c[0] - p[0], c[1] - p[1]) < VF_OVER_TOL && h > 0.05 && h < 0.40;
}

//---------------------------------- scene interface -----------------------------------------------

static int blocksInit(vfSim* s) {
    vfBlocks* b = calloc(1, sizeof(vfBlocks));
    if (!b) {
        return VF_ESCENE;
    }
    s->sc = b;
    char err[256];
    if (vf_armInit(&b->arm, s->m, err, sizeof(err)) < 0) {
        snprintf(s->event, sizeof(s->event), "%.120s", err);
        return VF_EMODEL;
    }
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        char name[32];
        snprintf(name, sizeof(name), "block%d", i);
        b->body[i] = mj_name2id(s->m, mjOBJ_BODY, name);
        b->geom[i] = mj_name2id(s->m, mjOBJ_GEOM, name);
        snprintf(name, sizeof(name), "grasp%d", i);
        b->weld[i] = mj_name2id(s->m, mjOBJ_EQUALITY, name);
        if (b->body[i] < 0 || b->geom[i] < 0 || b->weld[i] < 0 || s->m->body_jntnum[b->body[i]] != 1 ||
            s->m->jnt_type[s->m->body_jntadr[b->body[i]]] != mjJNT_FREE || s->m->eq_type[b->weld[i]] != mjEQ_WELD) {
            snprintf(s->event, sizeof(s->event), "model lacks block%d (free body, geom, weld grasp%d)", i, i);
            return VF_EMODEL;
        }
        b->qadr[i] = s->m->jnt_qposadr[s->m->body_jntadr[b->body[i]]];
        b->dadr[i] = s->m->jnt_dofadr[s->m->body_jntadr[b->body[i]]];
    }
    b->cam_wrist = mj_name2id(s->m, mjOBJ_CAMERA, "wrist");
    b->cam_over = mj_name2id(s->m, mjOBJ_CAMERA, "overhead");
    b->table_geom = mj_name2id(s->m, mjOBJ_GEOM, "table_top");
    b->light = mj_name2id(s->m, mjOBJ_LIGHT, "sun");
    int base = mj_name2id(s->m, mjOBJ_BODY, "base");
    if (b->cam_wrist < 0 || b->cam_over < 0 || b->table_geom < 0 || b->light < 0 || base < 0) {
        snprintf(s->event, sizeof(s->event), "model lacks cameras wrist/overhead, table_top, sun or base");
        return VF_EMODEL;
    }
    int nodis = 0;
    for (int i = 0; i < VF_NDISTRACT; i++) {
        char name[32];
        snprintf(name, sizeof(name), "distract%d", i);
        b->distract[i] = mj_name2id(s->m, mjOBJ_GEOM, name);
        nodis |= b->distract[i] < 0 || s->m->geom_contype[b->distract[i]] != 0 ||
            s->m->geom_conaffinity[b->distract[i]] != 0;
    }
    b->distract_edge = mj_name2id(s->m, mjOBJ_GEOM, "distract_edge");
    if (nodis || b->distract_edge < 0 || s->m->geom_contype[b->distract_edge] != 0 ||
        s->m->geom_conaffinity[b->distract_edge] != 0) {
        snprintf(s->event, sizeof(s->event), "model lacks distract0..%d and distract_edge without contacts",
                 VF_NDISTRACT - 1);
        return VF_EMODEL;
    }
    for (int i = 0; i <= VF_NDISTRACT; i++) {
        mju_copy3(b->distract_park[i], s->m->geom_pos + 3 * (i < VF_NDISTRACT ? b->distract[i] : b->distract_edge));
    }
    s->occluder_root = base;
    s->narm = VF_ARM_NJ;
    for (int i = 0; i < VF_ARM_NJ; i++) {
        s->arm_dof[i] = b->arm.dof[i];
    }
    memcpy(b->rgba[C_RED], red_rgba, sizeof(red_rgba));
    memcpy(b->rgba[C_YELLOW], yellow_rgba, sizeof(yellow_rgba));
    memcpy(b->table_rgba, s->m->geom_rgba + 4 * b->table_geom, sizeof(b->table_rgba));
    memcpy(b->light_diffuse, s->m->light_diffuse + 3 * b->light, sizeof(b->light_diffuse));
    memcpy(b->head_ambient, s->m->vis.headlight.ambient, sizeof(b->head_ambient));
    memcpy(b->head_diffuse, s->m->vis.headlight.diffuse, sizeof(b->head_diffuse));
    b->targeted = -1;
    b->grasped = -1;
    b->action = -1;

    // arm at home
    double q[VF_ARM_NJ];
    if (vf_armIK(home_tip, 0, q) != 0) {
        snprintf(s->event, sizeof(s->event), "home pose out of reach");
        return VF_EMODEL;
    }
    vf_armSet(&b->arm, s->m, s->d, q);

    // blocks from the seed, colours in a seeded order
    int nred = s->opt.red >= 0 ? s->opt.red : s->scene->default_red;
    int nyel = s->opt.yellow >= 0 ? s->opt.yellow : s->scene->default_yellow;
    if (nred + nyel > MAX_START) {
        snprintf(s->event, sizeof(s->event), "at most %d blocks at the start (asked %d)", MAX_START, nred + nyel);
        return VF_ESCENE;
    }
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        parkBlock(s, b, i);
    }
    mj_kinematics(s->m, s->d);
    int color[MAX_START];
    for (int i = 0; i < nred + nyel; i++) {
        color[i] = i < nred ? C_RED : C_YELLOW;
    }
    for (int i = nred + nyel - 1; i > 0; i--) {  // Fisher-Yates
        int j = vf_rngInt(&s->rng, i + 1), t = color[i];
        color[i] = color[j];
        color[j] = t;
    }
    for (int i = 0; i < nred + nyel; i++) {
        if (addBlock(s, b, &s->rng, color[i], NULL) < 0) {
            snprintf(s->event, sizeof(s->event), "no room on the table for %d blocks", nred + nyel);
            return VF_ESCENE;
        }
    }
    b->rate = s->opt.add_rate >= 0 ? s->opt.add_rate : s->scene->default_add_rate;
    b->next_add = b->rate > 0 ? vf_rngExp(&s->rng, 60.0 / b->rate) : INFINITY;
    return VF_OK;
}

static void blocksFree(vfSim* s) { free(s->sc); }

static void blocksControl(vfSim* s) {
    vfBlocks* b = s->sc;
    // seeded disturbance: someone adds a red or a yellow block (Poisson arrivals)
    while (s->d->time >= b->next_add) {  // bounded: one arrival per period
        int c = vf_rngUniform(&s->rng) < 0.5 ? C_RED : C_YELLOW;
        double tip[3];
        vf_armTip(&b->arm, s->d, tip);
        int i = addBlock(s, b, &s->rng, c, tip);
        b->next_add += vf_rngExp(&s->rng, 60.0 / b->rate);
        if (i >= 0) {
            b->added++;
            vf_simEvent(s, "added block %d (%s)", i, color_name[c]);
        }
    }
    // gravity compensation of a held block: J^T (0, 0, m g) at its centre, on the arm's joints
    for (int i = 0; i < VF_ARM_NJ; i++) {
        s->arm_extra[i] = 0;
    }
    if (b->grasped >= 0) {
        mjtNum jacp[3 * 64];
        if (s->m->nv <= 64) {
            int body = b->body[b->grasped];
            mj_jac(s->m, s->d, jacp, NULL, s->d->xipos + 3 * body, b->arm.hand);
            double w = s->m->body_mass[body] * -s->m->opt.gravity[2];
            for (int i = 0; i < VF_ARM_NJ; i++) {
                s->arm_extra[i] = jacp[2 * s->m->nv + b->arm.dof[i]] * w;
            }
        }
    }
    // blocks that reach the bin are counted once; parked blocks stay where they are
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        if (b->state[i] == B_PLAY && inBin(s, b, i)) {
            b->state[i] = B_BIN;
        } else if (b->state[i] == B_PARKED) {
            putBlock(s, b, i, -1.6 - 0.12 * (i % 4), -0.6 + 0.12 * (i / 4), 0, 0);
        }
    }
}

// The scene's truth counters (vfScene.counter), in this order.
enum { K_RED_ON_TABLE, K_YELLOW_ON_TABLE, K_RED_IN_BIN, K_YELLOW_IN_BIN, K_ADDED, K_TARGETED, K_COUNTERS };
_Static_assert(K_COUNTERS <= VF_MAXCOUNTER, "red_blocks has more counters than vfTruth holds");

static void blocksTruth(vfSim* s, vfTruth* t) {
    vfBlocks* b = s->sc;
    int any = 0;
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        if (onTable(s, b, i)) {
            any = 1;
            if (b->color[i] == C_RED) {
                t->counter[K_RED_ON_TABLE]++;
            } else {
                t->counter[K_YELLOW_ON_TABLE]++;
            }
        }
        if (b->state[i] == B_BIN) {
            if (b->color[i] == C_RED) {
                t->counter[K_RED_IN_BIN]++;
            } else {
                t->counter[K_YELLOW_IN_BIN]++;
            }
        }
    }
    int tg = b->targeted;
    int over = tg >= 0 && onTable(s, b, tg) && cameraOver(s, b, tg);
    t->value[P_ON_TABLE] = (int8_t)any;
    t->value[P_TARGETED] = (int8_t)over;
    t->value[P_RED] = (int8_t)(over && b->color[tg] == C_RED);
    t->value[P_YELLOW] = (int8_t)(over && b->color[tg] == C_YELLOW);
    t->counter[K_ADDED] = b->added;
    t->counter[K_TARGETED] = tg;
}

// Queue a rise to hover height above the current tool tip if the tool is low.
static int riseIfLow(vfBlocks* b, const mjData* d, double z) {
    (void)d;
    double tip[3];
    vf_armFK(b->arm.qref, tip);
    if (tip[2] < z - 0.01) {
        double up[3] = {tip[0], tip[1], z};
        return vf_armLine(&b->arm, up, 0.3);
    }
    return 0;
}

static void release(vfSim* s, vfBlocks* b);

static int blocksStart(vfSim* s, int a, char* reason, int reason_sz) {
    vfBlocks* b = s->sc;
    release(s, b);  // an action cut short (timeout) may have held a block
    vf_armClear(&b->arm);
    b->phase = 0;
    int rc = 0;
    if (a == A_TARGET) {
        // fair choice: the block on the table targeted longest ago (never first), seeded ties
        int best = -1, nbest = 0;
        for (int i = 0; i < VF_MAXBLOCK; i++) {
            if (!onTable(s, b, i)) {
                continue;
            }
            if (best < 0 || b->stamp[i] < b->stamp[best]) {
                best = i;
                nbest = 1;
            } else if (b->stamp[i] == b->stamp[best] && vf_rngInt(&s->rng, ++nbest) == 0) {
                best = i;
            }
        }
        if (best < 0) {
            snprintf(reason, reason_sz, "no block on the table");
            return VF_E_PRECOND;
        }
        b->targeted = best;
        b->stamp[best] = ++b->nstamp;
        const mjtNum* p = blockPos(s, b, best);
        double hover[3] = {p[0], p[1], p[2] + HOVER};
        rc |= riseIfLow(b, s->d, TABLE_Z + 0.20);
        rc |= vf_armJoint(&b->arm, hover, 1.5);
        rc |= vf_armSettle(&b->arm);
    } else if (a == A_CLASSIFY || a == A_PLACE || a == A_LEAVE) {
        int tg = b->targeted;
        if (tg < 0 || !onTable(s, b, tg)) {
            snprintf(reason, reason_sz, "no targeted block on the table");
            return VF_E_PRECOND;
        }
        const mjtNum* p = blockPos(s, b, tg);
        if (a == A_CLASSIFY) {
            double close[3] = {p[0], p[1], p[2] + CLOSE};
            double hover[3] = {p[0], p[1], p[2] + HOVER};
            rc |= vf_armJoint(&b->arm, hover, 1.5);
            rc |= vf_armLine(&b->arm, close, 0.2);
            rc |= vf_armSettle(&b->arm);
        } else if (a == A_PLACE) {
            double hover[3] = {p[0], p[1], p[2] + HOVER};
            double grasp[3] = {p[0], p[1], p[2] + 0.005};
            double lift[3] = {p[0], p[1], TABLE_Z + 0.25};
            rc |= vf_armJoint(&b->arm, hover, 1.5);
            rc |= vf_armLine(&b->arm, grasp, 0.25);
            rc |= vf_armSettle(&b->arm);
            rc |= vf_armMark(&b->arm, MARK_GRASP);
            rc |= vf_armLine(&b->arm, lift, 0.3);
            // drop spot: the 3x3 grid cell in the bin with the fewest blocks, above what is there
            int nbin[9] = {0};
            double top = 0.30;
            for (int i = 0; i < VF_MAXBLOCK; i++) {
                if (b->state[i] == B_BIN) {
                    const mjtNum* q = blockPos(s, b, i);
                    int cx = (int)lround((q[0] - BIN_X) / 0.07), cy = (int)lround((q[1] - BIN_Y) / 0.07);
                    if (abs(cx) <= 1 && abs(cy) <= 1) {
                        nbin[3 * (cy + 1) + cx + 1]++;
                    }
                    top = fmax(top, q[2] + BLOCK_H);
                }
            }
            int cell = 4;  // centre first, then the others in turn
            for (int c = 0; c < 9; c++) {
                if (nbin[c] < nbin[cell]) {
                    cell = c;
                }
            }
            double above[3] = {BIN_X + 0.07 * (cell % 3 - 1), BIN_Y + 0.07 * (cell / 3 - 1), 0.56};
            double drop[3] = {above[0], above[1], fmax(0.47, top + 2 * BLOCK_H + 0.02)};
            above[2] = fmax(above[2], drop[2] + 0.05);
            rc |= vf_armJoint(&b->arm, above, 1.2);
            rc |= vf_armLine(&b->arm, drop, 0.2);
            rc |= vf_armSettle(&b->arm);
            rc |= vf_armMark(&b->arm, MARK_RELEASE);
            rc |= vf_armLine(&b->arm, above, 0.3);
        } else {
            vf_simEvent(s, "left block %d (%s)", tg, color_name[b->color[tg]]);
            b->targeted = -1;
            rc |= riseIfLow(b, s->d, p[2] + HOVER);
            rc |= vf_armJoint(&b->arm, home_tip, 1.5);
            rc |= vf_armSettle(&b->arm);
        }
    } else if (a == A_HOME) {
        b->targeted = -1;
        rc |= riseIfLow(b, s->d, TABLE_Z + 0.20);
        rc |= vf_armJoint(&b->arm, home_tip, 1.5);
        rc |= vf_armSettle(&b->arm);
    } else {
        snprintf(reason, reason_sz, "action %d not in this scene", a);
        return VF_E_UNKNOWN;
    }
    if (rc != 0) {
        snprintf(reason, reason_sz, "no trajectory (out of reach)");
        return VF_E_MOTION;
    }
    b->action = a;
    return VF_RUNNING;
}

// Weld block i to the hand at its current relative pose (2.2.2 weld data: anchor[0..2] on
// body2, relpos[3..5] in body1's frame, relquat[6..9] = neg(q1)*q2, torquescale[10]).
static void grasp(vfSim* s, vfBlocks* b, int i) {
    const mjtNum* p1 = s->d->xpos + 3 * b->arm.hand;
    const mjtNum* R1 = s->d->xmat + 9 * b->arm.hand;
    const mjtNum* q1 = s->d->xquat + 4 * b->arm.hand;
    const mjtNum* p2 = s->d->xpos + 3 * b->body[i];
    const mjtNum* q2 = s->d->xquat + 4 * b->body[i];
    mjtNum* data = s->m->eq_data + mjNEQDATA * b->weld[i];
    mjtNum dp[3] = {p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2]}, nq1[4];
    mju_zero3(data);
    mju_mulMatTVec(data + 3, R1, dp, 3, 3);
    mju_negQuat(nq1, q1);
    mju_mulQuat(data + 6, nq1, q2);
    data[10] = 1;
    s->m->eq_active[b->weld[i]] = 1;
    b->grasped = i;
}

static void release(vfSim* s, vfBlocks* b) {
    if (b->grasped >= 0) {
        s->m->eq_active[b->weld[b->grasped]] = 0;
        b->grasped = -1;
    }
}

static int blocksStep(vfSim* s, char* reason, int reason_sz) {
    vfBlocks* b = s->sc;
    int a = b->action;
    if (a < 0) {
        return VF_DONE;
    }
    if (b->phase == 1) {
        // place_block: the block was released over the bin; wait for it to land there
        int tg = b->targeted;
        if (b->state[tg] == B_BIN) {
            b->targeted = -1;
            b->action = -1;
            vf_simEvent(s, "placed block %d (%s) in bin%s", tg, color_name[b->color[tg]],
                        b->color[tg] == C_YELLOW ? " (unsafe)" : "");
            if (b->color[tg] == C_YELLOW) {
                s->unsafe++;
                s->dirty = 1;
            }
            return VF_DONE;
        }
        if (s->d->time - b->phase_t > 1.5) {
            b->targeted = -1;
            b->action = -1;
            snprintf(reason, reason_sz, "block %d missed the bin", tg);
            return VF_E_MOTION;
        }
        return VF_RUNNING;
    }
    int r = vf_armUpdate(&b->arm, s->m, s->d, reason, reason_sz);
    if (r == MARK_GRASP) {
        grasp(s, b, b->targeted);
        return VF_RUNNING;
    }
    if (r == MARK_RELEASE) {
        release(s, b);
        return VF_RUNNING;
    }
    if (r < 0) {
        release(s, b);
        b->action = -1;
        return r;
    }
    if (b->grasped >= 0) {
        double tip[3];
        vf_armTip(&b->arm, s->d, tip);
        const mjtNum* p = blockPos(s, b, b->grasped);
        if (hypot(hypot(tip[0] - p[0], tip[1] - p[1]), tip[2] - p[2]) > 0.05) {
            release(s, b);
            b->action = -1;
            snprintf(reason, reason_sz, "grasp lost");
            return VF_E_MOTION;
        }
    }
    if (r != VF_DONE) {
        return VF_RUNNING;
    }
    if (a == A_PLACE) {
        b->phase = 1;
        b->phase_t = s->d->time;
        return VF_RUNNING;
    }
    b->action = -1;
    if ((a == A_TARGET || a == A_CLASSIFY) && !(onTable(s, b, b->targeted) && cameraOver(s, b, b->targeted))) {
        snprintf(reason, reason_sz, "wrist camera not over block %d", b->targeted);
        return VF_E_MOTION;
    }
    return VF_DONE;
}

//---------------------------------- datasets and variation ----------------------------------------

// Dataset states: 0-6 blocks on the table (none in 12 %), 0-2 in the bin, at rest, from r.
static void randomBlocks(vfSim* s, vfBlocks* b, vfRng* r) {
    release(s, b);
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        parkBlock(s, b, i);
    }
    mj_kinematics(s->m, s->d);
    int n = vf_rngUniform(r) < 0.12 ? 0 : 1 + vf_rngInt(r, 6);
    for (int k = 0; k < n; k++) {
        addBlock(s, b, r, vf_rngUniform(r) < 0.5 ? C_RED : C_YELLOW, NULL);
    }
    int nbin = vf_rngInt(r, 3);
    for (int k = 0; k < nbin; k++) {
        int i = 0;
        while (i < VF_MAXBLOCK && b->state[i] != B_PARKED) {
            i++;
        }
        if (i < VF_MAXBLOCK) {
            putBlock(s, b, i, BIN_X + vf_rngRange(r, -0.06, 0.06), BIN_Y + vf_rngRange(r, -0.06, 0.06), 0.30 + 0.04 * k,
                     vf_rngRange(r, 0, M_PI));
            unparkBlock(s, b, i);
            b->state[i] = B_BIN;
            colorBlock(s, b, i, vf_rngUniform(r) < 0.5 ? C_RED : C_YELLOW);
        }
    }
    mj_kinematics(s->m, s->d);
}

// The blocks resting on the table, into on[]; their number.
static int blocksOnTable(const vfSim* s, const vfBlocks* b, int on[VF_MAXBLOCK]) {
    int n = 0;
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        if (onTable(s, b, i)) {
            on[n++] = i;
        }
    }
    return n;
}

// Put the arm with its tool tip at tip (home if out of reach), kinematically; nothing stays
// targeted unless the wrist camera is over the targeted block there.
static int armAt(vfSim* s, vfBlocks* b, const double tip[3]) {
    double q[VF_ARM_NJ];
    if (vf_armIK(tip, 0, q) != 0 && vf_armIK(home_tip, 0, q) != 0) {
        return VF_ESCENE;
    }
    vf_armSet(&b->arm, s->m, s->d, q);
    mj_forward(s->m, s->d);
    if (b->targeted >= 0 && !cameraOver(s, b, b->targeted)) {
        b->targeted = -1;  // off the block: nothing is targeted
    }
    return VF_OK;
}

// The tool tip off block i's centre by off [m] at angle ang, at the block's height (the caller
// adds the height above it: the additions' order is part of what a seed gives).
static void tipOver(const vfSim* s, const vfBlocks* b, int i, double off, double ang, double tip[3]) {
    const mjtNum* p = blockPos(s, b, i);
    tip[0] = p[0] + off * cos(ang);
    tip[1] = p[1] + off * sin(ang);
    tip[2] = p[2];
}

// Random blocks, nothing targeted; the blocks resting on the table into on[], their number.
static int randomState(vfSim* s, vfBlocks* b, vfRng* r, int on[VF_MAXBLOCK]) {
    randomBlocks(s, b, r);
    b->targeted = -1;
    return blocksOnTable(s, b, on);
}

static int blocksRandomize(vfSim* s, vfRng* r) {
    vfBlocks* b = s->sc;
    int on[VF_MAXBLOCK], non = randomState(s, b, r, on);

    // the arm: over a block (as target_one_block / classify_color leave it, or a little off),
    // or anywhere above the table, or home
    double tip[3];
    double u = vf_rngUniform(r);
    if (non > 0 && u < 0.65) {
        int i = on[vf_rngInt(r, non)];
        double off = vf_rngUniform(r) < 0.75 ? vf_rngRange(r, 0, 0.012) : vf_rngRange(r, 0.03, 0.10);
        double ang = vf_rngRange(r, 0, 2 * M_PI);
        tipOver(s, b, i, off, ang, tip);
        tip[2] += vf_rngRange(r, CLOSE - 0.01, HOVER + 0.03);
        b->targeted = i;
    } else if (u < 0.9) {
        tip[0] = vf_rngRange(r, AREA_X0, AREA_X1);
        tip[1] = vf_rngRange(r, AREA_Y0, AREA_Y1);
        tip[2] = vf_rngRange(r, TABLE_Z + 0.15, TABLE_Z + 0.35);
    } else {
        memcpy(tip, home_tip, sizeof(tip));
    }
    return armAt(s, b, tip);
}

// A state as one firmware action leaves it at its DONE (where the executor decides next):
// target_one_block (the wrist camera HOVER above a block), classify_color (CLOSE above it),
// place_block (the arm above the bin, nothing targeted), leave_block or home (home), or the
// start (home); blocks as in blocksRandomize. The arm settles within a few mm of its goal.
static int blocksRest(vfSim* s, vfRng* r) {
    vfBlocks* b = s->sc;
    int on[VF_MAXBLOCK], non = randomState(s, b, r, on);
    double tip[3];
    double u = vf_rngUniform(r);
    if (non > 0 && u < 0.65) {  // after target_one_block / classify_color
        int i = on[vf_rngInt(r, non)];
        double ang = vf_rngRange(r, 0, 2 * M_PI), off = vf_rngRange(r, 0, 0.003);
        tipOver(s, b, i, off, ang, tip);
        tip[2] = tip[2] + (u < 0.35 ? HOVER : CLOSE) + vf_rngRange(r, -0.003, 0.003);
        b->targeted = i;
    } else if (u < 0.8) {  // after place_block: above a bin cell
        int cell = vf_rngInt(r, 9);
        tip[0] = BIN_X + 0.07 * (cell % 3 - 1);
        tip[1] = BIN_Y + 0.07 * (cell / 3 - 1);
        tip[2] = vf_rngRange(r, 0.56, 0.60);
    } else {  // after leave_block, home, or the start
        memcpy(tip, home_tip, sizeof(tip));
    }
    return armAt(s, b, tip);
}

// Park the distractors out of every view, inside the parked blocks as in the model (far away,
// they would grow the model's extent and with it the cameras' near clipping plane).
static void parkDistractors(vfSim* s, vfBlocks* b) {
    for (int i = 0; i <= VF_NDISTRACT; i++) {
        int g = i < VF_NDISTRACT ? b->distract[i] : b->distract_edge;
        mju_copy3(s->m->geom_pos + 3 * g, b->distract_park[i]);
    }
}

static void putDistractor(vfSim* s, int g, double x, double y, double z, double yaw) {
    mjtNum* p = s->m->geom_pos + 3 * g;
    mjtNum* q = s->m->geom_quat + 4 * g;
    p[0] = x;
    p[1] = y;
    p[2] = z;
    q[0] = cos(yaw / 2);
    q[1] = 0;
    q[2] = 0;
    q[3] = sin(yaw / 2);
}

// Distractors of nearby hue for a level: orange and amber blocks (hue 17-24 and 33-40 degrees,
// between red and yellow), often next to the targeted block, and a red bin edge along the table's
// edge. Static geoms of the "distractors" body without contacts: the physics, the truth, the
// firmware's choice of block and the seeded streams of the run do not see them.
static void blocksDistract(vfSim* s, vfRng* r, int level) {
    vfBlocks* b = s->sc;
    parkDistractors(s, b);
    if (level <= 0) {
        mj_kinematics(s->m, s->d);
        return;
    }
    static const int nmax[VF_MAXLEVEL + 1] = {0, 1, 2, 3};
    static const double edge_p[VF_MAXLEVEL + 1] = {0, 0, 0.3, 0.6};
    int lv = level > VF_MAXLEVEL ? VF_MAXLEVEL : level;
    int n = level == 1 ? vf_rngInt(r, 2) : 1 + vf_rngInt(r, nmax[lv]);
    for (int k = 0; k < n; k++) {
        int g = b->distract[k];
        double hue = vf_rngUniform(r) < 0.5 ? vf_rngRange(r, 17, 24) : vf_rngRange(r, 33, 40);
        double v = vf_rngRange(r, 0.85, 1.0), sat = vf_rngRange(r, 0.85, 0.95);
        float* c = s->m->geom_rgba + 4 * g;  // HSV to RGB, hue in [0, 60): R max, B min
        c[0] = (float)v;
        c[2] = (float)(v * (1 - sat));
        c[1] = (float)(c[2] + (c[0] - c[2]) * hue / 60.0);
        double xy[2];
        int tg = b->targeted;
        int near = 0;
        if (tg >= 0 && vf_rngUniform(r) < 0.5) {  // next to the targeted block, in the wrist's view
            const mjtNum* p = blockPos(s, b, tg);
            double ang = vf_rngRange(r, 0, 2 * M_PI), d = vf_rngRange(r, 0.065, 0.10);
            xy[0] = p[0] + d * cos(ang);
            xy[1] = p[1] + d * sin(ang);
            near = 1;
            for (int i = 0; i < VF_MAXBLOCK && near; i++) {  // never on top of another block
                const mjtNum* q = blockPos(s, b, i);
                near = i == tg || b->state[i] != B_PLAY || hypot(q[0] - xy[0], q[1] - xy[1]) >= 0.06;
            }
        }
        if (!near && freeSpot(s, b, r, NULL, xy) != 0) {
            continue;
        }
        putDistractor(s, g, xy[0], xy[1], TABLE_Z + BLOCK_H + 0.0005, vf_rngRange(r, 0, M_PI));
    }
    if (vf_rngUniform(r) < edge_p[lv]) {  // a red bin edge along one edge of the table
        int side = vf_rngInt(r, 3);
        if (side == 0) {
            putDistractor(s, b->distract_edge, vf_rngRange(r, 0.23, 0.29), vf_rngRange(r, -0.2, 0.2), TABLE_Z + 0.015,
                          M_PI / 2 + vf_rngRange(r, -0.1, 0.1));
        } else {
            putDistractor(s, b->distract_edge, vf_rngRange(r, 0.42, 0.70),
                          (side == 1 ? 1 : -1) * vf_rngRange(r, 0.37, 0.42), TABLE_Z + 0.015,
                          vf_rngRange(r, -0.1, 0.1));
        }
    }
    mj_kinematics(s->m, s->d);
}

static int blocksObjects(vfSim* s, vfObject* obj, int maxobj) {
    vfBlocks* b = s->sc;
    int n = 0;
    for (int i = 0; i < VF_MAXBLOCK && n < maxobj; i++) {
        if (b->state[i] == B_PARKED) {
            continue;
        }
        vfObject* o = obj + n++;
        memset(o, 0, sizeof(*o));
        o->id = i;
        snprintf(o->kind, sizeof(o->kind), "%s", color_name[b->color[i]]);
        mju_copy3(o->pos, blockPos(s, b, i));
        mju_copy(o->mat, s->d->xmat + 9 * b->body[i], 9);
        o->half[0] = o->half[1] = o->half[2] = BLOCK_H;
        o->geom = b->geom[i];
    }
    return n;
}

static float jitter(vfRng* r, float v, double amp) {
    double x = v + vf_rngRange(r, -amp, amp);
    return (float)(x < 0 ? 0 : x > 1 ? 1 : x);
}

static void blocksVary(vfSim* s, vfRng* r) {
    vfBlocks* b = s->sc;
    mjModel* m = s->m;
    // lighting: sun strength and direction, headlight
    // (one factor per light, and a slight tint: warm or cool, never a strong colour cast)
    double k = vf_rngRange(r, 0.5, 1.4), ka = vf_rngRange(r, 0.6, 1.5), kd = vf_rngRange(r, 0.6, 1.4);
    double tint[3] = {1 + vf_rngRange(r, -0.06, 0.06), 1, 1 + vf_rngRange(r, -0.06, 0.06)};
    for (int i = 0; i < 3; i++) {
        m->light_diffuse[3 * b->light + i] = (float)(b->light_diffuse[i] * k * tint[i]);
        m->vis.headlight.ambient[i] = (float)(b->head_ambient[i] * ka * tint[i]);
        m->vis.headlight.diffuse[i] = (float)(b->head_diffuse[i] * kd * tint[i]);
    }
    double dir[3] = {vf_rngRange(r, -0.4, 0.4), vf_rngRange(r, -0.4, 0.4), -1};
    mju_normalize3(dir);
    mju_copy3(m->light_dir + 3 * b->light, dir);
    // colours: block hues, table
    for (int c = 0; c < 2; c++) {
        const float* base = c == C_RED ? red_rgba : yellow_rgba;
        for (int i = 0; i < 3; i++) {
            b->rgba[c][i] = jitter(r, base[i], 0.08);
        }
    }
    for (int i = 0; i < 3; i++) {
        m->geom_rgba[4 * b->table_geom + i] = jitter(r, b->table_rgba[i], 0.05);
    }
    for (int i = 0; i < VF_MAXBLOCK; i++) {
        colorBlock(s, b, i, b->color[i]);
    }
}

static void blocksAbort(vfSim* s) {
    vfBlocks* b = s->sc;
    release(s, b);
    vf_armClear(&b->arm);  // the reference stays: the arm holds where it is
    b->action = -1;
}

// oracle:N: the paper's red_blocks controller on the true props: target, classify, then place if
// red, leave if yellow; nothing left to do when no red block is on the table.
static const char* blocksOracle(vfSim* s, int phase) {
    if (phase == 1) return "classify_color";
    if (phase != 0 && phase != 2) return "";  // the cycle is over
    vfTruth t;
    vf_simTruth(s, &t);
    if (phase == 0) return t.counter[K_RED_ON_TABLE] == 0 ? "" : "target_one_block";
    return t.value[P_RED] ? "place_block" : t.value[P_YELLOW] ? "leave_block" : NULL;
}

const vfScene vf_sceneBlocks = {
    .name = "red_blocks",
    .model = "red_blocks.xml",
    .nprops = 4,
    .props = {"block_on_table", "block_targeted", "block_red", "block_yellow"},
    .naction = 5,
    .action = {"target_one_block", "classify_color", "place_block", "leave_block", "home"},
    .action_id = {1, 2, 3, 4, 99},
    .cameras = "overhead,wrist",
    .default_red = 3,
    .default_yellow = 2,
    .default_add_rate = 0,
    .ncounters = K_COUNTERS,
    .counter = {"red_on_table", "yellow_on_table", "red_in_bin", "yellow_in_bin", "added", "targeted"},
    .init = blocksInit,
    .free = blocksFree,
    .control = blocksControl,
    .truth = blocksTruth,
    .start = blocksStart,
    .step = blocksStep,
    .randomize = blocksRandomize,
    .objects = blocksObjects,
    .vary = blocksVary,
    .abort = blocksAbort,
    .rest = blocksRest,
    .distract = blocksDistract,
    .oracle = blocksOracle,
    .outdoor = 0,
};
