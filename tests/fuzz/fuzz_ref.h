// fuzz_ref.h: the reference step of the harnesses, docs/design.md section 5 written out one literal
// at a time (UNC if a prop of R(q) is uncertain, else the first edge with a cube whose every
// literal holds, else BLOCKED), independent of vf_step's masks. values: VF_F/VF_T/VF_U per prop;
// all_u: every prop uncertain (stale props). Header-only, like fuzz_input.h.
#ifndef VF_FUZZ_REF_H
#define VF_FUZZ_REF_H

#include "vf_core.h"

static inline void ref_step(const vfTable* t, int32_t q, const int8_t* value, int all_u, vfDecision* d) {
    const vfState* s = &t->states[q];
    d->state_from = q;
    d->state_to = q;
    d->edge = -1;
    d->action = 0;
    for (int i = 0; i < t->nprops; i++) {
        if (((s->relevant >> i) & 1u) && (all_u || value[i] == VF_U)) {
            d->kind = VF_UNC;
            return;
        }
    }
    for (int k = 0; k < s->nedges; k++) {
        const vfEdge* e = &t->edges[s->edge0 + k];
        for (int c = 0; c < e->ncubes; c++) {
            const vfCube* cb = &t->cubes[e->cube0 + c];
            int holds = 1;
            for (int i = 0; i < t->nprops && holds; i++)
                if ((cb->care >> i) & 1u) holds = (value[i] == VF_T) == (int)((cb->value >> i) & 1u);
            if (holds) {
                d->state_to = e->dst;
                d->edge = k;
                d->action = e->action;
                d->kind = VF_TAKE;
                return;
            }
        }
    }
    d->kind = VF_BLOCKED;
}

static inline int same_decision(const vfDecision* a, const vfDecision* b) {
    return a->state_from == b->state_from && a->state_to == b->state_to && a->edge == b->edge &&
        a->action == b->action && a->kind == b->kind;
}

// The drift monitor (runtime/vf_drift.h, docs/runtime.md "Drift monitor") written out again:
// per prop an uncertain-rate and an effect-check CUSUM, max(0, S + increment) capped at drift_h;
// fired = the first statistic (props in order, uncertain rate first) to reach drift_h.
typedef struct refDrift_ {
    double su[VF_MAX_PROPS], se[VF_MAX_PROPS];
    int fired, signal, prop;
} refDrift;

static inline int ref_cusum(refDrift* r, const vfTable* t, double* s, double inc, int signal, int prop) {
    double v = *s + inc > 0.0 ? *s + inc : 0.0;
    int now = 0;
    if (v >= t->drift_h) {
        v = t->drift_h;
        if (!r->fired) {
            r->fired = 1;
            r->signal = signal;
            r->prop = prop;
            now = 1;
        }
    }
    *s = v;
    return now;
}

// One decided-on, fresh message (action: the action whose DONE came before it, 0 none); 1 if it fired.
static inline int ref_drift(refDrift* r, const vfTable* t, const int8_t* value, int32_t action) {
    if (!t->drift) return 0;
    int now = 0;
    for (int i = 0; i < t->nprops; i++) {
        const vfDriftProp* d = &t->drift[i];
        if (d->u_hit != 0.0 || d->u_miss != 0.0)
            now |= ref_cusum(r, t, &r->su[i], value[i] == VF_U ? d->u_hit : d->u_miss, 1, i);
    }
    if (action > 0 && t->effects) {
        const vfEffect* x = &t->effects[action];
        for (int i = 0; i < t->nprops; i++) {
            const vfDriftProp* d = &t->drift[i];
            if (!((x->care >> i) & 1u) || value[i] == VF_U || (d->e_hit == 0.0 && d->e_miss == 0.0)) continue;
            int contra = value[i] != (((x->value >> i) & 1u) ? VF_T : VF_F);
            now |= ref_cusum(r, t, &r->se[i], contra ? d->e_hit : d->e_miss, 2, i);
        }
    }
    return now;
}

#endif  // VF_FUZZ_REF_H
