// props_pub: a stand-in for perception in the CAN guest tests. Publishes props_t on VF_PROPS.
//
//   props_pub --lcm-url URL --calib-digest HEX --props a,b,c,d --file PATH [--period-ms 100] [--duration-s S]
//     every PERIOD ms, captured "now", with the values read from a small file each period, so a
//     test script steers the executor by rewriting that file (echo TFFF > /tmp/props);
//   props_pub --lcm-url URL --calib-digest HEX --from-truth [--duration-s S] [--key FILE]
//     perfect perception: each VF_SIM_TRUTH from vf-sim becomes a props_t with the true values
//     (certain, score 1), captured "now" (the sim's utime runs ahead of the wall clock when it
//     runs faster than real time); prints "TRUTH ..." when the sim's event changes and
//     "EPISODE END ..." and exits 0 once no red block is left on the table (the task's end).
//
// The file holds one letter per prop, in --props order: T, F or U (anything else: U). Scores are
// 1 for T/F and 0.5 for U. The schema is FNV-1a 64 over the names joined by '\n' (docs/design.md section 8).
// --key FILE: the deployment key (can/vf_key.h): every props_t is tagged as perception tags it
// (sender 100, HMAC-SHA-256 over the channel and the message, docs/runtime.md "Security model"),
// so an executor given the same --key accepts them; without it props go untagged (sender 0).
// --calib-digest: the executor's calibration digest (vf-exec --version), carried in every props_t
// (the executor refuses props of another calibration: docs/runtime.md).
// Exit status: 0 after --duration-s, SIGTERM/SIGINT or (--from-truth) the task's end; 1 on an LCM
// failure or (--from-truth) no end within --duration-s; 2 on bad usage.
#define _DEFAULT_SOURCE
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lcm/lcm.h>

#include "vf_key.h"
#include "vf_props_t.h"
#include "vf_sim_truth_t.h"

#define PROPS_MAX 32   // props_t.value[32]
#define NAMES_MAX 512  // bytes of the --props list
#define FILE_MAX  64   // bytes read from the values file

static volatile sig_atomic_t running = 1;
static int64_t calib_digest;  // --calib-digest
static vfkKey key;            // --key (key.loaded 0: untagged)

// Publish m on VF_PROPS, tagged with the key when one was given. 0, or -1 on failure.
static int publish(lcm_t* lcm, vf_props_t* m) {
    static uint8_t enc[1024];
    memset(m->mac, 0, sizeof m->mac);
    if (key.loaded) {
        m->sender = 100;  // perception's sender id (perception run --sender-id)
        int n = vf_props_t_encode(enc, 0, sizeof enc, m);
        if (n < 0 || vfk_lcmTag(&key, "VF_PROPS", enc, (size_t)n, m->mac) != 0) return -1;
    }
    return vf_props_t_publish(lcm, "VF_PROPS", m) != 0 ? -1 : 0;
}
static void on_signal(int sig) {
    (void)sig;
    running = 0;
}

static int64_t now_us(clockid_t id) {
    struct timespec ts;
    if (clock_gettime(id, &ts) != 0) return -1;
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

// --from-truth: VF_SIM_TRUTH -> VF_PROPS.
typedef struct {
    lcm_t* lcm;
    int64_t seq;
    int32_t last_events;
    int ended;
    int failed;
} truth_ctx;

// The scene's counter name of t into *v; 0, or -1 when the scene has no such counter.
static int truth_counter(const vf_sim_truth_t* t, const char* name, int32_t* v) {
    for (int i = 0; i < t->ncounters; i++) {  // bound: the message's counters
        if (t->counter_name[i] && !strcmp(t->counter_name[i], name)) {
            *v = t->counter[i];
            return 0;
        }
    }
    return -1;
}

static void on_truth(const lcm_recv_buf_t* rb, const char* ch, const vf_sim_truth_t* t, void* u) {
    (void)rb;
    (void)ch;
    truth_ctx* x = u;
    if (t->nprops < 1 || t->nprops > PROPS_MAX) return;
    vf_props_t m;
    memset(&m, 0, sizeof m);
    m.utime = now_us(CLOCK_REALTIME);
    m.seq = ++x->seq;
    m.schema = t->schema;
    m.calib_digest = calib_digest;
    m.nprops = t->nprops;
    for (int i = 0; i < t->nprops; i++) {  // bound: nprops <= PROPS_MAX
        m.value[i] = t->value[i] ? 1 : 0;
        m.score[i] = 1.0f;
    }
    if (publish(x->lcm, &m) != 0) {
        fprintf(stderr, "props_pub: publish failed\n");
        x->failed = 1;
    }
    if (t->nevents != x->last_events) {
        x->last_events = t->nevents;
        printf("TRUTH sim_time=%.2f", t->sim_time);
        for (int i = 0; i < t->ncounters; i++) {  // the scene's counters, by name
            printf(" %s=%d", t->counter_name[i] ? t->counter_name[i] : "?", t->counter[i]);
        }
        printf(" unsafe=%d event=%s\n", t->unsafe, t->event ? t->event : "");
        fflush(stdout);
    }
    // the episode's end (red_blocks): no red block on the table; a scene without these counters
    // never ends it, and says so once
    int32_t red_on_table, red_in_bin, yellow_in_bin;
    if (truth_counter(t, "red_on_table", &red_on_table) != 0 || truth_counter(t, "red_in_bin", &red_in_bin) != 0 ||
        truth_counter(t, "yellow_in_bin", &yellow_in_bin) != 0) {
        if (!x->ended) {
            x->ended = 1;
            printf("NO EPISODE END: the truth has no red_on_table, red_in_bin, yellow_in_bin counters\n");
            fflush(stdout);
        }
    } else if (red_on_table == 0 && !x->ended) {
        x->ended = 1;
        printf("EPISODE END sim_time=%.2f red_in_bin=%d yellow_in_bin=%d unsafe=%d\n", t->sim_time, red_in_bin,
               yellow_in_bin, t->unsafe);
        fflush(stdout);
    }
}

static int from_truth(const char* url, double duration_s) {
    truth_ctx x = {lcm_create(url), 0, -1, 0, 0};
    if (!x.lcm) {
        fprintf(stderr, "props_pub: lcm_create(%s) failed\n", url);
        return 1;
    }
    if (!vf_sim_truth_t_subscribe(x.lcm, "VF_SIM_TRUTH", on_truth, &x)) {
        fprintf(stderr, "props_pub: subscribe failed\n");
        return 1;
    }
    int64_t t0 = now_us(CLOCK_MONOTONIC);
    while (running && !x.ended && !x.failed) {  // bound: --duration-s, a signal or the task's end
        if (duration_s > 0 && now_us(CLOCK_MONOTONIC) - t0 > (int64_t)(duration_s * 1e6)) break;
        if (lcm_handle_timeout(x.lcm, 100) < 0) {
            fprintf(stderr, "props_pub: lcm failed\n");
            x.failed = 1;
        }
    }
    lcm_destroy(x.lcm);
    if (!x.ended && !x.failed) fprintf(stderr, "props_pub: the episode did not end\n");
    return x.ended && !x.failed ? 0 : 1;
}

static uint64_t fnv1a64(const char* s, size_t n) {
    uint64_t h = 14695981039346656037ull;
    for (size_t i = 0; i < n; i++) {  // bound: n
        h ^= (unsigned char)s[i];
        h *= 1099511628211ull;
    }
    return h;
}

int main(int argc, char** argv) {
    const char *url = NULL, *names = NULL, *path = NULL;
    long period_ms = 100;
    double duration_s = 0;
    int truth = 0, have_calib = 0;
    for (int i = 1; i < argc; i++) {  // bound: argc
        const char* k = argv[i];
        if (!strcmp(k, "--from-truth")) {
            truth = 1;
            continue;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "props_pub: %s needs a value\n", k);
            return 2;
        }
        const char* v = argv[++i];
        if (!strcmp(k, "--lcm-url"))
            url = v;
        else if (!strcmp(k, "--props"))
            names = v;
        else if (!strcmp(k, "--file"))
            path = v;
        else if (!strcmp(k, "--period-ms"))
            period_ms = strtol(v, NULL, 10);
        else if (!strcmp(k, "--duration-s"))
            duration_s = strtod(v, NULL);
        else if (!strcmp(k, "--key")) {
            char err[300];
            if (vfk_open(&key, v, err, sizeof err) != 0) {
                fprintf(stderr, "props_pub: --key: %s\n", err);
                return 2;
            }
        } else if (!strcmp(k, "--calib-digest")) {
            calib_digest = (int64_t)strtoull(v, NULL, 16);
            have_calib = 1;
        } else {
            fprintf(stderr, "props_pub: unknown option %s\n", k);
            return 2;
        }
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    if (sigemptyset(&sa.sa_mask) != 0 || sigaction(SIGTERM, &sa, NULL) != 0 || sigaction(SIGINT, &sa, NULL) != 0) {
        perror("props_pub: sigaction");
        return 1;
    }
    if (!have_calib) {
        fprintf(stderr, "props_pub: --calib-digest HEX is required (vf-exec --version prints it)\n");
        return 2;
    }
    if (truth && url) return from_truth(url, duration_s);
    if (!url || !names || !path || period_ms < 1 || period_ms > 10000 || strlen(names) >= NAMES_MAX) {
        fprintf(
            stderr,
            "usage: props_pub --lcm-url URL --calib-digest HEX (--props a,b,... --file PATH [--period-ms MS] | --from-truth) [--duration-s S] [--key FILE]\n");
        return 2;
    }
    char joined[NAMES_MAX];
    snprintf(joined, sizeof joined, "%s", names);
    int nprops = 1;
    for (char* c = joined; *c; c++)  // bound: NAMES_MAX
        if (*c == ',') {
            *c = '\n';
            nprops++;
        }
    if (nprops > PROPS_MAX) {
        fprintf(stderr, "props_pub: more than %d props\n", PROPS_MAX);
        return 2;
    }
    int64_t schema = (int64_t)fnv1a64(joined, strlen(joined));
    lcm_t* lcm = lcm_create(url);
    if (!lcm) {
        fprintf(stderr, "props_pub: lcm_create(%s) failed\n", url);
        return 1;
    }
    int64_t t0 = now_us(CLOCK_MONOTONIC), seq = 0;
    int rc = 0;
    while (running) {  // bound: --duration-s or a signal
        int64_t t = now_us(CLOCK_MONOTONIC);
        if (t < 0 || (duration_s > 0 && t - t0 > (int64_t)(duration_s * 1e6))) break;
        char buf[FILE_MAX] = {0};
        FILE* f = fopen(path, "r");
        if (f) {
            size_t n = fread(buf, 1, sizeof buf - 1, f);
            buf[n] = 0;
            if (fclose(f) != 0) perror("props_pub: fclose");
        }
        vf_props_t m;
        memset(&m, 0, sizeof m);
        m.utime = now_us(CLOCK_REALTIME);
        m.seq = ++seq;
        m.schema = schema;
        m.calib_digest = calib_digest;
        m.nprops = nprops;
        for (int i = 0; i < nprops; i++) {  // bound: nprops <= PROPS_MAX
            char v = buf[i];
            m.value[i] = v == 'T' ? 1 : v == 'F' ? 0 : 2;
            m.score[i] = v == 'T' || v == 'F' ? 1.0f : 0.5f;
        }
        if (publish(lcm, &m) != 0) {
            fprintf(stderr, "props_pub: publish failed\n");
            rc = 1;
            break;
        }
        struct timespec ts = {period_ms / 1000, (period_ms % 1000) * 1000000L};
        while (nanosleep(&ts, &ts) != 0 && errno == EINTR && running) {}  // bound: the period
    }
    lcm_destroy(lcm);
    return rc;
}
