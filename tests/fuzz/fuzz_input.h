// fuzz_input.h: reading a libFuzzer input as a stream of small fields, and the one way the
// harnesses report a broken invariant (abort(), which libFuzzer records as a crash with the
// input that caused it). Header-only: each harness is one translation unit.
#ifndef VF_FUZZ_INPUT_H
#define VF_FUZZ_INPUT_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

// The bytes not read yet. Reads past the end give zeros, so every input is a complete program.
typedef struct fzIn_ {
    const uint8_t* p;
    size_t n;
} fzIn;

static inline int fz_left(const fzIn* in) { return in->n > 0; }

static inline uint8_t fz_u8(fzIn* in) {
    if (in->n == 0) return 0;
    in->n--;
    return *in->p++;
}

// Little-endian, low part first: each part read in its own statement (the operands of | are
// evaluated in no fixed order, and the seeds of make_corpus.py are written low byte first).
static inline uint16_t fz_u16(fzIn* in) {
    unsigned lo = fz_u8(in);
    return (uint16_t)(lo | (unsigned)fz_u8(in) << 8);
}

static inline uint32_t fz_u32(fzIn* in) {
    uint32_t lo = fz_u16(in);
    return lo | (uint32_t)fz_u16(in) << 16;
}

static inline uint64_t fz_u64(fzIn* in) {
    uint64_t lo = fz_u32(in);
    return lo | (uint64_t)fz_u32(in) << 32;
}

// Up to max bytes into dst (fewer at the end of the input); returns how many.
static inline size_t fz_bytes(fzIn* in, uint8_t* dst, size_t max) {
    size_t k = max < in->n ? max : in->n;
    memcpy(dst, in->p, k);
    in->p += k;
    in->n -= k;
    return k;
}

// A broken invariant: say which, then abort() (libFuzzer saves the input as crash-<sha1>).
#define FZ_CHECK(cond)                                                                                                 \
    do {                                                                                                               \
        if (!(cond)) {                                                                                                 \
            fprintf(stderr, "%s:%d: invariant broken: %s\n", __FILE__, __LINE__, #cond);                               \
            abort();                                                                                                   \
        }                                                                                                              \
    } while (0)

#endif  // VF_FUZZ_INPUT_H
