// vf_main.c: vf-exec, the executor program. Command line, start-up, the poll loop
// (sense: props and arm status in; decide: vfe_onProps; act: command and decision out),
// status at >= 5 Hz, clean stop on SIGINT/SIGTERM. Everything is allocated before the loop.
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <inttypes.h>
#include <limits.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "transport.h"
#include "vf_exec.h"
#include "vf_inputs.h"
#include "vf_lcm.h"
#include "vf_table.h"

#ifndef VF_TABLE_INPUTS
#error "Regenerate this table (make gen): it records no inputs (issue 25, item 5)"
#endif

// What make gen read for this table (vf_table.h): --task-dir checks them (vf_inputs.h).
static const vfiInput k_inputs[VF_TABLE_NINPUTS > 0 ? VF_TABLE_NINPUTS : 1] = VF_TABLE_INPUTS;

#define VF_EXEC_VERSION "1"
#define MAX_POLL_FDS    2    // the LCM fd and the actuator backend's own fd
#define STATUS_MS_MAX   200  // status period limit: >= 5 Hz

// Allocation counter (runtime/vf_alloc.c, linked into the vf-exec-count variant only).
void vf_allocArm(void) __attribute__((weak));
long vf_allocCount(void) __attribute__((weak));
long vf_allocCountMain(void) __attribute__((weak));

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig) {
    (void)sig;
    g_stop = 1;
}

typedef struct {
    const char* url;
    vflChannels ch;
    int64_t stale_ms, skew_ms, action_timeout_ms, status_ms;
    double p_min;
    const char* transport;
    const char* transport_arg;
    int allow_unverified;
    int wait_arm;        // --wait-arm
    int calib_override;  // --calib-digest given
    uint64_t calib_digest;
    double duration_s;
    int64_t clock_offset_us;  // added to CLOCK_REALTIME (replay: the log's age, negative)
    int verbose;              // 0 quiet, 1 normal, 2 verbose, 3 every message
    int print_table;
    const char* key_path;  // --key: authenticate every message and CAN frame (NULL: UNAUTHENTICATED)
    int64_t sender_id;     // --sender-id: this executor's id in its messages
    int64_t fresh_ms;      // --fresh-ms: with a key, older messages are replays (0: off)
    const char* task_dir;  // --task-dir: refuse to start unless the table's inputs there are unchanged
    int64_t session;       // --session: the session to run as (0: this process's start time)
} Options;

static struct {
    Options o;
    vfeExec e;
    vftLink link;
    vfkKey key;
    const vftBackend* backend;
    int64_t t0_mono;
    int io_error;
    char io_why[VFE_FAULT_MAX];  // the first I/O error, the FAULT reason on the way out
} G;

// --- clock and log ------------------------------------------------------------------------

static int64_t clock_us(clockid_t id) {
    struct timespec ts;
    if (clock_gettime(id, &ts) != 0) {
        perror("vf-exec: clock_gettime");
        exit(1);
    }
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static void io_fail(const char* what);

// issue 25 item 6: the core is proved for clocks in [0, VF_CLOCK_MAX_US] only (vf_core.h); a clock
// outside (a wall clock stepped back before 1970 + |--clock-offset-us|) ends the run as an I/O
// error, and the core sees the nearest bound meanwhile.
static int64_t proved_clock(int64_t us) {
    if (us >= 0 && us <= VF_CLOCK_MAX_US) return us;
    io_fail("clock outside [0, 2^62] us");  // the proof's range
    return us < 0 ? 0 : VF_CLOCK_MAX_US;
}

static vfeTime now(void) {
    vfeTime t = {proved_clock(clock_us(CLOCK_REALTIME) + G.o.clock_offset_us), proved_clock(clock_us(CLOCK_MONOTONIC))};
    return t;
}

static void clocks(int64_t* real_us, int64_t* mono_us) {  // the transport layer's (vflAuth.now)
    vfeTime t = now();
    *real_us = t.real_us;
    *mono_us = t.mono_us;
}

// One log line on stderr, prefixed with seconds since start, at verbosity >= level.
__attribute__((format(printf, 2, 3))) static void logf_(int level, const char* fmt, ...) {
    if (G.o.verbose < level) return;
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    int64_t t = clock_us(CLOCK_MONOTONIC) - G.t0_mono;
    fprintf(stderr, "vf-exec [%4" PRId64 ".%03" PRId64 "] %s\n", t / 1000000, (t / 1000) % 1000, line);
}

// --- command line -------------------------------------------------------------------------

static void usage(FILE* f) {
    fprintf(f,
            "usage: vf-exec [OPTIONS]\n"
            "Runs the controller table of task \"%s\" (IR sha256 %.16s..., %s) over LCM: reads\n"
            "proposition messages, steps the table (docs/design.md section 5), commands the arm, reports status.\n"
            "\n"
            "  -u, --lcm-url URL             LCM provider (default $LCM_DEFAULT_URL, else\n"
            "                                %s)\n"
            "      --props-channel NAME      proposition input (default VF_PROPS)\n"
            "      --action-channel NAME     one action_t per decision (default VF_ACTION)\n"
            "      --status-channel NAME     exec_status_t at >= 5 Hz (default VF_EXEC_STATUS)\n"
            "      --arm-cmd-channel NAME    arm_cmd_t out, LCM transport (default VF_ARM_CMD)\n"
            "      --arm-status-channel NAME arm_status_t in, LCM transport (default VF_ARM_STATUS)\n"
            "      --stale-ms MS             props captured more than MS ago count as U (default 1000)\n"
            "      --action-timeout-ms MS    FAULT deadline for every action (default: each action's\n"
            "                                timeout_ms from the task package)\n"
            "      --max-skew-ms MS          reject props captured, and arm reports stamped, more than MS in\n"
            "                                the future (default 1000; 0 = off, for a simulator not running\n"
            "                                in real time). An arm report stamped before its command was\n"
            "                                sent is rejected whatever MS is\n"
            "      --status-ms MS            status period, 1..%d (default 100)\n"
            "      --p-min P                 per-evaluation rate of the bound p^N_crit, in [0, 1] (default: the\n"
            "                                table's calibration, %s)\n"
            "      --transport NAME          actuator backend: lcm (default) or can (if built in)\n"
            "      --transport-arg ARG       the backend's argument (lcm: its own LCM URL; can: interface)\n"
            "      --can IFACE               SocketCAN actuator on IFACE (= --transport can --transport-arg IFACE)\n"
            "      --key FILE                authenticate messages with the deployment key in FILE (64 hex\n"
            "                                digits, mode 0600; core/authkey.py): props and arm status without\n"
            "                                a right tag, or replayed, are dropped (rej_auth, rej_mac,\n"
            "                                rej_replay); every message sent is tagged; CAN frames carry a\n"
            "                                SecOC authenticator (docs/can.md). Without: UNAUTHENTICATED\n"
            "      --sender-id N             this executor's id in the messages it sends, 1..2147483647 (default 1)\n"
            "      --fresh-ms MS             with --key: messages captured more than MS ago are replays\n"
            "                                (default %d; 0 = off, for a simulator not in real time)\n"
            "      --allow-unverified        run a table marked UNVERIFIED; says so in status and log\n"
            "      --wait-arm                command nothing until an arm report stamped after start says\n"
            "                                the arm is not BUSY (a restarted executor: docs/run.md)\n"
            "      --session US              the session in every command, the one arm reports must name\n"
            "                                (default: the start time [us]; a replay: the recorded one's)\n"
            "      --calib-digest HEX        accept props of this calibration digest instead of the table's\n"
            "                                (0x%016llx: thresholds and calibration file of make gen): a\n"
            "                                what-if replay with other thresholds; p_min is then 0 unless\n"
            "                                --p-min; says so in status and log\n"
            "      --duration-s S            stop after S seconds (default 0: until SIGINT/SIGTERM)\n"
            "      --clock-offset-us US      add US to the wall clock the executor compares capture times\n"
            "                                with and stamps its messages with (replay of a log: its age,\n"
            "                                negative; default 0); refused where the clock would be\n"
            "                                negative or beyond 2^62 us, outside what the proof covers\n"
            "  -v, --verbose                 log every decision (twice: every message and rejection)\n"
            "  -q, --quiet                   log errors only\n"
            "      --task-dir DIR            the task package the table was generated from: refuse to start\n"
            "                                unless each input make gen read there (task.yaml, model,\n"
            "                                transcript, calibration) has the SHA-256 the table records\n"
            "                                (make run passes it; without it the inputs are not checked)\n"
            "      --print-table             print the table and exit\n"
            "      --version                 print the executor and table identity and exit\n"
            "  -h, --help                    this text\n"
            "\n"
            "Channel names are [A-Za-z0-9_-]. Exit status: 0 clean stop, 1 run-time failure, 2 bad usage\n"
            "or refused table.\n",
            vf_table.task, vf_table.ir_hash, vf_table.verified ? "verified" : "UNVERIFIED", VFL_URL_DEFAULT,
            STATUS_MS_MAX, vf_table.has_calibration ? "calibrated" : "none: 0", VFK_FRESH_US_DEFAULT / 1000,
            (unsigned long long)vf_table.calib_digest);
}

static int bad(const char* opt, const char* val, const char* want) {
    fprintf(stderr, "vf-exec: %s: \"%s\" %s (see --help)\n", opt, val ? val : "", want);
    return 2;
}

static int parse_int(const char* opt, const char* s, int64_t lo, int64_t hi, int64_t* out) {
    char* end = NULL;
    errno = 0;
    long long v = s ? strtoll(s, &end, 10) : 0;
    if (!s || !*s || *end || errno || v < lo || v > hi) {
        char want[96];
        snprintf(want, sizeof want, "is not an integer in %" PRId64 "..%" PRId64, lo, hi);
        return bad(opt, s, want);
    }
    *out = v;
    return 0;
}

static int parse_real(const char* opt, const char* s, double lo, double hi, double* out) {
    char* end = NULL;
    errno = 0;
    double v = s ? strtod(s, &end) : 0.0;
    if (!s || !*s || *end || errno || !(v >= lo && v <= hi)) {
        char want[96];
        snprintf(want, sizeof want, "is not a number in [%g, %g]", lo, hi);
        return bad(opt, s, want);
    }
    *out = v;
    return 0;
}

// Parse argv into o. Returns 0 to run, 1 to exit 0 (help, version), 2 on bad usage.
static int parse_args(int argc, char** argv, Options* o) {
    const char* env = getenv("LCM_DEFAULT_URL");
    o->url = env && *env ? env : VFL_URL_DEFAULT;
    o->ch.props = "VF_PROPS";
    o->ch.action = "VF_ACTION";
    o->ch.status = "VF_EXEC_STATUS";
    o->ch.arm_cmd = "VF_ARM_CMD";
    o->ch.arm_status = "VF_ARM_STATUS";
    o->stale_ms = 1000;
    o->skew_ms = 1000;
    o->action_timeout_ms = 0;
    o->status_ms = 100;
    o->p_min = -1.0;
    o->transport = "lcm";
    o->verbose = 1;
    o->sender_id = 1;
    o->fresh_ms = VFK_FRESH_US_DEFAULT / 1000;
    for (int i = 1; i < argc; i++) {  // bound: argc
        const char* a = argv[i];
        const char* v = i + 1 < argc ? argv[i + 1] : NULL;
        int rc = 0;
#define NEEDS_VALUE()                                                                                                  \
    do {                                                                                                               \
        if (!v) return bad(a, "", "needs a value");                                                                    \
        i++;                                                                                                           \
    } while (0)
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage(stdout);
            return 1;
        } else if (!strcmp(a, "--version")) {
            printf("vf-exec %s; table format %d; task %s; IR sha256 %s; %s; generator %s\n", VF_EXEC_VERSION,
                   VF_TABLE_FORMAT, vf_table.task, vf_table.ir_hash, vf_table.verified ? "verified" : "UNVERIFIED",
                   vf_table.generator);
            printf("calibration digest 0x%016llx; file %s; sha256 %s; t %.17g; f %.17g\n",
                   (unsigned long long)vf_table.calib_digest, vf_table.calib_file[0] ? vf_table.calib_file : "none",
                   vf_table.calib_sha256[0] ? vf_table.calib_sha256 : "none", vf_table.t, vf_table.f);
            printf("generator sources sha256 %s\n", VF_TABLE_GENERATOR_SHA256[0] ? VF_TABLE_GENERATOR_SHA256 : "none");
            for (int k = 0; k < VF_TABLE_NINPUTS; k++)  // bound: the table's inputs
                printf("input %s sha256 %s\n", k_inputs[k].file, k_inputs[k].sha256[0] ? k_inputs[k].sha256 : "absent");
            return 1;
        } else if (!strcmp(a, "-u") || !strcmp(a, "--lcm-url")) {
            NEEDS_VALUE();
            if (!*v) return bad(a, v, "is not an LCM URL");
            o->url = v;
        } else if (!strcmp(a, "--props-channel") || !strcmp(a, "--action-channel") || !strcmp(a, "--status-channel") ||
                   !strcmp(a, "--arm-cmd-channel") || !strcmp(a, "--arm-status-channel")) {
            NEEDS_VALUE();
            if (!vfl_channelOk(v)) return bad(a, v, "is not a channel name ([A-Za-z0-9_-], at most 63 bytes)");
            if (a[2] == 'p')
                o->ch.props = v;
            else if (a[2] == 's')
                o->ch.status = v;
            else if (!strcmp(a, "--action-channel"))
                o->ch.action = v;
            else if (!strcmp(a, "--arm-cmd-channel"))
                o->ch.arm_cmd = v;
            else
                o->ch.arm_status = v;
        } else if (!strcmp(a, "--stale-ms")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 1, 600000, &o->stale_ms);
        } else if (!strcmp(a, "--action-timeout-ms")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 1, 3600000, &o->action_timeout_ms);
        } else if (!strcmp(a, "--max-skew-ms")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 0, 600000, &o->skew_ms);
        } else if (!strcmp(a, "--status-ms")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 1, STATUS_MS_MAX, &o->status_ms);
        } else if (!strcmp(a, "--p-min")) {
            NEEDS_VALUE();
            rc = parse_real(a, v, 0.0, 1.0, &o->p_min);
        } else if (!strcmp(a, "--transport")) {
            NEEDS_VALUE();
            if (!vft_find(v))
                return bad(
                    a, v, &vft_can ? "is not a transport (lcm, can)" : "is not a transport (lcm; can is not built in)");
            o->transport = v;
        } else if (!strcmp(a, "--transport-arg")) {
            NEEDS_VALUE();
            o->transport_arg = v;
        } else if (!strcmp(a, "--can")) {  // SocketCAN actuator (runtime/can_*.c)
            NEEDS_VALUE();
            if (!vft_find("can")) return bad(a, v, "cannot be used: this vf-exec is built without SocketCAN");
            if (!*v) return bad(a, v, "is not a CAN interface name");
            o->transport = "can";
            o->transport_arg = v;
        } else if (!strcmp(a, "--key")) {
            NEEDS_VALUE();
            if (!*v) return bad(a, v, "is not a key file path");
            o->key_path = v;
        } else if (!strcmp(a, "--sender-id")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 1, INT32_MAX, &o->sender_id);
        } else if (!strcmp(a, "--fresh-ms")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 0, 86400000, &o->fresh_ms);
        } else if (!strcmp(a, "--allow-unverified")) {
            o->allow_unverified = 1;
        } else if (!strcmp(a, "--wait-arm")) {
            o->wait_arm = 1;
        } else if (!strcmp(a, "--session")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, 1, INT64_MAX, &o->session);
        } else if (!strcmp(a, "--calib-digest")) {
            NEEDS_VALUE();
            char* end = NULL;
            errno = 0;
            unsigned long long d = strtoull(v, &end, 16);
            if (!*v || *v == '-' || *end || errno) return bad(a, v, "is not a hexadecimal 64-bit digest");
            o->calib_override = 1;
            o->calib_digest = (uint64_t)d;
        } else if (!strcmp(a, "--duration-s")) {
            NEEDS_VALUE();
            rc = parse_real(a, v, 0.0, 1e7, &o->duration_s);
        } else if (!strcmp(a, "--task-dir")) {
            NEEDS_VALUE();
            if (!*v) return bad(a, v, "is not a folder");
            o->task_dir = v;
        } else if (!strcmp(a, "--clock-offset-us")) {
            NEEDS_VALUE();
            rc = parse_int(a, v, -4000000000000000LL, 4000000000000000LL, &o->clock_offset_us);
            int64_t wall = clock_us(CLOCK_REALTIME);
            if (!rc && (wall + o->clock_offset_us < 0 || wall + o->clock_offset_us > VF_CLOCK_MAX_US))
                rc = bad(a, v,
                         "puts the executor's clock outside [0, 2^62] us, the clocks the proof covers "
                         "(a negative clock: the offset is older than the wall clock)");
        } else if (!strcmp(a, "-v") || !strcmp(a, "--verbose")) {
            o->verbose++;
        } else if (!strcmp(a, "-vv")) {
            o->verbose += 2;
        } else if (!strcmp(a, "-q") || !strcmp(a, "--quiet")) {
            o->verbose = 0;
        } else if (!strcmp(a, "--print-table")) {
            o->print_table = 1;
        } else {
            return bad("argument", a, "is not an option of vf-exec");
        }
#undef NEEDS_VALUE
        if (rc) return rc;
    }
    return 0;
}

static void print_table(const vfTable* t) {
    printf("task %s, IR sha256 %s, %s, %s\n", t->task, t->ir_hash, t->verified ? "verified" : "UNVERIFIED",
           t->generator);
    printf("schema 0x%016" PRIx64 ", %d props:", t->schema, (int)t->nprops);
    for (int i = 0; i < t->nprops; i++) printf(" %s", t->props[i]);  // bound: nprops
    printf("\n");
    for (int q = 0; q < t->nstates; q++) {  // bound: nstates
        const vfState* s = &t->states[q];
        printf("%s%s (step %d): %s\n", s->name, q == t->initial ? " (initial)" : "", (int)s->step, s->text);
        for (int k = 0; k < s->nedges; k++) {  // bound: nedges
            const vfEdge* e = &t->edges[s->edge0 + k];
            printf("  e%d [%s] / %s -> %s (rule %s)\n", k, e->guard, t->actions[e->action].name, t->states[e->dst].name,
                   e->rule);
        }
    }
}

// An I/O error ends the main loop; the first one is the FAULT reason of the last status.
static void io_fail(const char* what) {
    if (!G.io_error) snprintf(G.io_why, sizeof G.io_why, "I/O error: %s", what);
    G.io_error = 1;
}

// --- events -------------------------------------------------------------------------------

// FAULT is for good (transport.h cancel): once, before the heartbeat that says FAULT, the backend
// forgets the open command and tells the actuator to stop it (issue 25, item 1).
static void cancel_on_fault(void) {
    static int cancelled;
    if (G.e.mode != VFE_FAULT || cancelled || G.backend->cancel == NULL) return;
    cancelled = 1;
    if (G.backend->cancel(&G.link) < 0) io_fail("cancelling the open command (actuator)");
}

static void publish_status(vfeTime t) {
    cancel_on_fault();
    if (vfl_publishStatus(t.real_us, &G.e) < 0) io_fail("publishing the status (LCM)");
    vftHeartbeat hb = {t.real_us, G.e.state, G.e.mode, G.e.cmd_seq};
    if (G.backend->heartbeat(&G.link, &hb) < 0) {
        logf_(0, "ERROR: %s heartbeat failed: %s", G.backend->name, strerror(errno));
        io_fail("sending the heartbeat to the actuator");
    }
}

static void log_mode(const vfeOut* out) {
    if (!out->mode_changed) return;
    if (G.e.mode == VFE_FAULT) {
        logf_(0, "FAULT in %s: %s (no further actions until restart)", G.e.table->states[G.e.state].name, G.e.fault);
    } else if (G.e.mode == VFE_BUDGET) {
        char why[VFE_FAULT_MAX];
        vfe_why(&G.e, why, (int)sizeof why);
        logf_(0,
              "BUDGET in %s: %s > the budget the guarantee was computed for: the decision is not taken "
              "(no further actions until restart; task.yaml guarantee.on_budget)",
              G.e.table->states[G.e.state].name, why);
    } else if (G.e.mode == VFE_DRIFT) {
        char why[VFE_FAULT_MAX];
        vfe_why(&G.e, why, (int)sizeof why);
        logf_(0,
              "DRIFT in %s: %s: perception no longer looks like its calibration; the message is not acted on "
              "(no further actions until a person restarts vf-exec; task.yaml guarantee.on_drift)",
              G.e.table->states[G.e.state].name, why);
    } else
        logf_(1, "mode %s -> %s", vfe_modeName(out->mode_before), vfe_modeName(G.e.mode));
}

// Send the command of out; 1 sent. A failed send is no action: the executor undoes the decision
// (the state stays, actions and cmd_seq do not count it, no action_t is published) and FAULTs.
static int send_command(vfeTime t, vfeOut* out) {
    int src = G.backend->send(&G.link, &out->cmd);
    if (src >= 0) return 1;
    char why[256];  // truncated to VFE_FAULT_MAX
    snprintf(why, sizeof why, "sending %s (cmd %" PRId64 ") failed (%d)", out->cmd.name, out->cmd.seq, src);
    logf_(0, "ERROR: %s: %s; the decision is undone, state %s", why, src == -VFT_EIO ? strerror(errno) : "bad command",
          G.e.table->states[out->decision.state_from].name);
    (void)vfe_sendFailed(&G.e, t, why, out);
    return 0;
}

static int on_props(void* user, const vfeProps* p, int err) {
    (void)user;
    vfeTime t = now();
    if (err < 0) {
        vfe_onPropsError(&G.e, -err);
        logf_(3, "props rejected: %s", vfe_reasonName(-err));
        return 0;
    }
    vfeOut out;
    int rc = vfe_onProps(&G.e, p, t, &out);
    if (rc < 0) {
        logf_(3, "props #%" PRId64 " rejected: %s", p->seq, vfe_reasonName(-rc));
    } else if (rc == VFE_IGNORED) {
        logf_(3, "props #%" PRId64 " ignored (%s)", p->seq, vfe_modeName(G.e.mode));
    } else if (rc == VFE_HALTED) {
        logf_(1, "props #%" PRId64 " not decided on: BUDGET", p->seq);
    } else if (rc == VFE_DRIFTED) {
        logf_(1, "props #%" PRId64 " not decided on: DRIFT", p->seq);
    }
    static int drift_warned;  // on_drift warn: said once, flagged in every status
    if (G.e.drift.fired && !G.e.drifted && !drift_warned) {
        char why[VFE_FAULT_MAX];
        vfe_why(&G.e, why, (int)sizeof why);
        drift_warned = 1;
        logf_(0, "WARNING: %s: going on (task.yaml guarantee.on_drift: warn; drift in every status)", why);
    }
    static int warned;  // on_budget warn: said once, flagged in every status
    if (G.e.beyond && !warned) {
        warned = 1;
        logf_(0,
              "WARNING: N_crit %" PRId64 " exceeds the budget %d: beyond the printed guarantee, going on "
              "(task.yaml guarantee.on_budget: warn; beyond_guarantee in every status)",
              G.e.n.n_crit, (int)G.e.table->budget);
    }
    if (out.decided) {
        const vfTable* tb = G.e.table;
        const vfDecision* d = &out.decision;
        if (out.command && !send_command(t, &out)) {  // act first: the command, then the decision record
            log_mode(&out);
            publish_status(t);
            return 1;  // accepted, not acted on: no decision to record
        }
        if (vfl_publishAction(t.real_us, &out) < 0) io_fail("publishing the decision (LCM)");
        const vfState* s = &tb->states[d->state_from];
        if (d->kind == VF_TAKE && (d->state_to != d->state_from || d->action != 0)) {
            const vfEdge* e = &tb->edges[s->edge0 + d->edge];
            logf_(1,
                  "%s -> %s [%s / %s] props #%" PRId64 " N=%" PRId64 " N_crit=%" PRId64
                  " bound=%.4g; step %d: \"%.60s\"%s",
                  s->name, tb->states[d->state_to].name, e->guard, tb->actions[d->action].name, out.props_seq,
                  G.e.n.n_certain, G.e.n.n_crit, G.e.bound, (int)s->step, s->text, out.command ? " (commanded)" : "");
        } else {
            logf_(2, "%s %s props #%" PRId64 "%s", s->name, vfe_kindName(d->kind), out.props_seq,
                  out.stale ? " (stale: all U)" : "");
        }
    }
    log_mode(&out);
    if (out.mode_changed) publish_status(t);
    return rc >= 0 ? 1 : 0;
}

// A rejected report: said at the normal level when it is a DONE or FAILED of the open command
// (dropping it may end in the timeout's FAULT) or has a bad time, else only with -vv.
static void log_arm_rejected(const vftStatus* st, int rc, vfeTime t) {
    int final = st->seq == G.e.cmd_seq && st->seq > 0 && (st->state == VFT_DONE || st->state == VFT_FAILED);
    logf_(final || rc == -VFE_ATIME ? 1 : 2,
          "arm status rejected (%s): seq %" PRId64 " session %" PRId64 " state %d utime %" PRId64 " (now %" PRId64
          ", last command %" PRId64 " of session %" PRId64 " sent at %" PRId64 ")",
          vfe_armReasonName(-rc), st->seq, st->session, (int)st->state, st->utime, t.real_us, G.e.cmd_seq,
          G.e.cfg.session, G.e.cmd_utime);
}

static int on_arm_status(void* user, const vftStatus* st, int err) {
    (void)user;
    vfeTime t = now();
    vfeOut out;
    int64_t started = G.e.cmd_utime;
    if (err == -VFT_ESILENT) {  // the transport lost the actuator's heartbeat (CAN): FAULT now
        memset(&out, 0, sizeof out);
        out.mode_before = G.e.mode;
        vfe_fault(&G.e, t, "arm silent: heartbeat lost", &out);
        log_mode(&out);
        if (out.mode_changed) publish_status(t);
        return 0;
    }
    int rc = vfe_onArmStatus(&G.e, st, err, t, &out);
    if (rc < 0 && (err < 0 || !st))
        logf_(2, "arm status rejected: malformed (transport error %d)", err);
    else if (rc < 0)
        log_arm_rejected(st, rc, t);
    if (rc == 1) logf_(1, "arm DONE cmd %" PRId64 " after %.3f s", st->seq, (double)(t.real_us - started) / 1e6);
    log_mode(&out);
    if (out.mode_changed) publish_status(t);
    return rc >= 0 ? 1 : 0;
}

// --- main ---------------------------------------------------------------------------------

// The session this executor commands in, and arm reports must name (vftCmd.session,
// vftStatus.session): --session (a replay runs as the recorded executor), else the start time.
static int64_t session_of(const Options* o) { return o->session > 0 ? o->session : now().real_us; }

int main(int argc, char** argv) {
    G.t0_mono = clock_us(CLOCK_MONOTONIC);
    int rc = parse_args(argc, argv, &G.o);
    if (rc) return rc == 1 ? 0 : 2;
    if (G.o.print_table) {
        char err[256];
        if (vf_checkTable(&vf_table, err, sizeof err) < 0) {
            fprintf(stderr, "vf-exec: bad table: %s\n", err);
            return 2;
        }
        print_table(&vf_table);
        return 0;
    }

    if (G.o.task_dir) {  // issue 25 item 5: what runs is what was proved, for these inputs
        char ierr[VFI_PATH_MAX + 256];
        if (vfk_init() < 0) {
            fprintf(stderr, "vf-exec: libsodium cannot start: the table's inputs cannot be checked\n");
            return 1;
        }
        if (vfi_check(G.o.task_dir, k_inputs, VF_TABLE_NINPUTS, ierr, (int)sizeof ierr) < 0) {
            fprintf(stderr, "vf-exec: the table was generated from other inputs: %s: run make gen TASK=%s\n", ierr,
                    G.o.task_dir);
            return 2;
        }
    }

    vfeConfig cfg = {G.o.stale_ms * 1000, G.o.skew_ms * 1000,   (int32_t)G.o.action_timeout_ms,
                     G.o.p_min,           G.o.allow_unverified, G.o.calib_override,
                     G.o.calib_digest,    session_of(&G.o),     G.o.wait_arm};
    char err[256];
    if (vfe_init(&G.e, &vf_table, &cfg, now(), err, sizeof err) < 0) {
        fprintf(stderr, "vf-exec: %s\n", err);
        return 2;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    if (sigemptyset(&sa.sa_mask) != 0 || sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        perror("vf-exec: sigaction");
        return 1;
    }
    if (G.o.key_path && vfk_open(&G.key, G.o.key_path, err, sizeof err) < 0) {
        fprintf(stderr, "vf-exec: --key: %s\n", err);
        return 2;
    }
    vflAuth auth = {G.o.key_path ? &G.key : NULL, (int32_t)G.o.sender_id, G.o.fresh_ms * 1000, G.o.stale_ms * 1000,
                    clocks};
    vfl_setAuth(&auth);
    if (vfl_open(G.o.url, &G.o.ch, on_props, NULL) < 0) return 1;
    G.backend = vft_find(G.o.transport);
    vftOptions topt = {G.o.transport_arg, G.o.ch.arm_cmd,
                       G.o.ch.arm_status, (!strcmp(G.o.transport, "lcm") && !G.o.transport_arg) ? vfl_lcm() : NULL,
                       on_arm_status,     NULL,
                       G.o.verbose,       G.o.key_path ? &G.key : NULL};
    int trc = G.backend->open(&G.link, &topt);
    if (trc < 0) {
        fprintf(stderr, "vf-exec: opening transport %s (%s) failed (%d)\n", G.backend->name,
                G.o.transport_arg ? G.o.transport_arg : "default", trc);
        vfl_close();
        return 1;
    }
    const vfTable* t = &vf_table;
    logf_(1, "task %s, table IR %.16s, %s, %d states, %d props, schema 0x%016" PRIx64, t->task, t->ir_hash,
          t->verified ? "verified" : "UNVERIFIED (--allow-unverified)", (int)t->nstates, (int)t->nprops, t->schema);
    if (G.o.task_dir)
        logf_(1, "inputs: the %d files make gen read are unchanged in %s", VF_TABLE_NINPUTS, G.o.task_dir);
    else
        logf_(1, "inputs: not checked (no --task-dir): the table is trusted to be the one its build installed");
    logf_(1, "LCM %s; props on %s; transport %s%s%s; stale %" PRId64 " ms; p_min %.6g%s", G.o.url, G.o.ch.props,
          G.backend->name, G.o.transport_arg ? " " : "", G.o.transport_arg ? G.o.transport_arg : "", G.o.stale_ms,
          G.e.cfg.p_min, G.o.p_min >= 0 ? " (--p-min)" : (t->has_calibration ? " (calibration)" : " (uncalibrated)"));
    if (!t->verified) logf_(0, "WARNING: running an UNVERIFIED table (--allow-unverified)");
    if (G.o.key_path)
        logf_(1,
              "authenticated: messages tagged and checked with the key in %s (sender id %" PRId64 ", fresh %" PRId64
              " ms)",
              G.o.key_path, G.o.sender_id, G.o.fresh_ms);
    else
        fprintf(stderr,
                "vf-exec: WARNING: running UNAUTHENTICATED (no --key): any host on the network can "
                "publish props and arm status\n");
    logf_(1, "calibration digest 0x%016llx (%s, sha256 %.16s, t %g, f %g): props carrying another are refused",
          (unsigned long long)t->calib_digest, t->calib_file[0] ? t->calib_file : "no calibration file",
          t->calib_sha256[0] ? t->calib_sha256 : "none", t->t, t->f);
    if (G.e.calib != t->calib_digest)
        logf_(0,
              "WARNING: accepting props of calibration digest 0x%016llx instead (--calib-digest): the table's "
              "p_t, p_f do not apply",
              (unsigned long long)G.e.calib);
    logf_(1, "session %" PRId64 " (start time, in every arm command)%s", G.e.cfg.session,
          G.e.cfg.wait_arm ? "; no command until the arm is seen free (--wait-arm)" : "");
    logf_(1, "start in %s (step %d: \"%.60s\")", t->states[G.e.state].name, (int)t->states[G.e.state].step,
          t->states[G.e.state].text);

    vfeTime t0 = now();
    publish_status(t0);
    int64_t next_status = t0.mono_us + G.o.status_ms * 1000;
    int64_t end_mono = G.o.duration_s > 0 ? t0.mono_us + (int64_t)(G.o.duration_s * 1e6) : INT64_MAX;
    if (vf_allocArm) vf_allocArm();  // start-up is over: from here on nothing may allocate

    struct pollfd fds[MAX_POLL_FDS];
    while (!g_stop && !G.io_error) {  // bound: runs until a signal, --duration-s or an I/O error
        int nfds = 0;
        fds[nfds].fd = vfl_fd();
        fds[nfds++].events = POLLIN;
        int tfd = G.backend->fd(&G.link);
        if (tfd >= 0) {
            fds[nfds].fd = tfd;
            fds[nfds++].events = POLLIN;
        }
        vfeTime tn = now();
        int64_t wait_us = next_status - tn.mono_us;
        if (end_mono - tn.mono_us < wait_us) wait_us = end_mono - tn.mono_us;
        int timeout_ms = wait_us <= 0 ? 0 : (int)((wait_us + 999) / 1000);
        int n = poll(fds, (nfds_t)nfds, timeout_ms);
        if (n < 0) {
            if (errno == EINTR) continue;
            logf_(0, "ERROR: poll: %s", strerror(errno));
            io_fail("poll");
            break;
        }
        if (n > 0 && (fds[0].revents & (POLLIN | POLLERR | POLLHUP))) {
            if (vfl_handle() < 0) io_fail("receiving (LCM)");
        }
        if (n > 0 && nfds > 1 && (fds[1].revents & (POLLIN | POLLERR | POLLHUP))) {
            if (G.backend->handle(&G.link) < 0) {
                logf_(0, "ERROR: transport %s failed", G.backend->name);
                io_fail("receiving from the actuator");
            }
        }
        tn = now();
        vfeOut out;
        vfe_tick(&G.e, tn, &out);
        log_mode(&out);
        if (out.mode_changed || tn.mono_us >= next_status) {
            publish_status(tn);
            if (tn.mono_us >= next_status) next_status += G.o.status_ms * 1000;
            if (next_status <= tn.mono_us) next_status = tn.mono_us + G.o.status_ms * 1000;
        }
        if (tn.mono_us >= end_mono) break;
    }

    if (G.io_error && G.e.mode != VFE_FAULT) {  // the last status says why nothing acts any more
        vfeOut out;
        memset(&out, 0, sizeof out);
        vfe_fault(&G.e, now(), G.io_why, &out);
        log_mode(&out);
    }
    long allocs = vf_allocCount ? vf_allocCount() : -1;
    long allocs_main = vf_allocCountMain ? vf_allocCountMain() : -1;
    publish_status(now());
    const vfeCounters* c = &G.e.n;
    const vflCounters* k = vfl_counters();
    logf_(1,
          "transport: %s; props dropped auth %" PRId64 ", mac %" PRId64 ", replay %" PRId64 ", sender %" PRId64
          "; arm status dropped auth %" PRId64 ", mac %" PRId64 ", replay %" PRId64 ", sender %" PRId64
          "; props gap %" PRId64 "; following props sender %d, arm sender %d",
          G.o.key_path ? "authenticated" : "UNAUTHENTICATED", k->rej_auth, k->rej_mac, k->rej_replay, k->rej_sender,
          k->arm_rej_auth, k->arm_rej_mac, k->arm_rej_replay, k->arm_rej_sender, k->props_gap, (int)k->props_sender,
          (int)k->arm_sender);
    logf_(1,
          "stop (%s) in %s, mode %s: received %" PRId64 ", rejected %" PRId64 " (schema %" PRId64 ", decode %" PRId64
          ", value %" PRId64 ", seq %" PRId64 ", old %" PRId64 ", calib %" PRId64 ", arm %" PRId64 "), ignored %" PRId64
          ", decisions %" PRId64 ", unc %" PRId64 ", blocked %" PRId64 ", stale %" PRId64 ", actions %" PRId64
          ", N %" PRId64 ", N_crit %" PRId64 " of budget %d%s, bound %.6g",
          g_stop ? "signal" : (G.io_error ? "I/O error" : "duration"), G.e.table->states[G.e.state].name,
          vfe_modeName(G.e.mode), c->received + vfl_propsDropped(),
          vfe_rejected(&G.e) + vfl_propsDropped() + vfl_armDropped(), c->rej_schema, c->rej_decode, c->rej_value,
          c->rej_seq, c->rej_old, c->rej_calib, c->rej_arm, c->ignored, c->decisions, c->unc_steps, c->blocked,
          c->stale, c->actions, c->n_certain, c->n_crit, (int)G.e.table->budget,
          G.e.beyond ? " (BEYOND the guarantee)" : "", G.e.bound);
    if (allocs >= 0) logf_(0, "allocations after start-up: %ld (main thread %ld)", allocs, allocs_main);
    G.backend->close(&G.link);
    vfl_close();
    vfk_wipe(&G.key);
    return G.io_error ? 1 : 0;
}
