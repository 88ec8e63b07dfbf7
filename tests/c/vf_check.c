// vf_check.c: drives the real generated table, vf_step and the vfe_ executor core from stdin,
// one event per line, and prints what they did (tests/test_runtime_step.py, _trace.py compare
// it with the Python reference). Built with ASan/UBSan (runtime/rules.mk: build/<task>/vf-check).
//
//   S q v0..vn-1                         -> s to edge action_id kind
//   I real mono stale_ms skew_ms timeout_ms p_min allow_unverified [session: 0] -> i rc
//   P real mono seq utime schema nprops v0..v31 s0..s31 (nprops of each) [calib_digest: the table's]
//                                        -> p rc decided from to edge action_id kind dec_seq stale
//                                             command cmd_seq cmd_action cmd_timeout mode
//   E reason                             -> e mode   (props that did not decode)
//   A real mono err seq utime state error [session: 0] -> a rc mode
//   F real mono                          -> f rc mode state decisions actions cmd_seq ignored
//                                           (the last P's command could not be sent: vfe_sendFailed)
//   T real mono                          -> t mode fault
//   C                                    -> c <counters> bound state mode restarts rej_calib n_crit beyond
//   H                                    -> h nprops nstates initial schema verified p_min calib_digest
//                                             budget on_budget p_eval
//   D t f sha256|-                       -> d vf_calibDigest(t, f, sha256 or "")
//   M                                    -> m fired signal prop stat at_obs n_obs effect_checks contradictions
//                                             last_action last_prop drifted drift_h s_unc[n] s_eff[n] contra[n]
//                                             (the drift monitor, vf_drift.h; %.17g for the statistics)
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vf_exec.h"
#include "vf_table.h"

#define LINE_MAX_BYTES 4096  // bytes of one input line

static vfeExec E;
static vfeOut LAST;  // what the last P produced (F undoes its command)

static long long num(char** p) {
    char* end;
    long long v = strtoll(*p, &end, 0);
    if (end == *p) {
        fprintf(stderr, "vf_check: expected a number at \"%.20s\"\n", *p);
        exit(2);
    }
    *p = end;
    return v;
}

// An optional trailing number (absent: dflt).
static long long opt_num(char** p, long long dflt) {
    while (**p == ' ' || **p == '\t') (*p)++;
    return **p && **p != '\n' ? num(p) : dflt;
}

static double real(char** p) {
    char* end;
    double v = strtod(*p, &end);
    if (end == *p) {
        fprintf(stderr, "vf_check: expected a real at \"%.20s\"\n", *p);
        exit(2);
    }
    *p = end;
    return v;
}

static vfeTime times(char** p) {
    vfeTime t;
    t.real_us = (int64_t)num(p);
    t.mono_us = (int64_t)num(p);
    return t;
}

static int wire(int action_index) { return vf_table.actions[action_index].id; }

int main(void) {
    char line[LINE_MAX_BYTES];
    char err[256];
    if (vf_checkTable(&vf_table, err, sizeof err) < 0) {
        printf("x %s\n", err);
        return 1;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);
    while (fgets(line, sizeof line, stdin)) {  // bound: input lines
        char* p = line + 1;
        vfeOut o;
        switch (line[0]) {
            case 'S': {
                int32_t q = (int32_t)num(&p);
                int8_t v[VF_MAX_PROPS] = {0};
                for (int i = 0; i < vf_table.nprops; i++) v[i] = (int8_t)num(&p);  // bound: nprops
                if (q < 0 || q >= vf_table.nstates) {
                    printf("x state %d\n", (int)q);
                    break;
                }
                uint32_t bits, unc;
                vf_pack(v, vf_table.nprops, &bits, &unc);
                vfDecision d;
                vf_step(&vf_table, q, bits, unc, &d);
                printf("s %d %d %d %d\n", (int)d.state_to, (int)d.edge, wire(d.action), (int)d.kind);
                break;
            }
            case 'I': {
                vfeTime t = times(&p);
                vfeConfig c;
                c.stale_us = (int64_t)num(&p) * 1000;
                c.max_skew_us = (int64_t)num(&p) * 1000;
                c.action_timeout_ms = (int32_t)num(&p);
                c.p_min = real(&p);
                c.allow_unverified = (int)num(&p);
                c.calib_override = 0;
                c.calib_digest = 0;
                c.session = (int64_t)opt_num(&p, 0);
                c.wait_arm = 0;
                int rc = vfe_init(&E, &vf_table, &c, t, err, sizeof err);
                printf("i %d%s%s\n", rc, rc ? " " : "", rc ? err : "");
                break;
            }
            case 'P': {
                vfeTime t = times(&p);
                vfeProps m;
                memset(&m, 0, sizeof m);
                m.seq = (int64_t)num(&p);
                m.utime = (int64_t)num(&p);
                m.schema = (int64_t)strtoull(p, &p, 0);
                m.nprops = (int32_t)num(&p);
                int n = m.nprops < 0 ? 0 : (m.nprops > VF_MAX_PROPS ? VF_MAX_PROPS : m.nprops);
                for (int i = 0; i < n; i++) m.value[i] = (int8_t)num(&p);  // bound: VF_MAX_PROPS
                for (int i = 0; i < n; i++) m.score[i] = (float)real(&p);  // bound: VF_MAX_PROPS
                while (*p == ' ' || *p == '\t') p++;
                m.calib = *p && *p != '\n' ? (int64_t)strtoull(p, &p, 0) : (int64_t)vf_table.calib_digest;
                int rc = vfe_onProps(&E, &m, t, &o);
                LAST = o;
                printf("p %d %d %d %d %d %d %d %lld %d %d %lld %d %d %d\n", rc, o.decided, (int)o.decision.state_from,
                       (int)o.decision.state_to, (int)o.decision.edge, o.decided ? wire(o.decision.action) : 0,
                       (int)o.decision.kind, (long long)o.dec_seq, o.stale, o.command, (long long)o.cmd.seq,
                       (int)o.cmd.action, (int)o.cmd.timeout_ms, (int)E.mode);
                break;
            }
            case 'E':
                vfe_onPropsError(&E, (int)num(&p));
                printf("e %d\n", (int)E.mode);
                break;
            case 'A': {
                vfeTime t = times(&p);
                int e = (int)num(&p);
                vftStatus s;
                memset(&s, 0, sizeof s);
                s.seq = (int64_t)num(&p);
                s.utime = (int64_t)num(&p);
                s.state = (int8_t)num(&p);
                s.error = (int32_t)num(&p);
                s.session = (int64_t)opt_num(&p, 0);
                int rc = vfe_onArmStatus(&E, e < 0 ? NULL : &s, e, t, &o);
                printf("a %d %d\n", rc, (int)E.mode);
                break;
            }
            case 'F': {
                vfeTime t = times(&p);
                int rc = vfe_sendFailed(&E, t, "send failed (vf_check)", &LAST);
                printf("f %d %d %d %lld %lld %lld %lld\n", rc, (int)E.mode, (int)E.state, (long long)E.n.decisions,
                       (long long)E.n.actions, (long long)E.cmd_seq, (long long)E.n.ignored);
                break;
            }
            case 'T': {
                vfeTime t = times(&p);
                vfe_tick(&E, t, &o);
                printf("t %d %s\n", (int)E.mode, E.fault[0] ? "fault" : "-");
                break;
            }
            case 'C': {
                const vfeCounters* c = &E.n;
                printf(
                    "c %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %lld %.17g %d %d %lld %lld %lld "
                    "%d\n",
                    (long long)c->received, (long long)c->rej_schema, (long long)c->rej_decode, (long long)c->rej_value,
                    (long long)c->rej_seq, (long long)c->rej_old, (long long)c->rej_arm, (long long)c->arm_received,
                    (long long)c->ignored, (long long)c->decisions, (long long)c->unc_steps, (long long)c->blocked,
                    (long long)c->stale, (long long)c->actions, (long long)c->n_certain, (long long)vfe_rejected(&E),
                    E.bound, (int)E.state, (int)E.mode, (long long)c->restarts, (long long)c->rej_calib,
                    (long long)c->n_crit, (int)E.beyond);
                break;
            }
            case 'H':
                printf("h %d %d %d 0x%016llx %d %.17g 0x%016llx %d %d %.17g\n", (int)vf_table.nprops,
                       (int)vf_table.nstates, (int)vf_table.initial, (unsigned long long)vf_table.schema,
                       (int)vf_table.verified, vf_table.has_calibration ? fmin(vf_table.p_t, vf_table.p_f) : 0.0,
                       (unsigned long long)vf_table.calib_digest, (int)vf_table.budget, (int)vf_table.on_budget,
                       vf_table.p_eval);
                break;
            case 'D': {
                double t = real(&p), f = real(&p);
                char sha[80] = "";
                if (sscanf(p, " %79s", sha) != 1 || !strcmp(sha, "-")) sha[0] = 0;
                printf("d 0x%016llx\n", (unsigned long long)vf_calibDigest(t, f, sha));
                break;
            }
            case 'M': {
                const vfdMonitor* m = &E.drift;
                printf("m %d %d %d %.17g %lld %lld %lld %lld %d %d %d %.17g", (int)m->fired, (int)m->signal,
                       (int)m->prop, m->stat, (long long)m->at_obs, (long long)m->n_obs, (long long)m->effect_checks,
                       (long long)m->contradictions, (int)m->last_action, (int)m->last_prop, (int)E.drifted,
                       vf_table.drift ? vf_table.drift_h : 0.0);
                for (int i = 0; i < vf_table.nprops; i++) printf(" %.17g", m->s_unc[i]);             // bound: nprops
                for (int i = 0; i < vf_table.nprops; i++) printf(" %.17g", m->s_eff[i]);             // bound: nprops
                for (int i = 0; i < vf_table.nprops; i++) printf(" %lld", (long long)m->contra[i]);  // bound: nprops
                printf("\n");
                break;
            }
            case '\n':
            case '#': break;
            default: printf("x unknown command %c\n", line[0]); break;
        }
    }
    return 0;
}
