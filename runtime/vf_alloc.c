// vf_alloc.c: allocation counter for the vf-exec-count variant (the no-allocation test).
// Interposes malloc and its relatives for the whole process, glib and LCM's threads included
// (the executable's definitions come first in symbol lookup), forwarding to glibc's __libc_*.
// After vf_allocArm() every call is counted; vf-exec prints the count when it stops.
#define _GNU_SOURCE
#include <errno.h>
#include <stdatomic.h>
#include <stddef.h>

extern void* __libc_malloc(size_t n);
extern void* __libc_calloc(size_t n, size_t size);
extern void* __libc_realloc(void* p, size_t n);
extern void* __libc_memalign(size_t align, size_t n);
extern void __libc_free(void* p);

static atomic_int armed;
static atomic_long count;
static atomic_long count_main;
static _Thread_local int is_main;

static void note(void) {
    if (atomic_load_explicit(&armed, memory_order_relaxed)) {
        atomic_fetch_add(&count, 1);
        if (is_main) atomic_fetch_add(&count_main, 1);
    }
}

// Start counting (called by the main thread when start-up is over).
void vf_allocArm(void) {
    is_main = 1;
    atomic_store(&armed, 1);
}

// Allocation calls since vf_allocArm, all threads.
long vf_allocCount(void) { return atomic_load(&count); }

// Allocation calls since vf_allocArm, the main thread only.
long vf_allocCountMain(void) { return atomic_load(&count_main); }

void* malloc(size_t n) {
    note();
    return __libc_malloc(n);
}
void* calloc(size_t n, size_t size) {
    note();
    return __libc_calloc(n, size);
}
void* realloc(void* p, size_t n) {
    note();
    return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* memalign(size_t align, size_t n) {
    note();
    return __libc_memalign(align, n);
}
void* aligned_alloc(size_t align, size_t n) {
    note();
    return __libc_memalign(align, n);
}
int posix_memalign(void** out, size_t align, size_t n) {
    note();
    void* p = __libc_memalign(align, n);
    if (!p) return ENOMEM;
    *out = p;
    return 0;
}
