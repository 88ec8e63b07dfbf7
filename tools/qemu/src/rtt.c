// rtt: command-to-status round trip, over SocketCAN (the DBC's frames, runtime/can_proto.h and
// can_sock.h) or over LCM (arm_cmd_t / arm_status_t), for bench/bench_can.py in the qemu guest.
//
//   rtt can-echo IFACE SECONDS   the arm: answers each ARM_CMD with ARM_STATUS DONE at once,
//                                sends ARM_HEARTBEAT every 100 ms
//   rtt can IFACE N              the executor: N commands one after the other, each timed from
//                                send to its DONE
//   rtt lcm-echo URL SECONDS     the same two roles over LCM (VF_ARM_CMD / VF_ARM_STATUS)
//   rtt lcm URL N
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

#include "../../../runtime/can_proto.h"
#include "../../../runtime/can_sock.h"
#include "vf_arm_cmd_t.h"
#include "vf_arm_status_t.h"

#define N_MAX   100000  // round trips per run
#define WARMUP  20      // round trips not counted
#define WAIT_MS 1000    // longest wait for one DONE

static int64_t samples[N_MAX];

static int cmp64(const void *a, const void *b) {
  int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
  return (x > y) - (x < y);
}

static int report(const char *transport, int n, int lost) {
  if (n <= 0) {
    printf("RTT transport=%s n=0 lost=%d\n", transport, lost);
    return 1;
  }
  qsort(samples, (size_t)n, sizeof samples[0], cmp64);
  double mean = 0;
  for (int i = 0; i < n; i++) mean += (double)samples[i];  // bound: n
  mean /= n;
  int i99 = (int)(0.99 * (n - 1) + 0.5);
  printf("RTT transport=%s n=%d lost=%d p50_us=%lld p99_us=%lld mean_us=%.1f max_us=%lld\n", transport, n,
         lost, (long long)samples[(n - 1) / 2], (long long)samples[i99], mean, (long long)samples[n - 1]);
  return 0;
}

// ---- CAN ----
static int can_echo(const char *iface, double seconds) {
  const canid_t ids[] = {VF_CAN_ID_ARM_CMD};
  int fd = vf_can_sock_open(iface, ids, 1);
  if (fd < 0) { fprintf(stderr, "rtt: %s: %s\n", iface, vf_can_strerror(fd)); return 1; }
  int64_t t0 = vf_can_mono_us(), next_hb = t0;
  uint8_t counter = 0;
  while (vf_can_mono_us() - t0 < (int64_t)(seconds * 1e6)) {  // bound: SECONDS
    int64_t now = vf_can_mono_us();
    struct can_frame f;
    if (now >= next_hb) {
      vf_can_heartbeat hb = {counter++, VF_CAN_ARM_IDLE};
      if (vf_can_encode_arm_heartbeat(&hb, &f) == 0 && vf_can_sock_send(fd, &f) == -VF_CAN_E_SYS) {
        perror("rtt: send");
        return 1;
      }
      next_hb += VF_CAN_HEARTBEAT_PERIOD_MS * 1000;
    }
    struct pollfd p = {.fd = fd, .events = POLLIN};
    int n = poll(&p, 1, 10);
    if (n < 0 && errno != EINTR) { perror("rtt: poll"); return 1; }
    while (vf_can_sock_recv(fd, &f, NULL) == 0) {  // bound: frames waiting
      vf_can_arm_cmd c;
      if (vf_can_decode_arm_cmd(&f, &c) != 0) continue;
      vf_can_arm_status s = {c.seq, VF_CAN_ARM_DONE, 0};
      struct can_frame r;
      if (vf_can_encode_arm_status(&s, &r) == 0 && vf_can_sock_send(fd, &r) == -VF_CAN_E_SYS) {
        perror("rtt: send");
        return 1;
      }
    }
  }
  return vf_can_sock_close(fd) == 0 ? 0 : 1;
}

static int can_time(const char *iface, int total) {
  const canid_t ids[] = {VF_CAN_ID_ARM_STATUS};
  int fd = vf_can_sock_open(iface, ids, 1);
  if (fd < 0) { fprintf(stderr, "rtt: %s: %s\n", iface, vf_can_strerror(fd)); return 1; }
  int n = 0, lost = 0;
  for (int i = 0; i < total + WARMUP; i++) {  // bound: N + WARMUP
    vf_can_arm_cmd c = {(uint32_t)(i + 1), 1, 1000};
    struct can_frame f;
    int64_t t0 = vf_can_mono_us(), got = -1;
    if (vf_can_encode_arm_cmd(&c, &f) != 0 || vf_can_sock_send(fd, &f) != 0) { perror("rtt: send"); return 1; }
    while (got < 0 && vf_can_mono_us() - t0 < WAIT_MS * 1000) {  // bound: WAIT_MS
      struct pollfd p = {.fd = fd, .events = POLLIN};
      if (poll(&p, 1, WAIT_MS) < 0 && errno != EINTR) { perror("rtt: poll"); return 1; }
      vf_can_arm_status s;
      while (got < 0 && vf_can_sock_recv(fd, &f, NULL) == 0)  // bound: frames waiting
        if (vf_can_decode_arm_status(&f, &s) == 0 && s.seq == c.seq && s.state == VF_CAN_ARM_DONE)
          got = vf_can_mono_us() - t0;
    }
    if (i < WARMUP) continue;
    if (got < 0) lost++;
    else samples[n++] = got;
  }
  (void)vf_can_sock_close(fd);
  return report("can", n, lost);
}

// ---- LCM ----
typedef struct { lcm_t *lcm; int64_t want_seq; int64_t got; } lcm_ctx;

static void on_cmd(const lcm_recv_buf_t *rb, const char *ch, const vf_arm_cmd_t *m, void *u) {
  (void)rb;
  (void)ch;
  lcm_ctx *x = u;
  vf_arm_status_t s;
  memset(&s, 0, sizeof s);
  s.utime = vf_can_now_us();
  s.seq = m->seq;
  s.state = VF_ARM_STATUS_T_DONE;
  if (vf_arm_status_t_publish(x->lcm, "VF_ARM_STATUS", &s) != 0) fprintf(stderr, "rtt: publish failed\n");
}

static void on_status(const lcm_recv_buf_t *rb, const char *ch, const vf_arm_status_t *m, void *u) {
  (void)rb;
  (void)ch;
  lcm_ctx *x = u;
  if (m->seq == x->want_seq && m->state == VF_ARM_STATUS_T_DONE) x->got = 1;
}

static int lcm_wait(lcm_t *lcm, int ms) {
  struct pollfd p = {.fd = lcm_get_fileno(lcm), .events = POLLIN};
  int n = poll(&p, 1, ms);
  if (n < 0) return errno == EINTR ? 0 : -1;
  if (n > 0 && lcm_handle(lcm) != 0) return -1;
  return n;
}

static int lcm_echo(const char *url, double seconds) {
  lcm_ctx x = {lcm_create(url), 0, 0};
  if (!x.lcm) { fprintf(stderr, "rtt: lcm_create(%s) failed\n", url); return 1; }
  if (!vf_arm_cmd_t_subscribe(x.lcm, "VF_ARM_CMD", on_cmd, &x)) { fprintf(stderr, "rtt: subscribe failed\n"); return 1; }
  int64_t t0 = vf_can_mono_us();
  while (vf_can_mono_us() - t0 < (int64_t)(seconds * 1e6))  // bound: SECONDS
    if (lcm_wait(x.lcm, 10) < 0) { fprintf(stderr, "rtt: lcm failed\n"); return 1; }
  lcm_destroy(x.lcm);
  return 0;
}

static int lcm_time(const char *url, int total) {
  lcm_ctx x = {lcm_create(url), 0, 0};
  if (!x.lcm) { fprintf(stderr, "rtt: lcm_create(%s) failed\n", url); return 1; }
  if (!vf_arm_status_t_subscribe(x.lcm, "VF_ARM_STATUS", on_status, &x)) { fprintf(stderr, "rtt: subscribe failed\n"); return 1; }
  int n = 0, lost = 0;
  for (int i = 0; i < total + WARMUP; i++) {  // bound: N + WARMUP
    vf_arm_cmd_t c;
    memset(&c, 0, sizeof c);
    c.seq = i + 1;
    c.action = 1;
    c.name = (char *)"target_one_block";
    c.timeout_ms = 1000;
    x.want_seq = c.seq;
    x.got = 0;
    int64_t t0 = vf_can_mono_us(), got = -1;
    c.utime = vf_can_now_us();
    if (vf_arm_cmd_t_publish(x.lcm, "VF_ARM_CMD", &c) != 0) { fprintf(stderr, "rtt: publish failed\n"); return 1; }
    while (!x.got && vf_can_mono_us() - t0 < WAIT_MS * 1000)  // bound: WAIT_MS
      if (lcm_wait(x.lcm, WAIT_MS) < 0) { fprintf(stderr, "rtt: lcm failed\n"); return 1; }
    if (x.got) got = vf_can_mono_us() - t0;
    if (i < WARMUP) continue;
    if (got < 0) lost++;
    else samples[n++] = got;
  }
  lcm_destroy(x.lcm);
  return report("lcm", n, lost);
}

int main(int argc, char **argv) {
  if (argc != 4) {
    fprintf(stderr, "usage: rtt can-echo|can|lcm-echo|lcm IFACE-or-URL SECONDS-or-N\n");
    return 2;
  }
  const char *mode = argv[1], *where = argv[2];
  double v = strtod(argv[3], NULL);
  if (!strcmp(mode, "can-echo")) return can_echo(where, v);
  if (!strcmp(mode, "lcm-echo")) return lcm_echo(where, v);
  if (v < 1 || v > N_MAX) { fprintf(stderr, "rtt: N must be 1..%d\n", N_MAX); return 2; }
  if (!strcmp(mode, "can")) return can_time(where, (int)v);
  if (!strcmp(mode, "lcm")) return lcm_time(where, (int)v);
  fprintf(stderr, "rtt: unknown mode %s\n", mode);
  return 2;
}
