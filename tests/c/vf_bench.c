// vf_bench.c: ns per decision of vf_step on the real generated table (bench/bench_runtime.py).
// Random {F,T,U} observations (U with probability 1/8 per prop) are drawn up front; the loop
// follows the table's transitions, so every state's edges are exercised as the controller
// would. Usage: vf_bench ITERATIONS SEED [U_SIXTEENTHS]  -> "ns_per_decision unc_fraction state"
// (U_SIXTEENTHS: chance of U per prop in 1/16, default 2; 0 = every observation certain)
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "vf_core.h"
#include "vf_table.h"

#define NOBS 4096  // observations drawn up front (power of two)

static uint32_t bits[NOBS], unc[NOBS];

static uint64_t rng(uint64_t* s) {  // xorshift64*
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return *s * 2685821657736338717ULL;
}

static double now_ns(void) {
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        perror("clock_gettime");
        exit(1);
    }
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char** argv) {
    if (argc != 3 && argc != 4) {
        fprintf(stderr, "usage: vf_bench ITERATIONS SEED [U_SIXTEENTHS]\n");
        return 2;
    }
    long n = strtol(argv[1], NULL, 10);
    uint64_t s = strtoull(argv[2], NULL, 10) | 1;
    uint64_t pu = argc == 4 ? strtoull(argv[3], NULL, 10) : 2;
    char err[256];
    if (vf_checkTable(&vf_table, err, sizeof err) < 0) {
        fprintf(stderr, "vf_bench: %s\n", err);
        return 1;
    }
    for (int i = 0; i < NOBS; i++) {  // bound: NOBS
        uint32_t b = 0, u = 0;
        for (int p = 0; p < vf_table.nprops; p++) {  // bound: nprops
            uint64_t r = rng(&s) & 15;
            if (r < pu)
                u |= 1u << p;
            else if (rng(&s) & 1)
                b |= 1u << p;
        }
        bits[i] = b;
        unc[i] = u;
    }
    int32_t q = vf_table.initial;
    long nunc = 0;
    vfDecision d;
    double t0 = now_ns();
    for (long i = 0; i < n; i++) {  // bound: n
        vf_step(&vf_table, q, bits[i & (NOBS - 1)], unc[i & (NOBS - 1)], &d);
        q = d.state_to;
        nunc += d.kind == VF_UNC;
    }
    double t1 = now_ns();
    printf("%.3f %.4f %d\n", (t1 - t0) / (double)n, (double)nunc / (double)n, (int)q);
    return 0;
}
