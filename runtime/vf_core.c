// vf_core.c: the table check and the step of docs/design.md section 5 (see vf_core.h).
#include "vf_core.h"

#include <stdio.h>
#include <string.h>

uint64_t vf_fnv1a64(const void* data, int n) {
    const unsigned char* p = (const unsigned char*)data;
    uint64_t h = 0xCBF29CE484222325ULL;
    for (int i = 0; i < n; i++) {  // bound: n
        h ^= p[i];
        h *= 0x100000001B3ULL;
    }
    return h;
}

uint64_t vf_schemaHash(const char* const* names, int n) {
    uint64_t h = 0xCBF29CE484222325ULL;
    for (int i = 0; i < n; i++) {  // bound: n <= VF_MAX_PROPS (checked by callers)
        if (i > 0) {
            h ^= (unsigned char)'\n';
            h *= 0x100000001B3ULL;
        }
        const unsigned char* p = (const unsigned char*)names[i];
        for (int k = 0; p[k] != 0 && k < 4096; k++) {  // bound: 4096 bytes per name
            h ^= p[k];
            h *= 0x100000001B3ULL;
        }
    }
    return h;
}

static uint64_t fnv_byte(uint64_t h, unsigned char b) { return (h ^ b) * 0x100000001B3ULL; }

uint64_t vf_calibDigest(double t, double f, const char* sha256) {
    _Static_assert(sizeof(double) == sizeof(uint64_t), "double must be IEEE-754 binary64");
    uint64_t h = 0xCBF29CE484222325ULL;
    const double th[2] = {t, f};
    for (int k = 0; k < 2; k++) {  // bound: 2 thresholds
        uint64_t bits;
        memcpy(&bits, &th[k], sizeof bits);
        for (int i = 7; i >= 0; i--) h = fnv_byte(h, (unsigned char)(bits >> (8 * i)));  // bound: 8 bytes, big-endian
    }
    for (int i = 0; sha256 && sha256[i] != 0 && i < 64; i++) h = fnv_byte(h, (unsigned char)sha256[i]);  // bound: 64
    return h;
}

static int hex64_or_empty(const char* s) {
    int n = 0;
    for (; s[n] != 0 && n <= 64; n++)  // bound: 65 bytes
        if (!((s[n] >= '0' && s[n] <= '9') || (s[n] >= 'a' && s[n] <= 'f'))) return 0;
    return n == 0 || n == 64;
}

#define NAME_BOUND 4096  // bytes of an action name compared (codegen: at most VFT_NAME_MAX - 1)

#define FAIL(code, ...)                                                                                                \
    do {                                                                                                               \
        if (err) snprintf(err, (size_t)errsz, __VA_ARGS__);                                                            \
        return -(code);                                                                                                \
    } while (0)

int vf_checkTable(const vfTable* t, char* err, int errsz) {
    if (err && errsz > 0) err[0] = 0;
    if (!t) FAIL(VF_EINDEX, "no table");
    if (t->format != VF_TABLE_FORMAT)
        FAIL(VF_EFORMAT, "table format %d, executor expects %d: regenerate the table", (int)t->format, VF_TABLE_FORMAT);
    if (t->nprops < 1 || t->nprops > VF_MAX_PROPS)
        FAIL(VF_ELIMIT, "nprops %d not in 1..%d", (int)t->nprops, VF_MAX_PROPS);
    if (t->nstates < 1 || t->nstates > VF_MAX_STATES)
        FAIL(VF_ELIMIT, "nstates %d not in 1..%d", (int)t->nstates, VF_MAX_STATES);
    if (t->nactions < 1 || t->nactions > VF_MAX_ACTIONS)
        FAIL(VF_ELIMIT, "nactions %d not in 1..%d", (int)t->nactions, VF_MAX_ACTIONS);
    if (t->nedges < 0 || t->nedges > VF_MAX_STATES * VF_MAX_EDGES) FAIL(VF_ELIMIT, "nedges %d", (int)t->nedges);
    if (t->ncubes < 0) FAIL(VF_ELIMIT, "ncubes %d", (int)t->ncubes);
    if (t->initial < 0 || t->initial >= t->nstates)
        FAIL(VF_EINDEX, "initial state %d of %d", (int)t->initial, (int)t->nstates);
    for (int i = 0; i < t->nprops; i++)  // bound: nprops <= VF_MAX_PROPS
        if (!t->props[i] || !t->props[i][0]) FAIL(VF_EINDEX, "prop %d has no name", i);
    uint64_t h = vf_schemaHash(t->props, t->nprops);
    if (h != t->schema)
        FAIL(VF_ESCHEMA, "schema hash 0x%016llx of the prop names differs from the table's 0x%016llx",
             (unsigned long long)h, (unsigned long long)t->schema);
    uint32_t all = t->nprops == 32 ? 0xFFFFFFFFu : ((1u << t->nprops) - 1u);
    if (t->actions[0].id != 0 || !t->actions[0].name || strcmp(t->actions[0].name, "noop") != 0)
        FAIL(VF_EINDEX, "action 0 is not noop");
    for (int a = 1; a < t->nactions; a++) {  // bound: nactions <= VF_MAX_ACTIONS
        const vfAction* x = &t->actions[a];
        if (x->id < 1 || x->id > 255 || x->timeout_ms < VF_TIMEOUT_MIN_MS || x->timeout_ms > VF_TIMEOUT_MAX_MS ||
            !x->name || !x->name[0])
            FAIL(VF_EINDEX, "action %d: id %d (1..255), timeout %d ms (%d..%d), a name", a, (int)x->id,
                 (int)x->timeout_ms, VF_TIMEOUT_MIN_MS, VF_TIMEOUT_MAX_MS);
        for (int b = 0; b < a; b++) {  // bound: a < VF_MAX_ACTIONS (noop included: its id 0, its name)
            if (t->actions[b].id == x->id) FAIL(VF_EDUP, "actions %d and %d share wire id %d", b, a, (int)x->id);
            if (strncmp(t->actions[b].name, x->name, NAME_BOUND) == 0)
                FAIL(VF_EDUP, "actions %d and %d share the name \"%.64s\"", b, a, x->name);
        }
    }
    int32_t next_edge = 0;
    for (int q = 0; q < t->nstates; q++) {  // bound: nstates <= VF_MAX_STATES
        const vfState* s = &t->states[q];
        if (s->nedges < 0 || s->nedges > VF_MAX_EDGES) FAIL(VF_ELIMIT, "state %s: %d edges", s->name, (int)s->nedges);
        if (s->edge0 != next_edge)
            FAIL(VF_EINDEX, "state %s: edges not contiguous (edge0 %d, expected %d)", s->name, (int)s->edge0,
                 (int)next_edge);
        next_edge += s->nedges;
        if (next_edge > t->nedges) FAIL(VF_EINDEX, "state %s: edges beyond the table", s->name);
        if (s->relevant & ~all)
            FAIL(VF_EMASK, "state %s: relevant mask 0x%x beyond nprops", s->name, (unsigned)s->relevant);
        if (s->critical & ~s->relevant)
            FAIL(VF_EMASK, "state %s: critical mask 0x%x outside R(q) 0x%x", s->name, (unsigned)s->critical,
                 (unsigned)s->relevant);
        for (int k = 0; k < s->nedges; k++) {  // bound: nedges <= VF_MAX_EDGES
            const vfEdge* e = &t->edges[s->edge0 + k];
            if (e->dst < 0 || e->dst >= t->nstates)
                FAIL(VF_EINDEX, "state %s edge %d: target %d", s->name, k, (int)e->dst);
            if (e->action < 0 || e->action >= t->nactions)
                FAIL(VF_EINDEX, "state %s edge %d: action %d", s->name, k, (int)e->action);
            // the edge's cubes lie in the table (written so that nothing can overflow)
            if (e->ncubes < 0 || e->ncubes > VF_MAX_CUBES || e->cube0 < 0 || e->cube0 > t->ncubes - e->ncubes)
                FAIL(VF_EINDEX, "state %s edge %d: cubes %d+%d of %d", s->name, k, (int)e->cube0, (int)e->ncubes,
                     (int)t->ncubes);
            for (int c = 0; c < e->ncubes; c++) {  // bound: ncubes <= VF_MAX_CUBES
                const vfCube* cb = &t->cubes[e->cube0 + c];
                if ((cb->value & ~cb->care) || (cb->care & ~s->relevant))
                    FAIL(VF_EMASK, "state %s edge %d cube %d: care 0x%x value 0x%x outside R(q) 0x%x", s->name, k, c,
                         (unsigned)cb->care, (unsigned)cb->value, (unsigned)s->relevant);
            }
        }
    }
    if (next_edge != t->nedges) FAIL(VF_EINDEX, "%d edges belong to no state", (int)(t->nedges - next_edge));
    // every comparison with NaN is false: NaN is refused with the out-of-range values
    if (!(t->p_t >= 0.0 && t->p_t <= 1.0 && t->p_f >= 0.0 && t->p_f <= 1.0))
        FAIL(VF_ELIMIT, "calibration p_t %g, p_f %g not in [0, 1]", t->p_t, t->p_f);
    if (!(t->p_eval >= 0.0 && t->p_eval <= 1.0)) FAIL(VF_ELIMIT, "p_eval %g not in [0, 1]", t->p_eval);
    if (t->budget < 1 || (t->on_budget != VF_ON_BUDGET_HALT && t->on_budget != VF_ON_BUDGET_WARN))
        FAIL(VF_EBUDGET, "budget %d (>= 1), on_budget %d (0 halt, 1 warn)", (int)t->budget, (int)t->on_budget);
    if (!(t->t >= 0.0 && t->t <= 1.0 && t->f >= 0.0 && t->f <= 1.0))
        FAIL(VF_ELIMIT, "thresholds t %g, f %g not in [0, 1]", t->t, t->f);
    // the drift monitor (vf_drift.h): increments finite (NaN fails every comparison), a hit raises
    // the statistic and a miss lowers it, a threshold > 0, effects within the props
    if (t->drift) {
        if (!(t->drift_h > 0.0 && t->drift_h <= VF_DRIFT_MAX) || !(t->drift_alpha > 0.0 && t->drift_alpha < 1.0) ||
            t->drift_horizon < 1 || (t->on_drift != VF_ON_DRIFT_HALT && t->on_drift != VF_ON_DRIFT_WARN))
            FAIL(VF_EDRIFT, "drift threshold %g, alpha %g, horizon %d, on_drift %d", t->drift_h, t->drift_alpha,
                 (int)t->drift_horizon, (int)t->on_drift);
        for (int i = 0; i < t->nprops; i++) {  // bound: nprops <= VF_MAX_PROPS
            const vfDriftProp* d = &t->drift[i];
            if (!(d->u_hit >= 0.0 && d->u_hit <= VF_DRIFT_MAX && d->u_miss <= 0.0 && d->u_miss >= -VF_DRIFT_MAX &&
                  d->e_hit >= 0.0 && d->e_hit <= VF_DRIFT_MAX && d->e_miss <= 0.0 && d->e_miss >= -VF_DRIFT_MAX))
                FAIL(VF_EDRIFT, "drift increments of prop %s: u %g/%g, e %g/%g", t->props[i], d->u_hit, d->u_miss,
                     d->e_hit, d->e_miss);
        }
    }
    if (t->effects) {
        for (int a = 0; a < t->nactions; a++) {  // bound: nactions <= VF_MAX_ACTIONS
            const vfEffect* x = &t->effects[a];
            if ((x->care & ~all) || (x->value & ~x->care))
                FAIL(VF_EDRIFT, "effect of action %s: care 0x%x value 0x%x beyond the props 0x%x", t->actions[a].name,
                     (unsigned)x->care, (unsigned)x->value, (unsigned)all);
        }
    }
    if (!t->calib_file || !t->calib_sha256 || !hex64_or_empty(t->calib_sha256))
        FAIL(VF_ECALIB, "calibration file sha256 is not 64 lowercase hex characters");
    uint64_t cd = vf_calibDigest(t->t, t->f, t->calib_sha256);
    if (cd != t->calib_digest)
        FAIL(VF_ECALIB,
             "calibration digest 0x%016llx of t %.17g, f %.17g and sha256 \"%s\" differs from the table's "
             "0x%016llx",
             (unsigned long long)cd, t->t, t->f, t->calib_sha256, (unsigned long long)t->calib_digest);
    return 0;
}

void vf_pack(const int8_t* values, int nprops, uint32_t* bits, uint32_t* unc) {
    uint32_t b = 0, u = 0;
    for (int i = 0; i < nprops && i < VF_MAX_PROPS; i++) {  // bound: VF_MAX_PROPS
        if (values[i] == VF_T)
            b |= 1u << i;
        else if (values[i] != VF_F)
            u |= 1u << i;
    }
    *bits = b;
    *unc = u;
}

void vf_step(const vfTable* t, int32_t q, uint32_t bits, uint32_t unc, vfDecision* out) {
    const vfState* s = &t->states[q];
    out->state_from = q;
    out->state_to = q;
    out->edge = -1;
    out->action = 0;
    if (unc & s->relevant) {  // sense: a relevant prop is uncertain
        out->kind = VF_UNC;
        return;
    }
    const vfEdge* e = &t->edges[s->edge0];
    for (int32_t k = 0; k < s->nedges; k++, e++) {  // decide: bound nedges <= VF_MAX_EDGES
        const vfCube* c = &t->cubes[e->cube0];
        for (int32_t i = 0; i < e->ncubes; i++, c++) {  // bound: ncubes <= VF_MAX_CUBES
            if ((bits & c->care) == c->value) {
                out->state_to = e->dst;
                out->edge = k;
                out->action = e->action;
                out->kind = VF_TAKE;
                return;
            }
        }
    }
    out->kind = VF_BLOCKED;
}
