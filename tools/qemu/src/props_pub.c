// props_pub: a stand-in for perception in the CAN guest tests. Publishes props_t on VF_PROPS
// every PERIOD ms, captured "now", with the values read from a small file each period, so a
// test script steers the executor by rewriting that file (echo TFFF > /tmp/props).
//
//   props_pub --lcm-url URL --props a,b,c,d --file PATH [--period-ms 100] [--duration-s S]
//
// The file holds one letter per prop, in --props order: T, F or U (anything else: U). Scores are
// 1 for T/F and 0.5 for U. The schema is FNV-1a 64 over the names joined by '\n' (DESIGN.md 8).
// Exit status: 0 after --duration-s or SIGTERM/SIGINT, 1 on an LCM failure, 2 on bad usage.
#define _DEFAULT_SOURCE
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lcm/lcm.h>

#include "vf_props_t.h"

#define PROPS_MAX   32   // props_t.value[32]
#define NAMES_MAX   512  // bytes of the --props list
#define FILE_MAX    64   // bytes read from the values file

static volatile sig_atomic_t running = 1;
static void on_signal(int sig) { (void)sig; running = 0; }

static int64_t now_us(clockid_t id) {
  struct timespec ts;
  if (clock_gettime(id, &ts) != 0) return -1;
  return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static uint64_t fnv1a64(const char *s, size_t n) {
  uint64_t h = 14695981039346656037ull;
  for (size_t i = 0; i < n; i++) {  // bound: n
    h ^= (unsigned char)s[i];
    h *= 1099511628211ull;
  }
  return h;
}

int main(int argc, char **argv) {
  const char *url = NULL, *names = NULL, *path = NULL;
  long period_ms = 100;
  double duration_s = 0;
  for (int i = 1; i + 1 < argc; i += 2) {  // bound: argc
    if (!strcmp(argv[i], "--lcm-url")) url = argv[i + 1];
    else if (!strcmp(argv[i], "--props")) names = argv[i + 1];
    else if (!strcmp(argv[i], "--file")) path = argv[i + 1];
    else if (!strcmp(argv[i], "--period-ms")) period_ms = strtol(argv[i + 1], NULL, 10);
    else if (!strcmp(argv[i], "--duration-s")) duration_s = strtod(argv[i + 1], NULL);
    else { fprintf(stderr, "props_pub: unknown option %s\n", argv[i]); return 2; }
  }
  if (!url || !names || !path || period_ms < 1 || period_ms > 10000 || strlen(names) >= NAMES_MAX) {
    fprintf(stderr, "usage: props_pub --lcm-url URL --props a,b,... --file PATH [--period-ms MS] [--duration-s S]\n");
    return 2;
  }
  char joined[NAMES_MAX];
  snprintf(joined, sizeof joined, "%s", names);
  int nprops = 1;
  for (char *c = joined; *c; c++)  // bound: NAMES_MAX
    if (*c == ',') { *c = '\n'; nprops++; }
  if (nprops > PROPS_MAX) { fprintf(stderr, "props_pub: more than %d props\n", PROPS_MAX); return 2; }
  int64_t schema = (int64_t)fnv1a64(joined, strlen(joined));

  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  if (sigemptyset(&sa.sa_mask) != 0 || sigaction(SIGTERM, &sa, NULL) != 0 || sigaction(SIGINT, &sa, NULL) != 0) {
    perror("props_pub: sigaction");
    return 1;
  }
  lcm_t *lcm = lcm_create(url);
  if (!lcm) { fprintf(stderr, "props_pub: lcm_create(%s) failed\n", url); return 1; }
  int64_t t0 = now_us(CLOCK_MONOTONIC), seq = 0;
  int rc = 0;
  while (running) {  // bound: --duration-s or a signal
    int64_t t = now_us(CLOCK_MONOTONIC);
    if (t < 0 || (duration_s > 0 && t - t0 > (int64_t)(duration_s * 1e6))) break;
    char buf[FILE_MAX] = {0};
    FILE *f = fopen(path, "r");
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
    m.nprops = nprops;
    for (int i = 0; i < nprops; i++) {  // bound: nprops <= PROPS_MAX
      char v = buf[i];
      m.value[i] = v == 'T' ? 1 : v == 'F' ? 0 : 2;
      m.score[i] = v == 'T' || v == 'F' ? 1.0f : 0.5f;
    }
    if (vf_props_t_publish(lcm, "VF_PROPS", &m) != 0) {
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
