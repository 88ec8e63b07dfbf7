// vf_bench_m.c: instructions per decision on a Cortex-M under qemu-system-arm -icount shift=0
// (bench/bench_target.py). With -icount shift=0 every instruction advances QEMU's virtual clock by
// 1 ns, and SysTick on the processor clock (MPS2: 25 MHz) counts it down every 40 ns, so a SysTick
// difference x 40 is the instructions executed (to 40). Random {F,T,U} observations (U with
// probability 1/8 per prop) are drawn up front; the timed loops follow the table's transitions.
// Prints "step <instr per vf_step> props <instr per vfe_onProps> loop <instr of the bare loop>".
#include <stdio.h>
#include <string.h>

#include "vf_exec.h"
#include "vf_table.h"

#define NOBS        1024  // observations (power of two)
#define SYST_CSR    (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR    (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR    (*(volatile uint32_t*)0xE000E018u)
#define NS_PER_TICK 40u        // 25 MHz processor clock
#define TICK_MASK   0xFFFFFFu  // SysTick is 24 bits wide, counts down

static uint32_t bits[NOBS], unc[NOBS];
static int8_t vals[NOBS][VF_MAX_PROPS];
static vfeExec E;

static uint32_t now_ticks(void) { return SYST_CVR & TICK_MASK; }
static uint32_t elapsed(uint32_t from, uint32_t to) { return (from - to) & TICK_MASK; }

int main(void) {
    uint64_t s = 88172645463325252ULL;  // xorshift64
    for (int i = 0; i < NOBS; i++) {
        for (int k = 0; k < vf_table.nprops; k++) {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            int v = (int)(s & 15u);
            vals[i][k] = (int8_t)(v < 2 ? VF_U : (v & 1 ? VF_T : VF_F));
        }
        vf_pack(vals[i], vf_table.nprops, &bits[i], &unc[i]);
    }
    SYST_RVR = TICK_MASK;
    SYST_CVR = 0;
    SYST_CSR = 5u;  // enable, processor clock, no interrupt

    volatile int32_t sink = 0;
    int32_t q = vf_table.initial;
    uint32_t t0 = now_ticks();
    for (int i = 0; i < NOBS; i++) sink += (int32_t)(bits[i] ^ unc[i]);  // the bare loop
    uint32_t t1 = now_ticks();
    for (int i = 0; i < NOBS; i++) {
        vfDecision d;
        vf_step(&vf_table, q, bits[i], unc[i], &d);
        q = d.state_to;
        sink += (int32_t)(bits[i] ^ unc[i]);
    }
    uint32_t t2 = now_ticks();

    char err[128];
    vfeConfig cfg;  // 1 s stale, no skew check, the table's timeouts and p_eval, unverified allowed
    memset(&cfg, 0, sizeof cfg);
    cfg.stale_us = 1000000;
    cfg.p_min = -1.0;
    cfg.allow_unverified = 1;
    vfeTime now = {1700000000000000LL, 0};
    if (vfe_init(&E, &vf_table, &cfg, now, err, (int)sizeof err) < 0) {
        printf("init: %s\n", err);
        return 1;
    }
    static vfeProps p;
    memset(&p, 0, sizeof p);
    p.schema = (int64_t)vf_table.schema;
    p.nprops = vf_table.nprops;
    p.calib = (int64_t)vf_table.calib_digest;  // the table's calibration: decided on, not rej_calib
    uint32_t t3 = now_ticks();
    for (int i = 0; i < NOBS; i++) {
        vfeOut out;
        now.real_us += 1000;
        now.mono_us += 1000;
        p.seq = i + 1;
        p.utime = now.real_us - 10;
        memcpy(p.value, vals[i], sizeof p.value);
        vfe_onProps(&E, &p, now, &out);
        E.cmd_action = 0;  // the arm is done at once: every message is decided on
        sink += (int32_t)out.decision.kind;
    }
    uint32_t t4 = now_ticks();
    unsigned loop = (unsigned)(elapsed(t0, t1) * NS_PER_TICK / NOBS);
    printf("step %u props %u loop %u\n", (unsigned)(elapsed(t1, t2) * NS_PER_TICK / NOBS) - loop,
           (unsigned)(elapsed(t3, t4) * NS_PER_TICK / NOBS) - loop, loop);
    return sink == 12345 ? 2 : 0;
}
