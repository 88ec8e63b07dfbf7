// vf_inputs.c: the check of a table's inputs (vf_inputs.h), SHA-256 by libsodium.
#define _POSIX_C_SOURCE 200809L
#include "vf_inputs.h"

#include <errno.h>
#include <sodium.h>
#include <stdio.h>
#include <string.h>

#define READ_CHUNK 65536  // bytes read at a time

// SHA-256 of path as hex into hex[65]: 1 done, 0 no such file, -1 another error (errno).
static int file_sha256(const char* path, char hex[65]) {
    static unsigned char buf[READ_CHUNK];
    FILE* f = fopen(path, "rb");
    if (!f) return errno == ENOENT ? 0 : -1;
    crypto_hash_sha256_state st;
    crypto_hash_sha256_init(&st);
    size_t got;
    while ((got = fread(buf, 1, sizeof buf, f)) > 0) crypto_hash_sha256_update(&st, buf, got);  // bound: file size
    int bad = ferror(f);
    fclose(f);
    if (bad) return -1;
    unsigned char h[crypto_hash_sha256_BYTES];
    crypto_hash_sha256_final(&st, h);
    sodium_bin2hex(hex, 65, h, sizeof h);
    return 1;
}

int vfi_check(const char* dir, const vfiInput* inputs, int n, char* err, int errsz) {
    if (err && errsz > 0) err[0] = 0;
    if (n <= 0) {
        if (err) snprintf(err, (size_t)errsz, "the table records no inputs (not made by make gen): regenerate it");
        return -1;
    }
    for (int i = 0; i < n; i++) {  // bound: n inputs (VF_TABLE_NINPUTS)
        char path[VFI_PATH_MAX];
        int len = snprintf(path, sizeof path, "%s/%s", dir, inputs[i].file);
        if (len < 0 || (size_t)len >= sizeof path) {
            if (err) snprintf(err, (size_t)errsz, "%s/%s: path too long", dir, inputs[i].file);
            return -1;
        }
        char hex[65] = "";
        int r = file_sha256(path, hex);
        const char* want = inputs[i].sha256;
        if (r < 0) {
            if (err) snprintf(err, (size_t)errsz, "%s: cannot read: %s", path, strerror(errno));
            return -1;
        }
        if (r == 0 && !want[0]) continue;  // absent then, absent now
        if (r == 0 || !want[0] || strcmp(hex, want) != 0) {
            if (err)
                snprintf(err, (size_t)errsz, "%s %s after make gen%s%.16s%s%.16s%s", path,
                         r == 0 ? "is gone" : (!want[0] ? "appeared" : "changed"), r && want[0] ? " (sha256 " : "",
                         r && want[0] ? hex : "", r && want[0] ? "... now, " : "", r && want[0] ? want : "",
                         r && want[0] ? "... in the table)" : "");
            return -1;
        }
    }
    return 0;
}
