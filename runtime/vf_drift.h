// vf_drift.h: the drift monitor (issue 24 item 2; docs/runtime.md "Drift monitor"). Prefix vfd_.
// Tests online, without ground truth, whether the props the executor decides on still look like
// the calibration the table was made with. Two signals per prop, each a one-sided Bernoulli CUSUM
// S = max(0, S + increment) with the table's increments (vfDriftProp):
//   - uncertain rate: on every decided-on, fresh props message, the prop's value is U (hit) or not;
//   - effect check: on the fresh look after an action's DONE, for each prop of the action's
//     effect (vfEffect) whose value is certain, it contradicts the effect (hit) or agrees.
// The monitor fires when one statistic reaches the table's drift_h: the first to do so (props in
// table order, the uncertain-rate signal before the effect check) is the reason. Constant memory
// (fixed arrays of VF_MAX_PROPS), no allocation, O(nprops) per message; the statistics are
// capped at drift_h, so they stay bounded. The Python reference is core/drift.py.
#ifndef VF_DRIFT_H
#define VF_DRIFT_H

#include <stdint.h>

#include "vf_core.h"

// Signals (exec_status_t.drift_signal).
#define VFD_NONE   0  // not fired
#define VFD_UNC    1  // a prop's uncertain rate is above its calibrated rate
#define VFD_EFFECT 2  // a prop's certain values contradict actions' effects more than perception's error rate

// The monitor's whole state (part of vfeExec, static storage).
typedef struct vfdMonitor_ {
    double s_unc[VF_MAX_PROPS];    // uncertain-rate statistic of each prop (0..drift_h)
    double s_eff[VF_MAX_PROPS];    // effect-check statistic of each prop (0..drift_h)
    int64_t n_obs;                 // messages observed (uncertain-rate observations of each monitored prop)
    int64_t n_unc[VF_MAX_PROPS];   // of those, with the prop U
    int64_t n_eff[VF_MAX_PROPS];   // effect checks of each prop (a certain value where an effect applies)
    int64_t contra[VF_MAX_PROPS];  // of those, contradictions
    int64_t effect_checks;         // effect checks, all props
    int64_t contradictions;        // contradictions, all props
    int32_t last_action;           // action of the last contradiction (index into actions; -1 none)
    int32_t last_prop;             // prop of the last contradiction (-1 none)
    int8_t fired;                  // 1 once a statistic reached drift_h (never 0 again until restart)
    int8_t signal;                 // VFD_* of the first statistic that reached drift_h
    int32_t prop;                  // its prop (-1 none)
    double stat;                   // its value when it fired
    int64_t at_obs;                // n_obs when it fired
} vfdMonitor;

// Initialise m (every statistic 0, nothing fired).
void vfd_init(vfdMonitor* m);

// A props message the executor decides on (fresh): update every prop's uncertain-rate statistic.
// No-op without the table's drift parameters. Returns 1 when the monitor fired on it, else 0.
// O(nprops).
int vfd_observe(vfdMonitor* m, const vfTable* t, const int8_t* value);

// The fresh look after action a's DONE (a: index into actions): check each certain prop of its
// effect (contradictions counted, the last named) and update the effect statistics. No-op without
// the table's effects or drift parameters. Returns 1 when the monitor fired on it, else 0.
// O(nprops).
int vfd_effect(vfdMonitor* m, const vfTable* t, int32_t a, const int8_t* value);

// Why the monitor fired, for status and log ("drift: uncertain rate of P (CUSUM 13.9 >= 13.8)"),
// truncated to n bytes, NUL-terminated; "" when it has not.
void vfd_why(const vfdMonitor* m, const vfTable* t, char* buf, int n);

// Name of a signal ("none", "uncertain_rate", "effect").
const char* vfd_signalName(int signal);

#endif  // VF_DRIFT_H
