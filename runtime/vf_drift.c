// vf_drift.c: the drift monitor (see vf_drift.h; Python reference core/drift.py).
#include "vf_drift.h"

#include <stdio.h>
#include <string.h>

void vfd_init(vfdMonitor* m) {
    memset(m, 0, sizeof *m);
    m->last_action = -1;
    m->last_prop = -1;
    m->prop = -1;
}

// One CUSUM step, capped at h; the monitor's reason is the first statistic to reach h.
static int step(vfdMonitor* m, const vfTable* t, double* s, double inc, int signal, int prop) {
    double v = *s + inc;
    if (v < 0.0) v = 0.0;
    if (v >= t->drift_h) {
        v = t->drift_h;
        if (!m->fired) {
            m->fired = 1;
            m->signal = (int8_t)signal;
            m->prop = prop;
            m->stat = *s + inc;
            m->at_obs = m->n_obs;
            *s = v;
            return 1;
        }
    }
    *s = v;
    return 0;
}

int vfd_observe(vfdMonitor* m, const vfTable* t, const int8_t* value) {
    if (!t->drift) return 0;
    int fired = 0;
    m->n_obs++;
    for (int i = 0; i < t->nprops; i++) {  // bound: nprops <= VF_MAX_PROPS
        const vfDriftProp* d = &t->drift[i];
        if (d->u_hit == 0.0 && d->u_miss == 0.0) continue;  // off for this prop
        int hit = value[i] == VF_U;
        if (hit) m->n_unc[i]++;
        fired |= step(m, t, &m->s_unc[i], hit ? d->u_hit : d->u_miss, VFD_UNC, i);
    }
    return fired;
}

int vfd_effect(vfdMonitor* m, const vfTable* t, int32_t a, const int8_t* value) {
    if (!t->drift || !t->effects || a <= 0 || a >= t->nactions) return 0;
    const vfEffect* x = &t->effects[a];
    int fired = 0;
    for (int i = 0; i < t->nprops; i++) {  // bound: nprops <= VF_MAX_PROPS
        const vfDriftProp* d = &t->drift[i];
        uint32_t bit = 1u << i;
        if (!(x->care & bit) || value[i] == VF_U || (d->e_hit == 0.0 && d->e_miss == 0.0)) continue;
        int want = (x->value & bit) ? VF_T : VF_F;
        int hit = value[i] != want;
        m->n_eff[i]++;
        m->effect_checks++;
        if (hit) {
            m->contra[i]++;
            m->contradictions++;
            m->last_action = a;
            m->last_prop = i;
        }
        fired |= step(m, t, &m->s_eff[i], hit ? d->e_hit : d->e_miss, VFD_EFFECT, i);
    }
    return fired;
}

const char* vfd_signalName(int signal) {
    static const char* const names[] = {"none", "uncertain_rate", "effect"};
    return signal >= 0 && signal <= VFD_EFFECT ? names[signal] : "?";
}

void vfd_why(const vfdMonitor* m, const vfTable* t, char* buf, int n) {
    if (n <= 0) return;
    if (!m->fired || m->prop < 0 || m->prop >= t->nprops) {
        buf[0] = 0;
        return;
    }
    snprintf(buf, (size_t)n, "drift: %s of %s (CUSUM %.1f >= %.1f)",
             m->signal == VFD_UNC ? "uncertain rate" : "effect contradictions", t->props[m->prop], m->stat, t->drift_h);
}
