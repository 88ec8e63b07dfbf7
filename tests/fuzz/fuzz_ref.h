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

#endif  // VF_FUZZ_REF_H
