// fuzz_exec.c: libFuzzer harness of the executor's input side, against a real generated table
// (gen/<task>/vf_table.c, -Igen/<task>). Every message takes the executor's own path: the bytes
// are published on an in-process LCM bus (memq://), vf_lcm.c's receive callbacks decode them
// (props_t through vfl_open's subscription, arm_status_t through the vft_lcm backend sharing that
// bus) and hand them to vfe_onProps / vfe_onPropsError / vfe_onArmStatus as vf_main.c does;
// clock events go to vfe_tick. After every event the harness checks, and abort()s if one fails:
//   - every decision equals the reference step: vf_step (the table's semantics, runtime/vf_core.c)
//     and ref_step (fuzz_ref.h: docs/design.md section 5 written out literal by literal) on the values of the
//     decoded message (all U when it was stale), from the state the executor was in;
//   - no decision and no command while an action runs or in FAULT; FAULT is never left;
//   - nothing is acted on from a rejected message: no decision, no command, state, decision and
//     command counters unchanged, exactly one rejection counted; a decided message has valid
//     values and scores, the table's schema and nprops, the calibration digest expected (the
//     table's, or --calib-digest's), a newer seq (or a counted restart) and a capture time after
//     max(last DONE's utime, its command's send time);
//   - props of the right schema but another calibration digest are rejected as rej_calib, and
//     change nothing else (not even the seq or the mode);
//   - an arm report is rejected (rej_arm, nothing else changes) exactly when the rules say, for
//     their reason: malformed or seq of no command sent; DONE/FAILED with seq 0; utime <= 0, more
//     than max_skew ahead, or before the send time of the last command it reports on;
//   - a non-noop TAKE commands exactly that action (id, timeout, next seq, sent now); a tick past
//     the deadline FAULTs, its reason saying "bad time" iff a DONE/FAILED of that command was
//     rejected; DONE only finishes the running command;
//   - the state index is always in range, the mode one of the five;
//   - authentication (docs/runtime.md "Security model"): with a key (the config byte's choice),
//     every message that reaches the executor's core undamaged was signed with the key (a flag
//     byte per message picks: signed, another key, untagged / sender 0, or another sender); one
//     the transport layer drops (rej_auth, rej_mac, rej_replay, rej_sender) is counted there
//     exactly once and changes nothing in the executor; without a key none is dropped for auth;
//   - the receive rule (can/vf_key.c vfk_admit, shared with the simulated arm): every decodable
//     message is dropped for exactly the reason, or passed, as docs/runtime.md "Receive rules" 1-3
//     say, written out here (ref_admit) with the tag checked the old way, on a decoded copy
//     re-encoded with its tag zeroed (vfk_lcmCheck, the key not prepared): the in-place check from
//     the prepared key (vfk_lcmCheckRaw, vfk_prepare) is the same MAC.
//
// Input: one config byte, then events until the input ends (tests/fuzz/README.md has the format;
// tests/fuzz/make_corpus.py writes the seeds).
#define _POSIX_C_SOURCE 200809L
#include <lcm/lcm.h>
#include <math.h>

#include "fuzz_input.h"
#include "fuzz_ref.h"
#include "transport.h"
#include "vf_arm_status_t.h"
#include "vf_core.h"
#include "vf_exec.h"
#include "vf_key.h"
#include "vf_lcm.h"
#include "vf_props_t.h"
#include "vf_table.h"

#define T0_REAL_US 1700000000000000LL  // the harness's wall clock at the start of each input
#define T0_MONO_US 1000000LL           // and its monotonic clock
#define MSG_MAX    1024                // bytes of one message (raw events are cut to it)

// ===== The executor API, in one place: adapt this section when vf_exec.h changes =============

#define OTHER_CALIB 0x0123456789abcdefULL  // --calib-digest of the what-if configuration

static const vfeConfig CONFIGS[5] = {
    // stale_us, max_skew_us, action_timeout_ms, p_min, allow_unverified, calib_override, calib_digest,
    // session, wait_arm
    {500000, 0, 0, -1.0, 0, 0, 0, 0, 0},                  // vf-exec's defaults: 500 ms stale, no skew check
    {100000, 200000, 0, -1.0, 0, 0, 0, 0, 0},             // short stale, 200 ms skew limit
    {1000000, 0, 50, 0.5, 0, 0, 0, 0, 0},                 // 50 ms action timeout override
    {2000000, 1000, 0, -1.0, 0, 0, 0, 0, 0},              // long stale, 1 ms skew limit
    {500000, 1000000, 0, -1.0, 0, 1, OTHER_CALIB, 0, 0},  // --calib-digest: another calibration's props
};
#define NCONFIGS ((int)(sizeof CONFIGS / sizeof CONFIGS[0]))

static vfeExec E;    // the executor under test
static vfeTime NOW;  // the clock of the current event

static void ex_init(int config) {
    char err[256];
    int rc = vfe_init(&E, &vf_table, &CONFIGS[config], NOW, err, sizeof err);
    if (rc != 0) fprintf(stderr, "fuzz_exec: vfe_init: %s\n", err);
    FZ_CHECK(rc == 0);
    // p_min: --p-min, else the table's p_eval (the worst prop's rate), but 0 for props of another calibration
    const vfeConfig* c = &CONFIGS[config];
    int other = c->calib_override && c->calib_digest != vf_table.calib_digest;
    double want = c->p_min >= 0.0 ? c->p_min : vf_table.has_calibration && !other ? vf_table.p_eval : 0.0;
    FZ_CHECK(E.cfg.p_min == want);
}

// The calibration digest props must carry: --calib-digest's, else the table's.
static uint64_t ex_calib(int config) {
    return CONFIGS[config].calib_override ? CONFIGS[config].calib_digest : vf_table.calib_digest;
}

static int ex_props(const vfeProps* p, vfeOut* out) { return vfe_onProps(&E, p, NOW, out); }
static void ex_propsError(int reason) { vfe_onPropsError(&E, reason); }
static int ex_arm(const vftStatus* st, int err, vfeOut* out) { return vfe_onArmStatus(&E, st, err, NOW, out); }
static void ex_tick(vfeOut* out) { vfe_tick(&E, NOW, out); }
static void ex_fault(const char* why, vfeOut* out) { vfe_fault(&E, NOW, why, out); }

// What is observable of the executor (what exec_status_t publishes).
typedef struct exView_ {
    int32_t state;
    int8_t mode;
    int faulted;        // a fault reason is set
    const char* fault;  // the reason (exec_status_t.fault)
    uint64_t calib;     // the calibration digest expected (exec_status_t.calib_digest)
    int64_t received, rejected, ignored, decisions, actions, restarts, arm_received, rej_arm, rej_calib;
    int64_t cmd_seq;
} exView;

static exView ex_view(void) {
    exView v;
    v.state = E.state;
    v.mode = E.mode;
    v.faulted = E.fault[0] != 0;
    v.fault = E.fault;
    v.received = E.n.received;
    v.rejected = vfe_rejected(&E) - E.n.rej_arm;  // props rejected, whatever the reason
    v.ignored = E.n.ignored;
    v.decisions = E.n.decisions;
    v.actions = E.n.actions;
    v.restarts = E.n.restarts;
    v.arm_received = E.n.arm_received;
    v.rej_arm = E.n.rej_arm;
    v.rej_calib = E.n.rej_calib;
    v.calib = E.calib;
    v.cmd_seq = E.cmd_seq;
    return v;
}

// The content rules a props message must meet before anything is decided on it (vf_exec.h):
// the table's schema and nprops, the calibration digest expected, values F/T/U, scores in
// [0, 1], seq and utime positive, not captured further in the future than max_skew_us.
static int ex_propsValid(const vfeProps* p, uint64_t calib) {
    const vfTable* t = &vf_table;
    if ((uint64_t)p->schema != t->schema || p->nprops != t->nprops) return 0;
    if ((uint64_t)p->calib != calib) return 0;
    for (int i = 0; i < t->nprops; i++) {
        if (p->value[i] < VF_F || p->value[i] > VF_U) return 0;
        if (!(p->score[i] >= 0.0f && p->score[i] <= 1.0f)) return 0;
    }
    if (p->seq <= 0 || p->utime <= 0) return 0;
    if (E.cfg.max_skew_us > 0 && p->utime > NOW.real_us + E.cfg.max_skew_us) return 0;
    return 1;
}

// A props message rejected as captured before the last DONE (VFE_ROLD) still takes its seq: later
// messages must be newer than it (vf_exec.c checks the capture time after the seq).
static int ex_takesSeq(int rc) { return rc == -VFE_ROLD; }

// A props message of the table's schema and nprops but another calibration digest is refused
// as that (VFE_RCALIB, rej_calib), before its content is looked at.
static int ex_calibRejects(const vfeProps* p, uint64_t calib) {
    return (uint64_t)p->schema == vf_table.schema && p->nprops == vf_table.nprops && (uint64_t)p->calib != calib;
}

// The verdict on an arm report (vf_exec.h), in the executor's order: 0 to
// accept, else the VFE_A* reason. cmd_seq, cmd_utime: the last command sent and its send time.
static int ex_armVerdict(const vftStatus* st, int err, int64_t cmd_seq, int64_t cmd_utime) {
    if (err < 0 || !st || st->state < VFT_IDLE || st->state > VFT_FAILED || st->seq < 0 || st->seq > cmd_seq)
        return VFE_ABAD;
    if ((st->state == VFT_DONE || st->state == VFT_FAILED) && st->seq == 0) return VFE_ANOSEQ;
    if (st->utime <= 0) return VFE_ATIME;
    if (E.cfg.max_skew_us > 0 && st->utime > NOW.real_us + E.cfg.max_skew_us) return VFE_ATIME;
    if (st->seq > 0 && st->seq == cmd_seq && st->utime < cmd_utime) return VFE_ATIME;
    if (st->seq > 0 && st->session != E.cfg.session) return VFE_ASESSION;
    return 0;
}

// The props after a DONE must be captured after the action: after the DONE's utime and after the
// command's send time.
static int64_t ex_doneBound(const vftStatus* st, int64_t cmd_utime) {
    return st->utime > cmd_utime ? st->utime : cmd_utime;
}

// ===== The harness's own record of what the executor was told ================================

static struct {
    int running;            // a command was sent and no DONE for it yet
    int config;             // CONFIGS index of this input
    int64_t cmd_seq;        // the last command's seq (0: none)
    int64_t cmd_utime;      // its send time (the executor's wall clock)
    int rejected_done;      // a DONE/FAILED of the running command was rejected: its VFE_A* reason (0 none)
    int32_t cmd_action;     // its action index
    int64_t deadline_mono;  // FAULT after this without DONE
    int faulted;            // FAULT seen (never left)
    int have_seq;
    int64_t last_seq;    // seq of the last props accepted (decided or ignored)
    int64_t max_utime;   // newest capture time accepted
    int64_t done_bound;  // props must be captured after this: max(DONE utime, send time)
    int64_t pub_seq;     // the fuzzed publisher's seq counter
    int delivered;       // callbacks since the last publish
    int keyed;           // this input runs with a key (vfl_setAuth)
    int authentic;       // the message being delivered is signed right and undamaged
    int last_rc;         // vfe_onProps's answer to the last props delivered
    int accepted;        // the last delivered message was accepted by the executor (vflPropsFn's 1)
    int64_t n_crit;      // N_crit: the critical certain evaluations of the decisions taken
    int halted;          // a decision was refused for the budget (BUDGET, never left but for FAULT)
    int beyond;          // a decision took N_crit beyond the budget (on_budget warn)
    refDrift drift;      // the drift monitor's reference (fuzz_ref.h)
    int32_t effect;      // action whose DONE awaits its fresh look (0 none)
    int drifted;         // the monitor fired with on_drift halt (DRIFT, never left but for FAULT)
} S;

static vfkKey KEY, OTHER_KEY;  // the deployment's key, and one of another deployment
static vfkKey KEY_PLAIN;       // KEY not prepared (vfk_prepare): ref_admit's tag check hashes k itself

// The tag of m on channel under k (the executor's rule: vf_lcm.c make_tag), into m's mac.
#define FZ_SIGN(type, m, channel, k)                                                                                   \
    do {                                                                                                               \
        uint8_t enc_[MSG_MAX];                                                                                         \
        memset((m).mac, 0, sizeof(m).mac);                                                                             \
        int n_ = type##_encode(enc_, 0, sizeof enc_, &(m));                                                            \
        FZ_CHECK(n_ > 0);                                                                                              \
        vfkPart parts_[3] = {{"verifsa/1", 9}, {channel, strlen(channel)}, {enc_, (size_t)n_}};                        \
        FZ_CHECK(vfk_mac(k, parts_, 3, (m).mac) == 0);                                                                 \
    } while (0)

// With a key, one flag byte per message: 0 signed (sender own), 1 another key, 2 untagged,
// 3 signed but sender 0, 4..7 signed by another sender (own + 1). Sets S.authentic.
static void fz_sign_mode(fzIn* in, int* mode) {
    *mode = S.keyed ? fz_u8(in) % 8 : -1;
    S.authentic = *mode == 0 || *mode >= 4;
}

static void check_always(void) {
    exView v = ex_view();
    FZ_CHECK(v.state >= 0 && v.state < vf_table.nstates);
    FZ_CHECK(v.mode >= VFE_RUN && v.mode <= VFE_DRIFT);
    FZ_CHECK((v.mode == VFE_DRIFT) == (S.drifted && !v.faulted));  // DRIFT is left only for FAULT
    FZ_CHECK(E.drift.fired == S.drift.fired && E.drift.signal == S.drift.signal && E.drift.prop == S.drift.prop);
    for (int i = 0; i < vf_table.nprops; i++)  // the statistics, exactly
        FZ_CHECK(E.drift.s_unc[i] == S.drift.su[i] && E.drift.s_eff[i] == S.drift.se[i]);
    FZ_CHECK((v.mode == VFE_FAULT) == v.faulted);
    FZ_CHECK((v.mode == VFE_BUDGET) == (S.halted && !v.faulted));  // BUDGET is left only for FAULT
    FZ_CHECK(E.n.n_crit == S.n_crit && E.n.n_crit <= E.n.n_certain && E.beyond == S.beyond);
    FZ_CHECK(S.n_crit <= vf_table.budget || vf_table.on_budget == VF_ON_BUDGET_WARN);
    if (S.faulted) FZ_CHECK(v.mode == VFE_FAULT);  // FAULT is never left
    S.faulted = v.mode == VFE_FAULT;
    if (S.faulted)
        S.running = 0;
    else
        FZ_CHECK(S.running == (v.mode == VFE_WAIT_ACTION));
}

// What a command must be: the decided edge's action, its timeout, the next seq.
static void check_command(const vfeOut* out) {
    const vfAction* a = &vf_table.actions[out->decision.action];
    FZ_CHECK(out->decided && out->decision.kind == VF_TAKE && out->decision.action != 0);
    FZ_CHECK(out->cmd.action == a->id);
    FZ_CHECK(out->cmd.timeout_ms == (E.cfg.action_timeout_ms > 0 ? E.cfg.action_timeout_ms : a->timeout_ms));
    FZ_CHECK(out->cmd.seq == S.cmd_seq + 1);
    FZ_CHECK(strncmp(out->cmd.name, a->name, VFT_NAME_MAX - 1) == 0);
}

static void on_props_checked(void* user, const vfeProps* p, int err) {
    (void)user;
    S.delivered++;
    if (S.keyed && err == 0) FZ_CHECK(S.authentic);  // nothing unauthenticated reaches the core
    exView b = ex_view();
    int32_t q = E.state;
    if (err < 0) {  // undecodable: counted, nothing else
        ex_propsError(-err);
        exView a = ex_view();
        FZ_CHECK(a.received == b.received + 1 && a.rejected == b.rejected + 1 && a.rej_calib == b.rej_calib);
        FZ_CHECK(a.state == b.state && a.decisions == b.decisions && a.actions == b.actions && a.mode == b.mode);
        return;
    }
    vfeOut out;
    int rc = ex_props(p, &out);
    S.last_rc = rc;
    exView a = ex_view();
    FZ_CHECK(a.received == b.received + 1 && a.calib == b.calib);
    int seq_taken = rc >= 0 || ex_takesSeq(rc);
    // another calibration's props: refused as that, and nothing changes but rej_calib
    int calib_bad = ex_calibRejects(p, ex_calib(S.config));
    FZ_CHECK((rc == -VFE_RCALIB) == calib_bad);
    FZ_CHECK(a.rej_calib == b.rej_calib + calib_bad);
    if (calib_bad) FZ_CHECK(a.mode == b.mode && !seq_taken);
    if (rc < 0) {  // rejected: nothing acted on
        FZ_CHECK(!out.decided && !out.command);
        FZ_CHECK(a.rejected == b.rejected + 1 && a.ignored == b.ignored && a.decisions == b.decisions);
        FZ_CHECK(a.state == b.state && a.actions == b.actions && a.cmd_seq == b.cmd_seq);
        if (!seq_taken) {
            FZ_CHECK(a.restarts == b.restarts);
            check_always();
            return;
        }
    }
    // accepted, or rejected after its seq was taken: its content was valid, its seq newer or a
    // counted restart
    FZ_CHECK(ex_propsValid(p, ex_calib(S.config)));
    if (S.have_seq && p->seq <= S.last_seq) {
        FZ_CHECK(a.restarts == b.restarts + 1 && p->utime > S.max_utime);
    } else {
        FZ_CHECK(a.restarts == b.restarts);
    }
    S.have_seq = 1;
    S.last_seq = p->seq;
    if (rc < 0) {
        check_always();
        return;
    }
    FZ_CHECK(a.rejected == b.rejected);
    if (p->utime > S.max_utime) S.max_utime = p->utime;
    if (rc == VFE_IGNORED) {
        FZ_CHECK(S.running || S.faulted || S.halted || S.drifted);
        FZ_CHECK(!out.decided && !out.command && a.state == b.state && a.ignored == b.ignored + 1);
        FZ_CHECK(a.decisions == b.decisions && a.actions == b.actions);
        check_always();
        return;
    }
    // the drift monitor: every message about to be decided on that is not stale, the first after
    // a DONE checked against that action's effect; firing with on_drift halt refuses the message
    int all_u0 = NOW.real_us - p->utime > E.cfg.stale_us;
    int fires = all_u0 ? 0 : ref_drift(&S.drift, &vf_table, p->value, S.effect);
    S.effect = 0;
    if (rc == VFE_DRIFTED) {  // refused: nothing decided, nothing sent, only ignored counts it
        FZ_CHECK(fires && vf_table.on_drift == VF_ON_DRIFT_HALT && !S.running && !S.faulted && !S.halted);
        FZ_CHECK(!out.decided && !out.command && a.state == b.state && a.ignored == b.ignored + 1);
        FZ_CHECK(a.decisions == b.decisions && a.actions == b.actions && a.cmd_seq == b.cmd_seq);
        FZ_CHECK(a.mode == VFE_DRIFT);
        S.drifted = 1;
        check_always();
        return;
    }
    FZ_CHECK(!fires || vf_table.on_drift == VF_ON_DRIFT_WARN);
    // the budget: a decision that is not UNC spends the critical props of R(q)
    vfDecision pre;
    ref_step(&vf_table, q, p->value, all_u0, &pre);
    int64_t crit = 0;
    for (int i = 0; pre.kind != VF_UNC && i < vf_table.nprops; i++)
        crit += (vf_table.states[q].critical & vf_table.states[q].relevant) >> i & 1u;
    int over = S.n_crit + crit > vf_table.budget;
    if (rc == VFE_HALTED) {  // refused: nothing decided, nothing sent, only ignored counts it
        FZ_CHECK(over && vf_table.on_budget == VF_ON_BUDGET_HALT && !S.running && !S.faulted && !S.halted);
        FZ_CHECK(!out.decided && !out.command && a.state == b.state && a.ignored == b.ignored + 1);
        FZ_CHECK(a.decisions == b.decisions && a.actions == b.actions && a.cmd_seq == b.cmd_seq);
        FZ_CHECK(a.mode == VFE_BUDGET);
        S.halted = 1;
        check_always();
        return;
    }
    FZ_CHECK(rc == VFE_DECIDED && out.decided);
    FZ_CHECK(!S.running && !S.faulted && !S.halted && !S.drifted);  // none while an action runs, FAULT, BUDGET, DRIFT
    FZ_CHECK(!over || vf_table.on_budget == VF_ON_BUDGET_WARN);
    S.n_crit += crit;
    if (over) S.beyond = 1;
    FZ_CHECK(p->utime > S.done_bound);  // captured after the last DONE and after its command was sent
    FZ_CHECK(a.decisions == b.decisions + 1 && out.props_seq == p->seq && out.dec_seq == a.decisions);
    // the decision is the reference step from the state the executor was in
    int all_u = NOW.real_us - p->utime > E.cfg.stale_us;
    FZ_CHECK(out.stale == all_u);
    vfDecision ref, core;
    ref_step(&vf_table, q, p->value, all_u, &ref);
    uint32_t bits = 0, unc = 0;
    for (int i = 0; i < vf_table.nprops; i++) {
        if (p->value[i] == VF_T) bits |= 1u << i;
        if (p->value[i] == VF_U || all_u) unc |= 1u << i;
    }
    vf_step(&vf_table, q, bits, unc, &core);
    FZ_CHECK(same_decision(&ref, &core));
    FZ_CHECK(same_decision(&out.decision, &ref));
    FZ_CHECK(a.state == ref.state_to);
    // act: a non-noop TAKE commands its action, nothing else does
    int acts = ref.kind == VF_TAKE && ref.action != 0;
    FZ_CHECK(out.command == acts && a.actions == b.actions + acts);
    if (acts) {
        check_command(&out);
        S.running = 1;
        FZ_CHECK(out.cmd.utime == NOW.real_us);
        S.cmd_seq = out.cmd.seq;
        S.cmd_utime = out.cmd.utime;
        S.rejected_done = 0;
        S.cmd_action = out.decision.action;
        S.deadline_mono = NOW.mono_us + (int64_t)out.cmd.timeout_ms * 1000;
    }
    check_always();
}

static int on_props(void* user, const vfeProps* p, int err) {  // vflPropsFn: 1 when accepted
    S.last_rc = -1;
    on_props_checked(user, p, err);
    S.accepted = err == 0 && S.last_rc >= 0;
    return S.accepted;
}

static int on_arm_status(void* user, const vftStatus* st, int err) {  // vftStatusFn: 1 when accepted
    (void)user;
    S.delivered++;
    if (S.keyed && err == 0) FZ_CHECK(S.authentic);
    exView b = ex_view();
    vfeOut out;
    const vftStatus* r = err < 0 ? NULL : st;
    int want = ex_armVerdict(r, err, S.cmd_seq, S.cmd_utime);
    int rc = ex_arm(r, err, &out);
    exView a = ex_view();
    FZ_CHECK(a.arm_received == b.arm_received + 1);
    FZ_CHECK(!out.decided && !out.command);
    FZ_CHECK(a.state == b.state && a.decisions == b.decisions && a.actions == b.actions && a.cmd_seq == b.cmd_seq);
    FZ_CHECK(a.rejected == b.rejected && a.received == b.received && a.ignored == b.ignored);
    if (want) {  // rejected, for the reason the rules give: nothing changed but its counter
        FZ_CHECK(rc == -want && a.rej_arm == b.rej_arm + 1 && a.mode == b.mode);
        if (r && S.running && r->seq == S.cmd_seq && (r->state == VFT_DONE || r->state == VFT_FAILED))
            S.rejected_done = want;
        check_always();
        S.accepted = 0;
        return 0;
    }
    FZ_CHECK(rc >= 0 && err == 0 && st && a.rej_arm == b.rej_arm);
    S.accepted = 1;
    int for_running = S.running && st->seq == S.cmd_seq;
    if (rc == 1) {  // DONE: only of the running command
        FZ_CHECK(for_running && st->state == VFT_DONE && a.mode != VFE_WAIT_ACTION);
        S.running = 0;
        S.done_bound = ex_doneBound(st, S.cmd_utime);
        S.effect = S.cmd_action;  // its fresh look is checked against its effect
    } else {
        FZ_CHECK(rc == 0 && !(for_running && st->state == VFT_DONE));
        if (for_running && st->state == VFT_FAILED) FZ_CHECK(a.mode == VFE_FAULT);
        if (!(for_running && st->state == VFT_FAILED)) FZ_CHECK(a.mode == b.mode);
    }
    check_always();
    return 1;
}

// ===== Events ==================================================================================

static lcm_t* BUS;
static int TRACE;
static const char* PROPS_CH = "VF_PROPS";
static const char* STATUS_CH = "VF_ARM_STATUS";

static void fz_now(int64_t* real_us, int64_t* mono_us) {
    *real_us = NOW.real_us;
    *mono_us = NOW.mono_us;
}

static int64_t tr_dropped(void) {
    const vflCounters* k = vfl_counters();
    return k->rej_auth + k->rej_mac + k->rej_replay + k->rej_sender + vfl_armDropped();
}

static void setup(void) {
    if (BUS) return;
    FZ_CHECK(vfk_init() == 0);
    for (int i = 0; i < VFK_KEY_BYTES; i++) {  // bound: VFK_KEY_BYTES
        KEY.k[i] = (uint8_t)(0x5a ^ i);
        OTHER_KEY.k[i] = (uint8_t)(0xa5 ^ i);
    }
    KEY.loaded = OTHER_KEY.loaded = 1;
    KEY_PLAIN = KEY;    // the reference MACs from k alone ...
    vfk_prepare(&KEY);  // ... the executor from the keyed state, as after vfk_load
    TRACE = getenv("FUZZ_TRACE") != NULL;
    vflChannels ch = {PROPS_CH, "VF_ACTION", "VF_EXEC_STATUS", "VF_ARM_CMD", STATUS_CH};
    FZ_CHECK(vfl_open("memq://", &ch, on_props, NULL) == 0);
    BUS = (lcm_t*)vfl_lcm();
    static vftLink link;
    vftOptions opt;
    memset(&opt, 0, sizeof opt);
    opt.lcm = BUS;
    opt.on_status = on_arm_status;
    FZ_CHECK(vft_lcm.open(&link, &opt) == 0);
}

// The receive rule as docs/runtime.md "Receive rules" 1-3 state it, per channel (0 props, 1 arm
// status): the harness's own follower, moved only by what the executor accepted.
typedef struct refFollow_ {
    int seen;
    int32_t sender;
    int64_t last_mono, utime, seq;
    uint8_t tag[VFK_MAC_BYTES];
} refFollow;
static refFollow RF[2];

// The reference verdict on buf[0..n) (VFK_ADMIT_*), or -1 when it does not decode (the transport
// hands it on as undecodable; not the rule's case). *sender, *utime, *seq, tag: its fields.
static int ref_admit(int ch, const char* channel, const uint8_t* buf, int n, int32_t* sender, int64_t* utime,
                     int64_t* seq, uint8_t tag[VFK_MAC_BYTES]) {
    uint8_t z[MSG_MAX];
    int zn;
    if (ch == 0) {
        vf_props_t m;
        if (vf_props_t_decode(buf, 0, n, &m) != n || vf_props_t_encoded_size(&m) != n) return -1;
        *sender = m.sender, *utime = m.utime, *seq = m.seq;
        memcpy(tag, m.mac, VFK_MAC_BYTES);
        memset(m.mac, 0, sizeof m.mac);
        zn = vf_props_t_encode(z, 0, sizeof z, &m);
    } else {
        vf_arm_status_t m;
        if (vf_arm_status_t_decode(buf, 0, n, &m) != n || vf_arm_status_t_encoded_size(&m) != n) return -1;
        *sender = m.sender, *utime = m.utime, *seq = m.seq;
        memcpy(tag, m.mac, VFK_MAC_BYTES);
        memset(m.mac, 0, sizeof m.mac);
        zn = vf_arm_status_t_encode(z, 0, sizeof z, &m);
    }
    const refFollow* f = &RF[ch];
    if (S.keyed) {  // 1
        int t = vfk_lcmCheck(&KEY_PLAIN, channel, z, zn, *sender, tag);
        if (t == VFK_UNTAGGED) return VFK_ADMIT_AUTH;
        if (t != VFK_TAG_OK) return VFK_ADMIT_MAC;
    }
    if (f->seen && *sender != f->sender && NOW.mono_us - f->last_mono <= CONFIGS[S.config].stale_us)  // 2
        return VFK_ADMIT_SENDER;
    if (S.keyed) {  // 3 (props ordered, arm status not)
        if (*utime < NOW.real_us - VFK_FRESH_US_DEFAULT) return VFK_ADMIT_REPLAY;
        if (f->seen && !memcmp(tag, f->tag, VFK_MAC_BYTES)) return VFK_ADMIT_REPLAY;
        if (ch == 0 && f->seen && (*utime < f->utime || (*utime == f->utime && *seq < f->seq))) return VFK_ADMIT_REPLAY;
    }
    return VFK_ADMIT_OK;
}

// Publish on the bus and let vf_lcm.c's callbacks take it: exactly one delivery per message.
// Or the transport layer drops it: counted there once, nothing changed in the executor; for the
// reason ref_admit gives.
static void deliver(const char* channel, const uint8_t* buf, int n) {
    S.delivered = 0;
    S.accepted = 0;
    int64_t d0 = tr_dropped();
    exView b = ex_view();
    int ch = channel == PROPS_CH ? 0 : 1;
    int32_t sender = 0;
    int64_t utime = 0, seq = 0;
    uint8_t tag[VFK_MAC_BYTES];
    int want = ref_admit(ch, channel, buf, n, &sender, &utime, &seq, tag);
    vflCounters k0 = *vfl_counters();
    FZ_CHECK(lcm_publish(BUS, channel, buf, (unsigned)n) == 0);
    FZ_CHECK(vfl_handle() == 1);
    int64_t dropped = tr_dropped() - d0;
    FZ_CHECK(S.delivered + dropped == 1);
    if (want >= 0) {  // the shared rule's verdict is the documented one
        const vflCounters* k1 = vfl_counters();
        int64_t d_auth = ch ? k1->arm_rej_auth - k0.arm_rej_auth : k1->rej_auth - k0.rej_auth;
        int64_t d_mac = ch ? k1->arm_rej_mac - k0.arm_rej_mac : k1->rej_mac - k0.rej_mac;
        int64_t d_sender = ch ? k1->arm_rej_sender - k0.arm_rej_sender : k1->rej_sender - k0.rej_sender;
        int64_t d_replay = ch ? k1->arm_rej_replay - k0.arm_rej_replay : k1->rej_replay - k0.rej_replay;
        FZ_CHECK(d_auth == (want == VFK_ADMIT_AUTH) && d_mac == (want == VFK_ADMIT_MAC));
        FZ_CHECK(d_sender == (want == VFK_ADMIT_SENDER) && d_replay == (want == VFK_ADMIT_REPLAY));
        FZ_CHECK(S.delivered == (want == VFK_ADMIT_OK));
        if (want == VFK_ADMIT_OK && S.accepted) {  // judged first, then followed
            refFollow* f = &RF[ch];
            f->seen = 1, f->sender = sender, f->last_mono = NOW.mono_us, f->utime = utime, f->seq = seq;
            memcpy(f->tag, tag, VFK_MAC_BYTES);
        }
    }
    const vflCounters* k = vfl_counters();
    if (!S.keyed) FZ_CHECK(k->rej_auth == 0 && k->rej_mac == 0 && k->rej_replay == 0);
    if (dropped) {
        exView a = ex_view();
        FZ_CHECK(a.received == b.received && a.rejected == b.rejected && a.arm_received == b.arm_received);
        FZ_CHECK(a.state == b.state && a.mode == b.mode && a.decisions == b.decisions && a.actions == b.actions);
        FZ_CHECK(a.cmd_seq == b.cmd_seq && a.rej_arm == b.rej_arm && a.ignored == b.ignored);
    }
    S.authentic = 0;
}

static void ev_props(fzIn* in) {
    const vfTable* t = &vf_table;
    vf_props_t m;
    memset(&m, 0, sizeof m);
    uint8_t f = fz_u8(in);
    int64_t age = (int64_t)fz_u16(in) * 100;                          // 0 .. 6.5 s old
    m.utime = f & 0x01 ? NOW.real_us + age / 10 : NOW.real_us - age;  // or from the future
    S.pub_seq += (int8_t)fz_u8(in);                                   // +1 normally; repeats, gaps, restarts
    m.seq = S.pub_seq;
    m.schema = f & 0x02 ? (int64_t)fz_u64(in) : (int64_t)t->schema;
    m.calib_digest = (int64_t)ex_calib(S.config);               // the calibration the executor runs with
    if (f & 0x80) m.calib_digest ^= (int64_t)(fz_u64(in) | 1);  // or another one
    m.nprops = f & 0x04 ? (int32_t)(fz_u8(in) % 40) - 4 : t->nprops;
    for (int i = 0; i < VF_MAX_PROPS; i += 4) {
        uint8_t v = i < t->nprops ? fz_u8(in) : 0;
        for (int k = 0; k < 4; k++) {
            int x = (v >> (2 * k)) & 3;
            m.value[i + k] = (int8_t)(x < 3 ? x : (f & 0x08 ? (int8_t)fz_u8(in) : VF_U));
            m.score[i + k] = m.value[i + k] == VF_U ? 0.5f : 0.95f;
        }
    }
    if (f & 0x10) {  // one odd score
        static const float odd[8] = {NAN, -0.0f, -1e-6f, 1.0f, 1.000001f, INFINITY, -INFINITY, 0.0f};
        uint8_t k = fz_u8(in);
        m.score[k % VF_MAX_PROPS] = odd[(k >> 5) & 7];
    }
    int mode;
    fz_sign_mode(in, &mode);
    m.sender = mode == 3 ? 0 : mode >= 4 ? 101 : 100;
    if (mode == 0 || mode >= 3)
        FZ_SIGN(vf_props_t, m, PROPS_CH, &KEY);
    else if (mode == 1)
        FZ_SIGN(vf_props_t, m, PROPS_CH, &OTHER_KEY);
    uint8_t buf[MSG_MAX];
    int n = vf_props_t_encode(buf, 0, sizeof buf, &m);
    FZ_CHECK(n > 0);
    if (f & 0x20) {  // truncated
        int cut = fz_u8(in) % 9;
        n -= cut;
        if (cut) S.authentic = 0;
    }
    if (f & 0x40) {  // one byte flipped
        int at = fz_u8(in) % n;
        uint8_t x = fz_u8(in);
        buf[at] ^= x;
        if (x) S.authentic = 0;
    }
    deliver(PROPS_CH, buf, n);
}

static void ev_arm(fzIn* in) {
    vf_arm_status_t m;
    memset(&m, 0, sizeof m);
    uint8_t f = fz_u8(in);
    m.seq = S.cmd_seq + (int)(fz_u8(in) % 5) - 2;  // around the last command
    m.state = (int8_t)(f & 0x04 ? (int8_t)fz_u8(in) : (f & 3));
    m.utime = NOW.real_us + (int64_t)(int16_t)fz_u16(in) * 100;
    if (f & 0x80) m.utime = (int64_t)fz_u64(in);  // any stamp: <= 0, far ahead, before the command
    m.error = f & 0x08 ? (int32_t)fz_u32(in) : m.state == VFT_FAILED ? 5 : 0;
    if (f & 0x10)
        fz_bytes(in, m.reason, sizeof m.reason);
    else
        memcpy(m.reason, "E_MOTION", 8);
    int mode;
    fz_sign_mode(in, &mode);
    m.sender = mode == 3 ? 0 : mode >= 4 ? 3 : 2;
    if (mode == 0 || mode >= 3)
        FZ_SIGN(vf_arm_status_t, m, STATUS_CH, &KEY);
    else if (mode == 1)
        FZ_SIGN(vf_arm_status_t, m, STATUS_CH, &OTHER_KEY);
    uint8_t buf[MSG_MAX];
    int n = vf_arm_status_t_encode(buf, 0, sizeof buf, &m);
    FZ_CHECK(n > 0);
    if (f & 0x20) {
        int cut = fz_u8(in) % 9;
        n -= cut;
        if (cut) S.authentic = 0;
    }
    if (f & 0x40) {
        int at = fz_u8(in) % n;
        uint8_t x = fz_u8(in);
        buf[at] ^= x;
        if (x) S.authentic = 0;
    }
    deliver(STATUS_CH, buf, n);
}

// Whether raw bytes are a message signed with the key: decoded, its tag checked by the harness.
static int raw_authentic(const char* channel, const uint8_t* buf, size_t n) {
    uint8_t tag[VFK_MAC_BYTES];
    if (channel == PROPS_CH) {
        vf_props_t m;
        if (vf_props_t_decode(buf, 0, (int)n, &m) != (int)n) return 0;
        memcpy(tag, m.mac, sizeof tag);
        FZ_SIGN(vf_props_t, m, channel, &KEY);
        return memcmp(tag, m.mac, sizeof tag) == 0;
    }
    vf_arm_status_t m;
    if (vf_arm_status_t_decode(buf, 0, (int)n, &m) != (int)n) return 0;
    memcpy(tag, m.mac, sizeof tag);
    FZ_SIGN(vf_arm_status_t, m, channel, &KEY);
    return memcmp(tag, m.mac, sizeof tag) == 0;
}

static void ev_raw(fzIn* in, const char* channel) {
    uint8_t buf[MSG_MAX];
    size_t n = fz_bytes(in, buf, fz_u16(in) % MSG_MAX);
    S.authentic = S.keyed && raw_authentic(channel, buf, n);
    deliver(channel, buf, (int)n);
}

static void ev_tick(fzIn* in, int64_t scale) {
    int64_t dt = (int64_t)fz_u16(in) * scale;
    NOW.mono_us += dt;
    NOW.real_us += dt;
    uint8_t j = fz_u8(in);
    if (j & 0x80) NOW.real_us += (int64_t)(int8_t)(j << 1) * 1000;  // the wall clock steps
    exView b = ex_view();
    vfeOut out;
    int late = S.running && NOW.mono_us > S.deadline_mono;
    ex_tick(&out);
    exView a = ex_view();
    FZ_CHECK(!out.decided && !out.command && a.state == b.state && a.decisions == b.decisions);
    if (late) {  // no DONE by the deadline: FAULT, saying so when its DONE/FAILED had a bad time
        FZ_CHECK(a.mode == VFE_FAULT);
        if (!b.faulted)  // the reason of the rejected report: its time, or another session's
            FZ_CHECK((strstr(a.fault, S.rejected_done == VFE_ASESSION ? "another session" : "bad time") != NULL) ==
                     (S.rejected_done != 0));
    }
    check_always();
}

static void ev_fault(void) {  // as vf_main.c when sending a command fails
    vfeOut out;
    ex_fault("fuzz: injected fault", &out);
    FZ_CHECK(ex_view().mode == VFE_FAULT);
    check_always();
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    setup();
    fzIn in = {data, size};
    memset(&S, 0, sizeof S);
    S.drift.prop = -1;  // as vfd_init: no prop
    memset(RF, 0, sizeof RF);
    NOW.real_us = T0_REAL_US;
    NOW.mono_us = T0_MONO_US;
    uint8_t c = fz_u8(&in);
    S.config = c % NCONFIGS;
    S.keyed = (c / NCONFIGS) & 1;  // 0..4: without a key (the older seeds), 5..9: with
    vflAuth auth = {S.keyed ? &KEY : NULL, 1, VFK_FRESH_US_DEFAULT, CONFIGS[S.config].stale_us, fz_now};
    vfl_setAuth(&auth);
    ex_init(S.config);
    check_always();
    for (int k = 0; fz_left(&in) && k < 4096; k++) {  // bound: 4096 events per input
        switch (fz_u8(&in) % 8) {
            case 0:
            case 1: ev_props(&in); break;
            case 2: ev_arm(&in); break;
            case 3: ev_raw(&in, PROPS_CH); break;
            case 4: ev_raw(&in, STATUS_CH); break;
            case 5: ev_tick(&in, 100); break;    // up to 6.5 s
            case 6: ev_tick(&in, 10000); break;  // up to 11 min
            default:
                if (fz_u8(&in) == 0xFA) ev_fault();
                break;
        }
    }
    if (TRACE) {  // FUZZ_TRACE=1: what one input did (to check that seeds reach decisions)
        exView v = ex_view();
        fprintf(stderr,
                "fuzz_exec: received %lld rejected %lld ignored %lld decisions %lld actions %lld "
                "arm %lld (rejected %lld) restarts %lld; state %d mode %s\n",
                (long long)v.received, (long long)v.rejected, (long long)v.ignored, (long long)v.decisions,
                (long long)v.actions, (long long)v.arm_received, (long long)v.rej_arm, (long long)v.restarts,
                (int)v.state, vfe_modeName(v.mode));
        const vflCounters* k = vfl_counters();
        fprintf(stderr, "fuzz_exec: %s; transport dropped auth %lld mac %lld replay %lld sender %lld; gap %lld\n",
                S.keyed ? "keyed" : "unkeyed", (long long)k->rej_auth, (long long)k->rej_mac, (long long)k->rej_replay,
                (long long)k->rej_sender, (long long)k->props_gap);
    }
    return 0;
}
