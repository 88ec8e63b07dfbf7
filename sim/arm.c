// Arm kinematics and trajectories (see arm.h).

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "arm.h"

static const char* const joint_name[VF_ARM_NJ] = {"j0", "j1", "j2", "j3"};
static const char* const act_name[VF_ARM_NJ] = {"a0", "a1", "a2", "a3"};
static const double qmin[VF_ARM_NJ] = {-3.1, -2.2, -2.8, -3.0};  // joint ranges (the model's)
static const double qmax[VF_ARM_NJ] = {3.1, 2.2, 2.8, 3.0};

#define VF_SETTLE_Q   0.004  // settled: joint error below this [rad]
#define VF_SETTLE_V   0.05   // and joint speed below this [rad/s]
#define VF_SETTLE_MAX 2.0    // give up settling after this [s]

void vf_armFK(const double q[VF_ARM_NJ], double p[3]) {
    double a1 = q[1], a2 = q[1] + q[2], a3 = q[1] + q[2] + q[3];
    double r = VF_ARM_L1 * sin(a1) + VF_ARM_L2 * sin(a2) + VF_ARM_L3 * sin(a3);
    p[0] = r * cos(q[0]);
    p[1] = r * sin(q[0]);
    p[2] = VF_ARM_SHOULDER_Z + VF_ARM_L1 * cos(a1) + VF_ARM_L2 * cos(a2) + VF_ARM_L3 * cos(a3);
}

int vf_armIK(const double p[3], double near_yaw, double q[VF_ARM_NJ]) {
    (void)near_yaw;  // one yaw solution with r > 0; kept for a wider arm
    double r = sqrt(p[0] * p[0] + p[1] * p[1]);
    if (r < 0.05) {
        return -1;  // over the base: yaw singular
    }
    double dr = r, dz = p[2] + VF_ARM_L3 - VF_ARM_SHOULDER_Z;  // wrist relative to the shoulder
    double D = (dr * dr + dz * dz - VF_ARM_L1 * VF_ARM_L1 - VF_ARM_L2 * VF_ARM_L2) / (2 * VF_ARM_L1 * VF_ARM_L2);
    if (D > 1 || D < -1) {
        return -1;
    }
    q[0] = atan2(p[1], p[0]);
    q[2] = acos(D);
    q[1] = atan2(dr, dz) - atan2(VF_ARM_L2 * sin(q[2]), VF_ARM_L1 + VF_ARM_L2 * cos(q[2]));
    q[3] = M_PI - q[1] - q[2];
    for (int i = 0; i < VF_ARM_NJ; i++) {
        if (q[i] < qmin[i] || q[i] > qmax[i]) {
            return -1;
        }
    }
    return 0;
}

int vf_armInit(vfArm* a, const mjModel* m, char* err, int err_sz) {
    memset(a, 0, sizeof(*a));
    for (int i = 0; i < VF_ARM_NJ; i++) {
        int j = mj_name2id(m, mjOBJ_JOINT, joint_name[i]);
        int u = mj_name2id(m, mjOBJ_ACTUATOR, act_name[i]);
        if (j < 0 || u < 0 || m->jnt_type[j] != mjJNT_HINGE) {
            snprintf(err, err_sz, "model has no hinge %s with actuator %s", joint_name[i], act_name[i]);
            return VF_EMODEL;
        }
        a->qadr[i] = m->jnt_qposadr[j];
        a->dof[i] = m->jnt_dofadr[j];
        a->act[i] = u;
    }
    a->tip = mj_name2id(m, mjOBJ_SITE, "tip");
    a->hand = mj_name2id(m, mjOBJ_BODY, "hand");
    if (a->tip < 0 || a->hand < 0) {
        snprintf(err, err_sz, "model has no site 'tip' or body 'hand'");
        return VF_EMODEL;
    }

    // check the closed-form kinematics against MuJoCo's at a few poses
    mjData* d = mj_makeData(m);
    if (!d) {
        snprintf(err, err_sz, "mj_makeData failed");
        return VF_EMODEL;
    }
    static const double probe[3][VF_ARM_NJ] = {{0, 0, 0, 0}, {0.7, 0.4, 1.2, 1.1}, {-1.5, -0.3, 2.0, 1.4}};
    double worst = 0;
    for (int k = 0; k < 3; k++) {
        for (int i = 0; i < VF_ARM_NJ; i++) {
            d->qpos[a->qadr[i]] = probe[k][i];
        }
        mj_kinematics(m, d);
        double p[3];
        vf_armFK(probe[k], p);
        for (int i = 0; i < 3; i++) {
            worst = fmax(worst, fabs(p[i] - d->site_xpos[3 * a->tip + i]));
        }
    }
    mj_deleteData(d);
    if (worst > 1e-6) {
        snprintf(err, err_sz, "arm geometry differs from arm.h constants by %.4f m", worst);
        return VF_EMODEL;
    }
    return VF_OK;
}

void vf_armClear(vfArm* a) {
    a->nseg = 0;
    a->iseg = 0;
    a->started = 0;
}

static vfSeg* push(vfArm* a, vfSegKind kind) {
    if (a->nseg >= VF_ARM_MAXSEG) {
        return NULL;
    }
    vfSeg* s = a->seg + a->nseg++;
    memset(s, 0, sizeof(*s));
    s->kind = kind;
    return s;
}

int vf_armJoint(vfArm* a, const double p[3], double speed) {
    double q[VF_ARM_NJ];
    if (vf_armIK(p, 0, q) != 0) {
        return -1;
    }
    vfSeg* s = push(a, VF_SEG_JOINT);
    if (!s) {
        return -1;
    }
    memcpy(s->goal, p, sizeof(s->goal));
    s->speed = speed;
    return 0;
}

int vf_armLine(vfArm* a, const double p[3], double speed) {
    double q[VF_ARM_NJ];
    if (vf_armIK(p, 0, q) != 0) {
        return -1;
    }
    vfSeg* s = push(a, VF_SEG_LINE);
    if (!s) {
        return -1;
    }
    memcpy(s->goal, p, sizeof(s->goal));
    s->speed = speed;
    return 0;
}

int vf_armMark(vfArm* a, int tag) {
    vfSeg* s = push(a, VF_SEG_MARK);
    if (!s) {
        return -1;
    }
    s->tag = tag;
    return 0;
}

int vf_armSettle(vfArm* a) { return push(a, VF_SEG_SETTLE) ? 0 : -1; }

void vf_armSet(vfArm* a, const mjModel* m, mjData* d, const double q[VF_ARM_NJ]) {
    for (int i = 0; i < VF_ARM_NJ; i++) {
        d->qpos[a->qadr[i]] = q[i];
        d->qvel[a->dof[i]] = 0;
        d->ctrl[a->act[i]] = q[i];
        a->qref[i] = q[i];
    }
    (void)m;
}

void vf_armTip(const vfArm* a, const mjData* d, double p[3]) {
    for (int i = 0; i < 3; i++) {
        p[i] = d->site_xpos[3 * a->tip + i];
    }
}

// Min-jerk time scaling of s in [0, 1].
static double minJerk(double s) {
    s = s < 0 ? 0 : s > 1 ? 1 : s;
    return s * s * s * (10 - 15 * s + 6 * s * s);
}

int vf_armUpdate(vfArm* a, const mjModel* m, mjData* d, char* reason, int reason_sz) {
    (void)m;
    int rc = VF_RUNNING;
    if (a->iseg >= a->nseg) {
        rc = VF_DONE;
    } else {
        vfSeg* s = a->seg + a->iseg;
        double t = d->time;
        if (!a->started) {
            a->started = 1;
            a->t0 = t;
            if (s->kind == VF_SEG_JOINT) {
                memcpy(a->q0, a->qref, sizeof(a->q0));
                if (vf_armIK(s->goal, a->qref[0], a->q1) != 0) {
                    snprintf(reason, reason_sz, "goal (%.2f %.2f %.2f) out of reach", s->goal[0], s->goal[1],
                             s->goal[2]);
                    return VF_E_MOTION;
                }
                double dq = 0;
                for (int i = 0; i < VF_ARM_NJ; i++) {
                    dq = fmax(dq, fabs(a->q1[i] - a->q0[i]));
                }
                a->T = fmax(0.5, dq / s->speed);
            } else if (s->kind == VF_SEG_LINE) {
                vf_armFK(a->qref, a->p0);
                double dist =
                    sqrt(pow(s->goal[0] - a->p0[0], 2) + pow(s->goal[1] - a->p0[1], 2) + pow(s->goal[2] - a->p0[2], 2));
                a->T = fmax(0.3, dist / s->speed);
            } else if (s->kind == VF_SEG_MARK) {
                a->iseg++;
                a->started = 0;
                return s->tag;
            }
        }
        double u = minJerk((t - a->t0) / (a->T > 0 ? a->T : 1));
        if (s->kind == VF_SEG_JOINT) {
            for (int i = 0; i < VF_ARM_NJ; i++) {
                a->qref[i] = a->q0[i] + (a->q1[i] - a->q0[i]) * u;
            }
        } else if (s->kind == VF_SEG_LINE) {
            double p[3], q[VF_ARM_NJ];
            for (int i = 0; i < 3; i++) {
                p[i] = a->p0[i] + (s->goal[i] - a->p0[i]) * u;
            }
            if (vf_armIK(p, a->qref[0], q) != 0) {
                snprintf(reason, reason_sz, "line through (%.2f %.2f %.2f) out of reach", p[0], p[1], p[2]);
                return VF_E_MOTION;
            }
            memcpy(a->qref, q, sizeof(q));
        }
        if (s->kind == VF_SEG_SETTLE) {
            double eq = 0, ev = 0;
            for (int i = 0; i < VF_ARM_NJ; i++) {
                eq = fmax(eq, fabs(d->qpos[a->qadr[i]] - a->qref[i]));
                ev = fmax(ev, fabs(d->qvel[a->dof[i]]));
            }
            if (eq < VF_SETTLE_Q && ev < VF_SETTLE_V) {
                a->iseg++;
                a->started = 0;
            } else if (t - a->t0 > VF_SETTLE_MAX) {
                snprintf(reason, reason_sz, "arm did not settle (error %.3f rad)", eq);
                return VF_E_MOTION;
            }
        } else if (t - a->t0 >= a->T) {
            a->iseg++;
            a->started = 0;
        }
    }
    for (int i = 0; i < VF_ARM_NJ; i++) {
        d->ctrl[a->act[i]] = a->qref[i];
    }
    return rc;
}
