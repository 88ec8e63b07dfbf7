// vf_exec.c: the executor's state machine (see vf_exec.h, docs/design.md section 5).
#include "vf_exec.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static int running(const vfeExec* e) { return e->cmd_action > 0; }

// Set bits of x (the props of R(q)): a loop, not __builtin_popcount, for the bare-metal and
// Frama-C builds.
static int64_t popcount32(uint32_t x) {
    int64_t n = 0;
    for (; x; x &= x - 1u) n++;  // bounded: at most 32 iterations
    return n;
}

static int8_t mode_now(const vfeExec* e, vfeTime now) {
    if (e->fault[0]) return VFE_FAULT;
    if (e->halted) return VFE_BUDGET;
    if (e->drifted) return VFE_DRIFT;
    if (running(e) || e->arm_wait) return VFE_WAIT_ACTION;
    // STALE: nothing captured within stale_us, or nothing accepted within stale_us of the monotonic
    // clock (a wall clock stepped back, props from the future under max_skew 0: all rejected)
    if (e->last_utime == 0 || now.real_us - e->last_utime > e->cfg.stale_us ||
        now.mono_us - e->last_mono_us > e->cfg.stale_us)
        return VFE_STALE;
    return e->last_kind == VF_UNC ? VFE_UNC : VFE_RUN;
}

// Recompute the mode; count entries into STALE; report a change in out.
static void update_mode(vfeExec* e, vfeTime now, vfeOut* out) {
    int8_t m = mode_now(e, now);
    if (m != e->mode) {
        if (m == VFE_STALE) e->n.stale++;
        out->mode_changed = 1;
        e->mode = m;
    }
}

static void clear_out(const vfeExec* e, vfeOut* out) {
    memset(out, 0, sizeof *out);
    out->mode_before = e->mode;
}

int vfe_init(vfeExec* e, const vfTable* t, const vfeConfig* cfg, vfeTime now, char* err, int errsz) {
    memset(e, 0, sizeof *e);
    int rc = vf_checkTable(t, err, errsz);
    if (rc < 0) return rc;
    if (!t->verified && !cfg->allow_unverified) {
        if (err)
            snprintf(err, (size_t)errsz,
                     "table of task %s (IR %.12s) is UNVERIFIED: refusing it "
                     "(start with --allow-unverified to run it anyway)",
                     t->task, t->ir_hash);
        return -VF_EFORMAT;
    }
    if (cfg->stale_us <= 0 || cfg->max_skew_us < 0 || cfg->action_timeout_ms < 0 || !(cfg->p_min <= 1.0)) {
        if (err)
            snprintf(err, (size_t)errsz,
                     "bad configuration: stale %lld us, skew %lld us, action timeout %d ms, "
                     "p_min %g",
                     (long long)cfg->stale_us, (long long)cfg->max_skew_us, (int)cfg->action_timeout_ms, cfg->p_min);
        return -VF_ELIMIT;
    }
    e->table = t;
    e->cfg = *cfg;
    e->calib = cfg->calib_override ? cfg->calib_digest : t->calib_digest;
    // another calibration's props: the table's p_t, p_f do not describe them (0 unless --p-min)
    int other = cfg->calib_override && cfg->calib_digest != t->calib_digest;
    if (e->cfg.p_min < 0.0) e->cfg.p_min = t->has_calibration && !other ? t->p_eval : 0.0;
    e->state = t->initial;
    e->mode = cfg->wait_arm ? VFE_WAIT_ACTION : VFE_STALE;
    e->start_mono_us = now.mono_us;
    e->start_real_us = now.real_us;
    e->arm_wait = cfg->wait_arm ? 1 : 0;
    e->last_kind = -1;
    e->bound = 1.0;
    vfd_init(&e->drift);
    return 0;
}

static int reject(vfeExec* e, int reason, vfeOut* out, vfeTime now) {
    switch (reason) {
        case VFE_RSCHEMA: e->n.rej_schema++; break;
        case VFE_RDECODE: e->n.rej_decode++; break;
        case VFE_RVALUE: e->n.rej_value++; break;
        case VFE_RSEQ: e->n.rej_seq++; break;
        case VFE_RCALIB: e->n.rej_calib++; break;
        default: e->n.rej_old++; break;
    }
    update_mode(e, now, out);
    return -reason;
}

int vfe_onProps(vfeExec* e, const vfeProps* p, vfeTime now, vfeOut* out) {
    const vfTable* t = e->table;
    clear_out(e, out);
    e->undo.valid = 0;
    e->n.received++;
    // sense: validate
    if ((uint64_t)p->schema != t->schema || p->nprops != t->nprops) return reject(e, VFE_RSCHEMA, out, now);
    if ((uint64_t)p->calib != e->calib) return reject(e, VFE_RCALIB, out, now);  // other thresholds or calibration
    for (int i = 0; i < t->nprops; i++) {                                        // bound: nprops <= VF_MAX_PROPS
        if (p->value[i] != VF_F && p->value[i] != VF_T && p->value[i] != VF_U) return reject(e, VFE_RVALUE, out, now);
        if (!(p->score[i] >= 0.0f && p->score[i] <= 1.0f)) return reject(e, VFE_RVALUE, out, now);  // NaN too
    }
    if (p->seq <= 0 || p->utime <= 0 || (e->cfg.max_skew_us > 0 && p->utime > now.real_us + e->cfg.max_skew_us))
        return reject(e, VFE_RVALUE, out, now);
    if (e->have_seq && p->seq <= e->last_seq) {
        // A seq that goes back is a replay or a duplicate, except from a restarted publisher:
        // accepted only once the props are stale (nothing valid for stale_ms) and only with a
        // capture time newer than every one accepted so far, so no old message gets through.
        int stale_now = now.real_us - e->last_utime > e->cfg.stale_us;
        if (!stale_now || p->utime <= e->last_utime) return reject(e, VFE_RSEQ, out, now);
        e->n.restarts++;
    }
    e->have_seq = 1;
    e->last_seq = p->seq;
    if (e->fault[0] || e->halted || e->drifted || running(e) ||
        e->arm_wait) {  // only after DONE (the arm free) are props accepted again
        e->n.ignored++;
        if (p->utime > e->last_utime) e->last_utime = p->utime;
        e->last_mono_us = now.mono_us;
        update_mode(e, now, out);
        return VFE_IGNORED;
    }
    if (p->utime <= e->done_utime) return reject(e, VFE_ROLD, out, now);  // captured before DONE
    if (p->utime > e->last_utime) e->last_utime = p->utime;
    e->last_mono_us = now.mono_us;
    e->undo.state = e->state;  // what a failed send restores (vfe_sendFailed)
    e->undo.dec_seq = e->dec_seq;
    e->undo.n_certain = e->n.n_certain;
    e->undo.n_crit = e->n.n_crit;
    e->undo.bound = e->bound;
    e->undo.last_kind = e->last_kind;
    e->undo.beyond = e->beyond;
    e->undo.cmd_utime = e->cmd_utime;

    // sense: the drift monitor, on what is about to be decided on (a stale message says nothing of
    // perception); the first message after a DONE is that action's fresh look (its effect check)
    out->stale = now.real_us - p->utime > e->cfg.stale_us;
    int fired = 0;
    if (!out->stale) {
        fired = vfd_observe(&e->drift, t, p->value);
        if (e->effect_action > 0) fired |= vfd_effect(&e->drift, t, e->effect_action, p->value);
    }
    e->effect_action = 0;
    if (fired) e->drift_decisions = e->n.decisions;
    if (fired && t->on_drift == VF_ON_DRIFT_HALT) {  // not acted on: as if it had come while nothing acts
        e->drifted = 1;
        e->n.ignored++;
        update_mode(e, now, out);
        return VFE_DRIFTED;
    }

    // decide
    uint32_t bits, unc;
    vf_pack(p->value, t->nprops, &bits, &unc);
    if (out->stale) {
        unc = t->nprops == 32 ? 0xFFFFFFFFu : ((1u << t->nprops) - 1u);  // stale: every prop is U
        e->n.stale++;
    }
    vf_step(t, e->state, bits, unc, &out->decision);
    const vfDecision* d = &out->decision;
    const vfState* s = &t->states[e->state];
    // the budget: a decision on certain evaluations adds those of the critical props to N_crit
    int64_t crit = d->kind != VF_UNC ? popcount32(s->critical & s->relevant) : 0;
    if (e->n.n_crit + crit > t->budget) {
        if (t->on_budget == VF_ON_BUDGET_HALT) {  // not taken: as if the props had come while nothing acts
            e->halted = 1;
            e->halt_state = e->state;
            e->halt_n_crit = e->n.n_crit + crit;
            memset(&out->decision, 0, sizeof out->decision);
            e->n.ignored++;
            update_mode(e, now, out);
            return VFE_HALTED;
        }
        e->beyond = 1;  // warn: on, flagged in every status from now on
    }
    out->decided = 1;
    out->props_seq = p->seq;
    out->dec_seq = ++e->dec_seq;
    e->n.decisions++;
    e->last_kind = d->kind;
    if (d->kind == VF_UNC) e->n.unc_steps++;
    if (d->kind == VF_BLOCKED) e->n.blocked++;
    if (d->kind != VF_UNC && s->relevant != 0) {  // a decision on certain evaluations: one per prop of R(q)
        e->n.n_certain += popcount32(s->relevant);
        e->n.n_crit += crit;
        // p_min^N_crit as a running product: crit multiplies (no pow() per message; ~5300
        // instructions on a Cortex-M without an FPU, issue 27 item 9). Equal to pow within
        // (N_crit + 2) * 2^-53 relative while p_min^N_crit is a normal double (tests/test_runtime_trace.py).
        for (int64_t i = 0; i < crit; i++) e->bound *= e->cfg.p_min;  // bound: crit <= 32 (popcount32)
    }
    e->state = d->state_to;

    // act
    if (d->kind == VF_TAKE && d->action != 0) {
        const vfAction* a = &t->actions[d->action];
        vftCmd* c = &out->cmd;
        out->command = 1;
        c->utime = now.real_us;
        c->seq = ++e->cmd_seq;
        c->action = a->id;
        c->timeout_ms = e->cfg.action_timeout_ms > 0 ? e->cfg.action_timeout_ms : a->timeout_ms;
        c->session = e->cfg.session;
        vft_copyString(c->name, VFT_NAME_MAX, a->name);
        e->cmd_action = d->action;
        e->cmd_utime = now.real_us;
        e->cmd_rejected = 0;
        e->deadline_mono_us = now.mono_us + (int64_t)c->timeout_ms * 1000;
        e->n.actions++;
        e->undo.valid = 1;
    }
    update_mode(e, now, out);
    return VFE_DECIDED;
}

void vfe_onPropsError(vfeExec* e, int reason) {
    e->n.received++;
    if (reason == VFE_RSCHEMA)
        e->n.rej_schema++;
    else
        e->n.rej_decode++;
}

static void fault(vfeExec* e, vfeTime now, vfeOut* out, const char* why) {
    vft_copyString(e->fault, VFE_FAULT_MAX, why && why[0] ? why : "fault");
    e->cmd_action = 0;
    update_mode(e, now, out);
}

void vfe_fault(vfeExec* e, vfeTime now, const char* why, vfeOut* out) {
    int8_t before = e->mode;
    e->undo.valid = 0;
    fault(e, now, out, why);
    out->mode_before = before;
}

int vfe_sendFailed(vfeExec* e, vfeTime now, const char* why, vfeOut* out) {
    int8_t before = out->mode_before;
    int ok = e->undo.valid && out->command && out->decided && out->cmd.seq == e->cmd_seq;
    if (ok) {  // as if the props had come while nothing could act: ignored, the state unchanged
        e->state = e->undo.state;
        e->dec_seq = e->undo.dec_seq;
        e->n.n_certain = e->undo.n_certain;
        e->n.n_crit = e->undo.n_crit;
        e->bound = e->undo.bound;
        e->last_kind = e->undo.last_kind;
        e->beyond = e->undo.beyond;
        e->n.decisions--;
        e->n.actions--;
        e->n.ignored++;
        e->cmd_seq--;
        e->cmd_utime = e->undo.cmd_utime;
    }
    e->undo.valid = 0;
    out->decided = 0;
    out->command = 0;
    fault(e, now, out, why);
    out->mode_before = before;
    return ok ? 0 : -1;
}

// Why a well-formed report cannot be trusted (VFE_A*), or 0. Its utime is the actuator's clock,
// the one props are stamped with; the executor's clock bounds it: never before the command it
// reports on was sent (a DONE stamped earlier would let a frame from before the action through),
// never beyond max_skew_us ahead (a DONE from the future would make every later frame "old").
static int arm_distrust(const vfeExec* e, const vftStatus* st, vfeTime now) {
    if ((st->state == VFT_DONE || st->state == VFT_FAILED) && st->seq == 0) return VFE_ANOSEQ;
    if (st->utime <= 0) return VFE_ATIME;
    if (e->cfg.max_skew_us > 0 && st->utime > now.real_us + e->cfg.max_skew_us) return VFE_ATIME;
    if (st->seq > 0 && st->seq == e->cmd_seq && st->utime < e->cmd_utime) return VFE_ATIME;
    return 0;
}

// With wait_arm, before this executor's first command: a report is on a previous session's
// command (or on none) and says only whether the arm is free. Trusted when stamped after this
// start; a free arm also bounds the frames decided on (captured after the report).
static void arm_wait_report(vfeExec* e, const vftStatus* st, vfeTime now, vfeOut* out) {
    if (arm_distrust(e, st, now) == 0 && st->utime >= e->start_real_us) {
        e->arm_wait = st->state == VFT_BUSY;
        if (!e->arm_wait && st->utime > e->done_utime) e->done_utime = st->utime;
    }
    update_mode(e, now, out);
}

int vfe_onArmStatus(vfeExec* e, const vftStatus* st, int err, vfeTime now, vfeOut* out) {
    clear_out(e, out);
    e->n.arm_received++;
    e->undo.valid = 0;
    int why = 0;
    if (e->cfg.wait_arm && e->cmd_seq == 0 && err == 0 && st && st->state >= VFT_IDLE && st->state <= VFT_FAILED &&
        st->seq >= 0) {
        arm_wait_report(e, st, now, out);
        e->n.arm_accepted++;
        return 0;
    }
    if (err < 0 || !st || st->state < VFT_IDLE || st->state > VFT_FAILED || st->seq < 0 || st->seq > e->cmd_seq)
        why = VFE_ABAD;  // malformed, or a report on a command never sent
    else
        why = arm_distrust(e, st, now);
    if (!why && st->seq > 0 && st->session != e->cfg.session)
        why = VFE_ASESSION;  // a report on another session's command (a predecessor's, repeated): never ours
    if (why) {
        e->n.rej_arm++;
        if (st && running(e) && st->seq == e->cmd_seq && (st->state == VFT_DONE || st->state == VFT_FAILED))
            e->cmd_rejected = (int8_t)why;  // named in the timeout's FAULT reason
        return -why;
    }
    e->n.arm_accepted++;
    if (!running(e) || st->seq != e->cmd_seq) return 0;  // idle, late or repeated report
    if (st->state == VFT_DONE) {
        // props must be captured after the action: after its DONE and after its command was sent
        e->done_utime = st->utime > e->cmd_utime ? st->utime : e->cmd_utime;
        e->effect_action = e->cmd_action;  // its fresh look is checked against its effect
        e->cmd_action = 0;
        update_mode(e, now, out);
        return 1;
    }
    if (st->state == VFT_FAILED) {
        char why_s[256];  // truncated to VFE_FAULT_MAX by fault()
        snprintf(why_s, sizeof why_s, "%s (cmd %lld) FAILED: error %d %s", e->table->actions[e->cmd_action].name,
                 (long long)st->seq, (int)st->error, st->reason);
        fault(e, now, out, why_s);
    }
    return 0;
}

void vfe_tick(vfeExec* e, vfeTime now, vfeOut* out) {
    clear_out(e, out);
    e->undo.valid = 0;
    if (running(e) && now.mono_us > e->deadline_mono_us) {
        // truncated to VFE_FAULT_MAX by fault(): the cause first, the action's name (up to 31
        // bytes) last, so that a long name cannot cut off why
        char why[256];
        snprintf(why, sizeof why, "not DONE %s: cmd %lld %s",
                 e->cmd_rejected == VFE_ASESSION ? "in time, its report: another session"
                     : e->cmd_rejected           ? "in time, its report had a bad time"
                                                 : "within its timeout",
                 (long long)e->cmd_seq, e->table->actions[e->cmd_action].name);
        fault(e, now, out, why);
        return;
    }
    update_mode(e, now, out);
}

void vfe_why(const vfeExec* e, char* buf, int n) {
    if (n <= 0) return;
    if (e->fault[0])
        vft_copyString(buf, n, e->fault);
    else if (e->halted)
        snprintf(buf, (size_t)n, "budget %d: %s would make N_crit %lld", (int)e->table->budget,
                 e->table->states[e->halt_state].name, (long long)e->halt_n_crit);
    else if (e->drift.fired)
        vfd_why(&e->drift, e->table, buf, n);
    else
        buf[0] = 0;
}

int64_t vfe_rejected(const vfeExec* e) {
    return e->n.rej_schema + e->n.rej_decode + e->n.rej_value + e->n.rej_seq + e->n.rej_old + e->n.rej_calib +
        e->n.rej_arm;
}

const char* vfe_armReasonName(int reason) {
    static const char* const names[] = {"ok", "malformed or seq of no command sent", "DONE/FAILED with seq 0",
                                        "utime <= 0, before its command was sent, or beyond max skew ahead",
                                        "another session's command"};
    return reason >= 0 && reason <= VFE_ASESSION ? names[reason] : "?";
}

const char* vfe_modeName(int mode) {
    static const char* const names[] = {"RUN", "WAIT_ACTION", "UNC", "STALE", "FAULT", "BUDGET", "DRIFT"};
    return mode >= 0 && mode <= VFE_DRIFT ? names[mode] : "?";
}

const char* vfe_kindName(int kind) {
    static const char* const names[] = {"TAKE", "UNC", "BLOCKED"};
    return kind >= 0 && kind <= VF_BLOCKED ? names[kind] : "?";
}

const char* vfe_reasonName(int reason) {
    static const char* const names[] = {"ok", "schema", "decode", "value", "seq", "old", "calib"};
    return reason >= 0 && reason <= VFE_RCALIB ? names[reason] : "?";
}
