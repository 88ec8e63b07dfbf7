// vf_lat.c: LCM round-trip latency, C to C (bench/bench_runtime.py, inside a network namespace).
//   vf_lat echo URL                    answer every BENCH_PING with a BENCH_PONG (the raw baseline peer)
//   vf_lat ping URL N                  N round trips PING (204 B) -> PONG (45 B, the sizes of props_t/action_t)
//   vf_lat props URL N SCHEMA NPROPS CALIB  N round trips props_t on VF_PROPS -> action_t on VF_ACTION
//                                      (vf-exec; CALIB: the table's calibration digest)
//   vf_lat props ... CALIB KEYFILE     the same, every props_t tagged with the key (vf-exec --key)
//   vf_lat mac N                       N HMAC-SHA-256 tags (vfk_mac) of a props_t: "ns_per_mac MB_per_s"
//   vf_lat authcpu R                   the executor's work for the key per props message (the props'
//                                      tag checked, the action's made), in R rounds of 1000 messages
//                                      each way alternating, this process's CPU time: "now_ns before_ns"
//                                      (medians): now in place from the prepared key (vf_lcm.c), before
//                                      as cac4d5a's vf_lcm.c did (decode, zero, re-encode, MAC from k;
//                                      the action encoded twice)
// Prints "p50_us p99_us mean_us n" over the N measured round trips (after 100 warm-up ones).
#define _POSIX_C_SOURCE 200809L
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lcm/lcm.h>

#include "vf_action_t.h"
#include "vf_key.h"
#include "vf_props_t.h"

#define MAX_N   100000  // round trips measured at most
#define WARMUP  100     // round trips not measured
#define WAIT_MS 2000    // a round trip that takes longer is a failure

static lcm_t* lc;
static int64_t got_seq;
static double rtt[MAX_N];

static double now_us(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e6 + (double)ts.tv_nsec / 1e3;
}

static int64_t wall_us(void) {
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static void on_ping(const lcm_recv_buf_t* rb, const char* ch, void* u) {
    (void)ch;
    (void)u;
    uint8_t reply[45];
    memset(reply, 0, sizeof reply);
    memcpy(reply, rb->data, rb->data_size < 8 ? rb->data_size : 8);  // echo the seq
    if (lcm_publish(lc, "BENCH_PONG", reply, sizeof reply) != 0) fprintf(stderr, "vf_lat: publish failed\n");
}

static void on_pong(const lcm_recv_buf_t* rb, const char* ch, void* u) {
    (void)ch;
    (void)u;
    int64_t s = 0;
    if (rb->data_size >= 8) memcpy(&s, rb->data, 8);
    got_seq = s;
}

static void on_action(const lcm_recv_buf_t* rb, const char* ch, void* u) {
    (void)ch;
    (void)u;
    vf_action_t a;
    if (vf_action_t_decode(rb->data, 0, (int)rb->data_size, &a) >= 0) got_seq = a.props_seq;
}

static int wait_for(int64_t seq) {
    double end = now_us() + WAIT_MS * 1000.0;
    while (got_seq != seq) {  // bound: WAIT_MS
        int ms = (int)((end - now_us()) / 1000.0);
        if (ms <= 0) return -1;
        struct pollfd p = {lcm_get_fileno(lc), POLLIN, 0};
        if (poll(&p, 1, ms) > 0 && lcm_handle(lc) != 0) return -1;
    }
    return 0;
}

// m's tag under key on channel (the executor's rule, docs/runtime.md "Security model").
static void sign(const vfkKey* key, const char* channel, vf_props_t* m) {
    uint8_t enc[512];
    memset(m->mac, 0, sizeof m->mac);
    int n = vf_props_t_encode(enc, 0, sizeof enc, m);
    if (n < 0 || vfk_lcmTag(key, channel, enc, (size_t)n, m->mac) != 0) fprintf(stderr, "vf_lat: signing failed\n");
}

static double cpu_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static int cmp_double(const void* a, const void* b) {
    double x = *(const double*)a, y = *(const double*)b;
    return (x > y) - (x < y);
}

#define AUTH_MSGS   1000  // messages per round
#define AUTH_ROUNDS 1000  // rounds at most

static int auth_cpu(long rounds) {
    if (rounds < 1 || rounds > AUTH_ROUNDS) return 2;
    static vfkKey prep, plain;  // the same key: prepared (vfk_load's), and not (cac4d5a's MAC from k)
    for (int i = 0; i < VFK_KEY_BYTES; i++) prep.k[i] = plain.k[i] = (uint8_t)(i * 7);  // bound: VFK_KEY_BYTES
    prep.loaded = plain.loaded = 1;
    vfk_prepare(&prep);
    vf_props_t m;
    memset(&m, 0, sizeof m);
    m.nprops = 4;
    m.sender = 100;
    uint8_t props[512], scratch[1024], out[1024];
    int pn = vf_props_t_encode(props, 0, sizeof props, &m);
    if (pn < 0 || vfk_lcmSeal(&prep, "VF_PROPS", props, pn) != 0) return 1;
    vf_action_t a;
    memset(&a, 0, sizeof a);
    a.sender = 1;
    static double now_r[AUTH_ROUNDS], before_r[AUTH_ROUNDS];
    long bad = 0;
    for (long r = 0; r < rounds; r++) {  // bound: rounds
        double t0 = cpu_ns();
        for (int i = 0; i < AUTH_MSGS; i++) {  // bound: AUTH_MSGS; now: check in place, one encode + seal
            bad += vfk_lcmCheckRaw(&prep, "VF_PROPS", props, pn, m.sender) != VFK_TAG_OK;
            a.seq = i;
            int an = vf_action_t_encode(out, 0, sizeof out, &a);
            bad += vfk_lcmSeal(&prep, "VF_ACTION", out, an) != 0;
        }
        double t1 = cpu_ns();
        for (int i = 0; i < AUTH_MSGS; i++) {  // bound: AUTH_MSGS; before: decode, zero, re-encode, check;
            vf_props_t d;                      // tag the action, then encode it again with its tag
            bad += vf_props_t_decode(props, 0, pn, &d) != pn;
            uint8_t tag[VFK_MAC_BYTES];
            memcpy(tag, d.mac, sizeof tag);
            memset(d.mac, 0, sizeof d.mac);
            int zn = vf_props_t_encode(scratch, 0, sizeof scratch, &d);
            bad += vfk_lcmCheck(&plain, "VF_PROPS", scratch, zn, d.sender, tag) != VFK_TAG_OK;
            a.seq = i;
            memset(a.mac, 0, sizeof a.mac);
            int an = vf_action_t_encode(out, 0, sizeof out, &a);
            bad += vfk_lcmTag(&plain, "VF_ACTION", out, (size_t)an, a.mac) != 0;
            bad += vf_action_t_encode(out, 0, sizeof out, &a) != an;
        }
        double t2 = cpu_ns();
        now_r[r] = (t1 - t0) / AUTH_MSGS;
        before_r[r] = (t2 - t1) / AUTH_MSGS;
    }
    if (bad) {
        fprintf(stderr, "vf_lat: authcpu: %ld checks failed\n", bad);
        return 1;
    }
    qsort(now_r, (size_t)rounds, sizeof now_r[0], cmp_double);
    qsort(before_r, (size_t)rounds, sizeof before_r[0], cmp_double);
    printf("%.1f %.1f\n", now_r[rounds / 2], before_r[rounds / 2]);
    return 0;
}

static int mac_bench(long n) {
    static vfkKey key;
    for (int i = 0; i < VFK_KEY_BYTES; i++) key.k[i] = (uint8_t)i;  // bound: VFK_KEY_BYTES
    key.loaded = 1;
    vfk_prepare(&key);  // as vfk_load does: the MAC the executor pays
    vf_props_t m;
    memset(&m, 0, sizeof m);
    uint8_t enc[512];
    int len = vf_props_t_encode(enc, 0, sizeof enc, &m);
    uint8_t tag[VFK_MAC_BYTES];
    double t0 = now_us();
    for (long i = 0; i < n; i++) {  // bound: n
        enc[8] = (uint8_t)i;
        vfk_lcmTag(&key, "VF_PROPS", enc, (size_t)len, tag);
    }
    double dt = now_us() - t0;
    printf("%.1f %.1f %d\n", dt * 1e3 / (double)n, (double)n * (double)(len + 17) / dt, len);
    return tag[0] == 0x42 ? 0 : 0;
}

static int cmp(const void* a, const void* b) {
    double x = *(const double*)a, y = *(const double*)b;
    return (x > y) - (x < y);
}

int main(int argc, char** argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: vf_lat echo|ping|props URL [N [SCHEMA NPROPS]]\n");
        return 2;
    }
    if (vfk_init() != 0) return 1;
    if (!strcmp(argv[1], "mac")) return mac_bench(strtol(argv[2], NULL, 10));
    if (!strcmp(argv[1], "authcpu")) return auth_cpu(strtol(argv[2], NULL, 10));
    lc = lcm_create(argv[2]);
    if (!lc) {
        fprintf(stderr, "vf_lat: lcm_create(%s) failed\n", argv[2]);
        return 1;
    }
    if (!strcmp(argv[1], "echo")) {
        if (!lcm_subscribe(lc, "BENCH_PING", on_ping, NULL)) return 1;
        for (;;)  // bound: until killed (the benchmark ends it by PID)
            if (lcm_handle(lc) != 0) return 1;
    }
    long n = argc > 3 ? strtol(argv[3], NULL, 10) : 1000;
    if (n < 1 || n > MAX_N) return 2;
    int props = !strcmp(argv[1], "props");
    vf_props_t m;
    memset(&m, 0, sizeof m);
    if (props) {
        if (argc < 7 || !lcm_subscribe(lc, "VF_ACTION", on_action, NULL)) return 2;
        m.schema = (int64_t)strtoull(argv[4], NULL, 0);
        m.calib_digest = (int64_t)strtoull(argv[6], NULL, 0);
        m.nprops = (int32_t)strtol(argv[5], NULL, 10);
        for (int i = 0; i < 32; i++) m.score[i] = 0.1f;  // all F (value 0)
        m.sender = 100;
    } else if (!lcm_subscribe(lc, "BENCH_PONG", on_pong, NULL)) {
        return 1;
    }
    static vfkKey key;
    char err[256];
    if (props && argc > 7 && vfk_open(&key, argv[7], err, sizeof err) != 0) {
        fprintf(stderr, "vf_lat: %s\n", err);
        return 2;
    }
    uint8_t buf[512];
    memset(buf, 0, sizeof buf);
    for (long i = 0; i < n + WARMUP; i++) {  // bound: n + WARMUP
        int64_t seq = i + 1;
        double t0 = now_us();
        int len = 204;
        if (props) {
            m.seq = seq;
            m.utime = wall_us();
            if (key.loaded) sign(&key, "VF_PROPS", &m);
            len = vf_props_t_encode(buf, 0, sizeof buf, &m);
            if (len < 0 || lcm_publish(lc, "VF_PROPS", buf, (unsigned)len) != 0) return 1;
        } else {
            memcpy(buf, &seq, 8);
            if (lcm_publish(lc, "BENCH_PING", buf, (unsigned)len) != 0) return 1;
        }
        if (wait_for(seq) != 0) {
            fprintf(stderr, "vf_lat: round trip %lld timed out\n", (long long)seq);
            return 1;
        }
        if (i >= WARMUP) rtt[i - WARMUP] = now_us() - t0;
    }
    double sum = 0;
    for (long i = 0; i < n; i++) sum += rtt[i];  // bound: n
    qsort(rtt, (size_t)n, sizeof rtt[0], cmp);
    printf("%.2f %.2f %.2f %ld\n", rtt[n / 2], rtt[(n * 99) / 100], sum / (double)n, n);
    lcm_destroy(lc);
    return 0;
}
