// eva_driver.c: the entry point of Frama-C's EVA analysis of the executor core (issue 16,
// synth/verify/framac.py). It feeds vf_checkTable, vf_step and vfe_onProps every input the
// program can meet, for the one generated table it is compiled with (gen/<task>/vf_table.c):
//   - vf_step: any state index the checker accepts (0..nstates-1), any bits and unc masks;
//   - vfe_onProps: an executor initialised by vfe_init with any configuration vf-exec's command
//     line accepts (vf_main.c's ranges), in any controller state, with a command running or not,
//     after any accepted props seq and capture times; and a props message of arbitrary bytes
//     (every field, NaN scores and nprops out of range included);
//   - the clocks: any time in [0, VF_CLOCK_MAX_US = 2^62] us (146 000 years), the one assumption on
//     the platform, which vf-exec enforces (vf_main.c: --clock-offset-us and every clock reading).
// No alarm from EVA means no runtime error (out-of-bounds access, overflow, invalid pointer,
// uninitialised read, NaN where not allowed) is possible in these functions for this table.
#include "__fc_builtin.h"
#include "vf_exec.h"
#include "vf_table.h"

#define CLOCK_MAX VF_CLOCK_MAX_US

static vfeExec E;

static vfeTime any_time(void) {
    vfeTime t;
    t.real_us = Frama_C_long_long_interval(0, CLOCK_MAX);
    t.mono_us = Frama_C_long_long_interval(0, CLOCK_MAX);
    return t;
}

int main(void) {
    char err[256];
    if (vf_checkTable(&vf_table, err, (int)sizeof err) < 0) return 1;

    // One case per state (EVA's values are not relational: merged states would pair one state's
    // edge0 with another's nedges); together they are every state the checker accepts.
    vfDecision d;
    int32_t q = Frama_C_int_interval(0, vf_table.nstates - 1);
    //@ split q;
    vf_step(&vf_table, q, Frama_C_unsigned_int_interval(0, 0xFFFFFFFFu), Frama_C_unsigned_int_interval(0, 0xFFFFFFFFu),
            &d);

    vfeConfig cfg;
    Frama_C_make_unknown((char*)&cfg, sizeof cfg);                   // any value in a field not constrained below
    cfg.stale_us = Frama_C_long_long_interval(1, 600000) * 1000;     // --stale-ms 1..600000
    cfg.max_skew_us = Frama_C_long_long_interval(0, 600000) * 1000;  // --max-skew-ms 0..600000
    cfg.action_timeout_ms = Frama_C_int_interval(0, 3600000);        // --action-timeout-ms
    cfg.p_min = Frama_C_nondet(0, 1) ? -1.0 : Frama_C_double_interval(0.0, 1.0);  // --p-min or the table's
    cfg.allow_unverified = Frama_C_int_interval(0, 1);
    // vfe_init sets E.table exactly when it returns 0; EVA's merged return states lose that link
    if (vfe_init(&E, &vf_table, &cfg, any_time(), err, (int)sizeof err) < 0 || E.table != &vf_table) return 1;

    // any reachable executor state (counters from start: one message after init)
    E.state = q;  // still split: one case per state
    E.have_seq = Frama_C_int_interval(0, 1);
    E.last_seq = Frama_C_long_long_interval(0, CLOCK_MAX);
    E.last_utime = Frama_C_long_long_interval(0, CLOCK_MAX);
    E.done_utime = Frama_C_long_long_interval(0, CLOCK_MAX);
    E.cmd_action = Frama_C_int_interval(0, vf_table.nactions - 1);
    E.cmd_seq = Frama_C_long_long_interval(0, CLOCK_MAX);
    E.dec_seq = Frama_C_long_long_interval(0, CLOCK_MAX);
    E.n.n_certain = Frama_C_long_long_interval(0, CLOCK_MAX);
    // N_crit: at most the budget with halt (the executor never goes beyond it), any with warn
    E.n.n_crit = Frama_C_long_long_interval(0, vf_table.on_budget == VF_ON_BUDGET_WARN ? CLOCK_MAX : vf_table.budget);
    E.halted = (int8_t)Frama_C_int_interval(0, 1);
    E.beyond = (int8_t)Frama_C_int_interval(0, 1);
    if (Frama_C_nondet(0, 1)) E.fault[0] = 'x';

    vfeProps p;
    Frama_C_make_unknown((char*)&p, sizeof p);
    vfeOut out;
    vfe_onProps(&E, &p, any_time(), &out);
    return 0;
}
