// rtt: command-to-status round trip, over SocketCAN (the DBC's frames, can/can_proto.h and
// can_sock.h) or over LCM (arm_cmd_t / arm_status_t), for bench/bench_can.py in the qemu guest.
//
//   rtt can-echo IFACE SECONDS   the arm: answers each ARM_CMD with ARM_STATUS DONE at once,
//                                sends ARM_HEARTBEAT every 100 ms
//   rtt can IFACE N              the executor: N commands one after the other, each timed from
//                                send to its DONE
//   rtt lcm-echo URL SECONDS     the same two roles over LCM (VF_ARM_CMD / VF_ARM_STATUS)
//   rtt lcm URL N
//   rtt can-echo IFACE SECONDS KEYFILE, rtt can IFACE N KEYFILE
//                                the CAN roles authenticated (can/can_secoc.h): each ARM_CMD
//                                and ARM_STATUS followed by its authenticator, checked before use
//   rtt mac - N                  the per-frame cost of authentication: N authenticators made and
//                                N checked, prints "MAC n=.. gen_ns=.. verify_ns=.." (per frame)
// The timing side prints "RTT transport=<t> n=<ok> lost=<k> p50_us=.. p99_us=.. mean_us=..
// max_us=.."; the first WARMUP round trips are not counted. A command with no DONE within
// WAIT_MS counts as lost. Exit status: 0 done, 1 I/O failure or every command lost, 2 usage.
#define _DEFAULT_SOURCE
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <lcm/lcm.h>

#include "../../../can/can_proto.h"
#include "../../../can/can_secoc.h"
#include "../../../can/can_sock.h"
#include "../../../can/vf_key.h"
#include "vf_arm_cmd_t.h"
#include "vf_arm_status_t.h"

#define N_MAX   100000  // round trips per run
#define WARMUP  20      // round trips not counted
#define WAIT_MS 1000    // longest wait for one DONE

static int64_t samples[N_MAX];

static int cmp64(const void* a, const void* b) {
    int64_t x = *(const int64_t*)a, y = *(const int64_t*)b;
    return (x > y) - (x < y);
}

static int report(const char* transport, int n, int lost) {
    if (n <= 0) {
        printf("RTT transport=%s n=0 lost=%d\n", transport, lost);
        return 1;
    }
    qsort(samples, (size_t)n, sizeof samples[0], cmp64);
    double mean = 0;
    for (int i = 0; i < n; i++) mean += (double)samples[i];  // bound: n
    mean /= n;
    int i99 = (int)(0.99 * (n - 1) + 0.5);
    printf("RTT transport=%s n=%d lost=%d p50_us=%lld p99_us=%lld mean_us=%.1f max_us=%lld\n", transport, n, lost,
           (long long)samples[(n - 1) / 2], (long long)samples[i99], mean, (long long)samples[n - 1]);
    return 0;
}

// ---- CAN ----
static vfkKey key;
static vf_can_secoc sec;  // key loaded: this side's sender and receiver state

// Send f and, with a key, its authenticator. Returns 0 or -1 (errno set).
static int send_pdu(int fd, const struct can_frame* f) {
    if (vf_can_sock_send(fd, f) != 0) return -1;
    if (!key.loaded) return 0;
    struct can_frame a;
    if (vf_can_secoc_tx(&sec, f, vf_can_now_us(), &a) != 0) return -1;
    return vf_can_sock_send(fd, &a) == 0 ? 0 : -1;
}

// A received frame as the PDU to use: 1 (*out set), 0 nothing yet / rejected.
static int recv_pdu(const struct can_frame* f, struct can_frame* out) {
    return vf_can_secoc_rx(&sec, f, vf_can_mono_us(), vf_can_now_us(), out) == 1;
}

static int load_key(const char* path, canid_t rx_id) {
    char err[320];
    if (path != NULL) {
        if (vfk_open(&key, path, err, sizeof err) != 0) {
            fprintf(stderr, "rtt: %s\n", err);
            return -1;
        }
    }
    vf_can_secoc_init(&sec, key.loaded ? &key : NULL, rx_id, vf_can_now_us());
    return 0;
}

static int can_echo(const char* iface, double seconds, const char* keyfile) {
    if (load_key(keyfile, VF_CAN_ID_ARM_CMD) < 0) return 1;
    const canid_t ids[] = {VF_CAN_ID_ARM_CMD, VF_CAN_ID_ARM_CMD_AUTH};
    int fd = vf_can_sock_open(iface, ids, key.loaded ? 2 : 1);
    if (fd < 0) {
        fprintf(stderr, "rtt: %s: %s\n", iface, vf_can_strerror(fd));
        return 1;
    }
    int64_t t0 = vf_can_mono_us(), next_hb = t0;
    uint8_t counter = 0;
    while (vf_can_mono_us() - t0 < (int64_t)(seconds * 1e6)) {  // bound: SECONDS
        int64_t now = vf_can_mono_us();
        struct can_frame f;
        if (now >= next_hb) {
            vf_can_heartbeat hb = {counter++, VF_CAN_ARM_IDLE, VF_CAN_SESSION_NONE};
            if (vf_can_encode_arm_heartbeat(&hb, &f) == 0 && vf_can_sock_send(fd, &f) == -VF_CAN_E_SYS) {
                perror("rtt: send");
                return 1;
            }
            next_hb += VF_CAN_HEARTBEAT_PERIOD_MS * 1000;
        }
        struct pollfd p = {.fd = fd, .events = POLLIN};
        int n = poll(&p, 1, 10);
        if (n < 0 && errno != EINTR) {
            perror("rtt: poll");
            return 1;
        }
        while (vf_can_sock_recv(fd, &f, NULL) == 0) {  // bound: frames waiting
            vf_can_arm_cmd c;
            struct can_frame pdu;
            if (!recv_pdu(&f, &pdu) || vf_can_decode_arm_cmd(&pdu, &c) != 0) continue;
            vf_can_arm_status s = {c.seq, VF_CAN_ARM_DONE, 0, c.session};
            struct can_frame r;
            if (vf_can_encode_arm_status(&s, &r) == 0 && send_pdu(fd, &r) != 0) {
                perror("rtt: send");
                return 1;
            }
        }
    }
    return vf_can_sock_close(fd) == 0 ? 0 : 1;
}

static int can_time(const char* iface, int total, const char* keyfile) {
    if (load_key(keyfile, VF_CAN_ID_ARM_STATUS) < 0) return 1;
    const canid_t ids[] = {VF_CAN_ID_ARM_STATUS, VF_CAN_ID_ARM_STATUS_AUTH};
    int fd = vf_can_sock_open(iface, ids, key.loaded ? 2 : 1);
    if (fd < 0) {
        fprintf(stderr, "rtt: %s: %s\n", iface, vf_can_strerror(fd));
        return 1;
    }
    int n = 0, lost = 0;
    for (int i = 0; i < total + WARMUP; i++) {  // bound: N + WARMUP
        vf_can_arm_cmd c = {(uint32_t)(i + 1), 1, 1000, VF_CAN_SESSION_MIN};
        struct can_frame f;
        int64_t t0 = vf_can_mono_us(), got = -1;
        if (vf_can_encode_arm_cmd(&c, &f) != 0 || send_pdu(fd, &f) != 0) {
            perror("rtt: send");
            return 1;
        }
        while (got < 0 && vf_can_mono_us() - t0 < WAIT_MS * 1000) {  // bound: WAIT_MS
            struct pollfd p = {.fd = fd, .events = POLLIN};
            if (poll(&p, 1, WAIT_MS) < 0 && errno != EINTR) {
                perror("rtt: poll");
                return 1;
            }
            vf_can_arm_status s;
            struct can_frame pdu;
            while (got < 0 && vf_can_sock_recv(fd, &f, NULL) == 0)  // bound: frames waiting
                if (recv_pdu(&f, &pdu) && vf_can_decode_arm_status(&pdu, &s) == 0 && s.seq == c.seq &&
                    s.state == VF_CAN_ARM_DONE)
                    got = vf_can_mono_us() - t0;
        }
        if (i < WARMUP) continue;
        if (got < 0)
            lost++;
        else
            samples[n++] = got;
    }
    (void)vf_can_sock_close(fd);
    return report(key.loaded ? "can_auth" : "can", n, lost);
}

// Per-frame cost of making and of checking an authenticator (an ARM_CMD PDU, a fixed key).
static int mac_cost(int total) {
    if (vfk_init() != 0) return 1;
    vfkKey k;
    memset(&k, 0x5a, sizeof k);
    k.loaded = 1;
    vf_can_arm_cmd c = {1, 3, 30000, VF_CAN_SESSION_MIN};
    struct can_frame f, a;
    if (vf_can_encode_arm_cmd(&c, &f) != 0) return 1;
    uint64_t fv0 = (uint64_t)vf_can_now_us(), fv = 0;
    int64_t t0 = vf_can_mono_us();
    unsigned sink = 0;
    for (int i = 0; i < total; i++) {  // bound: N
        f.data[0] = (uint8_t)i;
        if (vf_can_auth_encode(&k, &f, fv0 + (uint64_t)i, &a) != 0) return 1;
        sink += a.data[7];
    }
    int64_t t1 = vf_can_mono_us();
    if (vf_can_auth_encode(&k, &f, fv0 + 1, &a) != 0) return 1;  // one genuine authenticator
    int bad = 0;
    for (int i = 0; i < total; i++)  // bound: N
        bad += vf_can_auth_check(&k, &f, &a, fv0, (int64_t)fv0 + 1, &fv) != 0;
    int64_t t2 = vf_can_mono_us();
    printf("MAC n=%d gen_ns=%.0f verify_ns=%.0f bad=%d sink=%u\n", total, 1e3 * (double)(t1 - t0) / total,
           1e3 * (double)(t2 - t1) / total, bad, sink & 1u);
    return bad ? 1 : 0;
}

// ---- LCM ----
typedef struct {
    lcm_t* lcm;
    int64_t want_seq;
    int64_t got;
} lcm_ctx;

static void on_cmd(const lcm_recv_buf_t* rb, const char* ch, const vf_arm_cmd_t* m, void* u) {
    (void)rb;
    (void)ch;
    lcm_ctx* x = u;
    vf_arm_status_t s;
    memset(&s, 0, sizeof s);
    s.utime = vf_can_now_us();
    s.seq = m->seq;
    s.state = VF_ARM_STATUS_T_DONE;
    if (vf_arm_status_t_publish(x->lcm, "VF_ARM_STATUS", &s) != 0) fprintf(stderr, "rtt: publish failed\n");
}

static void on_status(const lcm_recv_buf_t* rb, const char* ch, const vf_arm_status_t* m, void* u) {
    (void)rb;
    (void)ch;
    lcm_ctx* x = u;
    if (m->seq == x->want_seq && m->state == VF_ARM_STATUS_T_DONE) x->got = 1;
}

static int lcm_wait(lcm_t* lcm, int ms) {
    struct pollfd p = {.fd = lcm_get_fileno(lcm), .events = POLLIN};
    int n = poll(&p, 1, ms);
    if (n < 0) return errno == EINTR ? 0 : -1;
    if (n > 0 && lcm_handle(lcm) != 0) return -1;
    return n;
}

static int lcm_echo(const char* url, double seconds) {
    lcm_ctx x = {lcm_create(url), 0, 0};
    if (!x.lcm) {
        fprintf(stderr, "rtt: lcm_create(%s) failed\n", url);
        return 1;
    }
    if (!vf_arm_cmd_t_subscribe(x.lcm, "VF_ARM_CMD", on_cmd, &x)) {
        fprintf(stderr, "rtt: subscribe failed\n");
        return 1;
    }
    int64_t t0 = vf_can_mono_us();
    while (vf_can_mono_us() - t0 < (int64_t)(seconds * 1e6))  // bound: SECONDS
        if (lcm_wait(x.lcm, 10) < 0) {
            fprintf(stderr, "rtt: lcm failed\n");
            return 1;
        }
    lcm_destroy(x.lcm);
    return 0;
}

static int lcm_time(const char* url, int total) {
    lcm_ctx x = {lcm_create(url), 0, 0};
    if (!x.lcm) {
        fprintf(stderr, "rtt: lcm_create(%s) failed\n", url);
        return 1;
    }
    if (!vf_arm_status_t_subscribe(x.lcm, "VF_ARM_STATUS", on_status, &x)) {
        fprintf(stderr, "rtt: subscribe failed\n");
        return 1;
    }
    int n = 0, lost = 0;
    for (int i = 0; i < total + WARMUP; i++) {  // bound: N + WARMUP
        vf_arm_cmd_t c;
        memset(&c, 0, sizeof c);
        c.seq = i + 1;
        c.action = 1;
        c.name = (char*)"target_one_block";
        c.timeout_ms = 1000;
        x.want_seq = c.seq;
        x.got = 0;
        int64_t t0 = vf_can_mono_us(), got = -1;
        c.utime = vf_can_now_us();
        if (vf_arm_cmd_t_publish(x.lcm, "VF_ARM_CMD", &c) != 0) {
            fprintf(stderr, "rtt: publish failed\n");
            return 1;
        }
        while (!x.got && vf_can_mono_us() - t0 < WAIT_MS * 1000)  // bound: WAIT_MS
            if (lcm_wait(x.lcm, WAIT_MS) < 0) {
                fprintf(stderr, "rtt: lcm failed\n");
                return 1;
            }
        if (x.got) got = vf_can_mono_us() - t0;
        if (i < WARMUP) continue;
        if (got < 0)
            lost++;
        else
            samples[n++] = got;
    }
    lcm_destroy(x.lcm);
    return report("lcm", n, lost);
}

int main(int argc, char** argv) {
    if (argc != 4 && argc != 5) {
        fprintf(stderr, "usage: rtt can-echo|can|lcm-echo|lcm|mac IFACE-or-URL SECONDS-or-N [KEYFILE]\n");
        return 2;
    }
    const char *mode = argv[1], *where = argv[2], *keyfile = argc == 5 ? argv[4] : NULL;
    double v = strtod(argv[3], NULL);
    if (!strcmp(mode, "can-echo")) return can_echo(where, v, keyfile);
    if (!strcmp(mode, "lcm-echo")) return lcm_echo(where, v);
    if (v < 1 || v > N_MAX) {
        fprintf(stderr, "rtt: N must be 1..%d\n", N_MAX);
        return 2;
    }
    if (!strcmp(mode, "mac")) return mac_cost((int)v);
    if (!strcmp(mode, "can")) return can_time(where, (int)v, keyfile);
    if (!strcmp(mode, "lcm")) return lcm_time(where, (int)v);
    fprintf(stderr, "rtt: unknown mode %s\n", mode);
    return 2;
}
