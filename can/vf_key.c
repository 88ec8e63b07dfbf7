// vf_key.c: key file reading and HMAC-SHA-256 over length-prefixed parts (vf_key.h), libsodium.
#define _POSIX_C_SOURCE 200809L
#include "vf_key.h"

#include <errno.h>
#include <fcntl.h>
#include <sodium.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int vfk_init(void) { return sodium_init() < 0 ? -1 : 0; }

_Static_assert(sizeof(crypto_auth_hmacsha256_state) <= VFK_HMAC_STATE_BYTES, "VFK_HMAC_STATE_BYTES too small");
_Static_assert(_Alignof(crypto_auth_hmacsha256_state) <= 16, "vfkKey.hmac alignment too small");

void vfk_prepare(vfkKey* key) {
    crypto_auth_hmacsha256_state st;
    crypto_auth_hmacsha256_init(&st, key->k, VFK_KEY_BYTES);
    memcpy(key->hmac, &st, sizeof st);
    memcpy(key->pk, key->k, VFK_KEY_BYTES);
    key->prepared = VFK_PREPARED;
    sodium_memzero(&st, sizeof st);
}

// st keyed with key->k: a copy of the prepared state, or hashed now.
static void hmac_start(const vfkKey* key, crypto_auth_hmacsha256_state* st) {
    if (key->prepared == VFK_PREPARED && !memcmp(key->pk, key->k, VFK_KEY_BYTES))
        memcpy(st, key->hmac, sizeof *st);
    else
        crypto_auth_hmacsha256_init(st, key->k, VFK_KEY_BYTES);
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

int vfk_load(vfkKey* key, const char* path, char* err, size_t errlen) {
    key->loaded = 0;
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "key file '%.200s': %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        snprintf(err, errlen, "key file '%.200s' is not a regular file", path);
        close(fd);
        return -1;
    }
    if (st.st_mode & (S_IRWXG | S_IRWXO)) {
        snprintf(err, errlen, "key file '%.200s' has mode %04o: others may read it (chmod 600)", path,
                 (unsigned)(st.st_mode & 07777));
        close(fd);
        return -1;
    }
    char buf[2 * VFK_KEY_BYTES + 3];
    ssize_t got = read(fd, buf, sizeof buf);
    close(fd);
    size_t n = got > 0 ? (size_t)got : 0;
    if (n > 0 && buf[n - 1] == '\n') n--;
    int bad = n != 2 * VFK_KEY_BYTES;
    for (size_t i = 0; !bad && i < n; i++) bad = hexval(buf[i]) < 0;
    if (bad) {
        sodium_memzero(buf, sizeof buf);
        snprintf(err, errlen, "key file '%.200s' is not one line of %d hex digits (%zd bytes read)", path,
                 2 * VFK_KEY_BYTES, got);
        return -1;
    }
    for (size_t i = 0; i < VFK_KEY_BYTES; i++) key->k[i] = (uint8_t)(hexval(buf[2 * i]) << 4 | hexval(buf[2 * i + 1]));
    sodium_memzero(buf, sizeof buf);
    key->loaded = 1;
    vfk_prepare(key);
    return 0;
}

int vfk_mac(const vfkKey* key, const vfkPart* parts, int n, uint8_t out[VFK_MAC_BYTES]) {
    if (!key || !key->loaded || n < 1 || n > VFK_PARTS_MAX) return -1;
    crypto_auth_hmacsha256_state st;
    hmac_start(key, &st);
    for (int i = 0; i < n; i++) {
        uint32_t len = (uint32_t)parts[i].n;
        uint8_t be[4] = {(uint8_t)(len >> 24), (uint8_t)(len >> 16), (uint8_t)(len >> 8), (uint8_t)len};
        crypto_auth_hmacsha256_update(&st, be, sizeof be);
        if (parts[i].n) crypto_auth_hmacsha256_update(&st, parts[i].p, parts[i].n);
    }
    crypto_auth_hmacsha256_final(&st, out);
    sodium_memzero(&st, sizeof st);
    return 0;
}

int vfk_verify(const vfkKey* key, const vfkPart* parts, int n, const uint8_t* tag, size_t taglen) {
    uint8_t mac[VFK_MAC_BYTES];
    if (!tag || taglen < VFK_MAC_MIN || taglen > VFK_MAC_BYTES) return 0;
    if (vfk_mac(key, parts, n, mac) != 0) return 0;
    int ok = sodium_memcmp(mac, tag, taglen) == 0;
    sodium_memzero(mac, sizeof mac);
    return ok;
}

int vfk_lcmTag(const vfkKey* key, const char* channel, const void* enc, size_t n, uint8_t out[VFK_MAC_BYTES]) {
    vfkPart parts[3] = {{VFK_LCM_DOMAIN, sizeof VFK_LCM_DOMAIN - 1}, {channel, strlen(channel)}, {enc, n}};
    memset(out, 0, VFK_MAC_BYTES);
    return vfk_mac(key, parts, 3, out);
}

int vfk_lcmVerify(const vfkKey* key, const char* channel, const void* enc, size_t n, const uint8_t tag[VFK_MAC_BYTES]) {
    vfkPart parts[3] = {{VFK_LCM_DOMAIN, sizeof VFK_LCM_DOMAIN - 1}, {channel, strlen(channel)}, {enc, n}};
    return vfk_verify(key, parts, 3, tag, VFK_MAC_BYTES);
}

int vfk_lcmCheck(const vfkKey* key, const char* channel, const void* zeroed, int n, int32_t sender,
                 const uint8_t tag[VFK_MAC_BYTES]) {
    int zero = 1;
    for (int i = 0; i < VFK_MAC_BYTES; i++) zero &= tag[i] == 0;  // bound: VFK_MAC_BYTES
    if (sender == 0 || zero) return VFK_UNTAGGED;
    if (n < 0 || !vfk_lcmVerify(key, channel, zeroed, (size_t)n, tag)) return VFK_BADTAG;
    return VFK_TAG_OK;
}

void vfk_wipe(vfkKey* key) {
    sodium_memzero(key, sizeof *key);  // the key, its copy and its keyed state
    key->loaded = 0;
}

int vfk_open(vfkKey* key, const char* path, char* err, size_t errlen) {
    key->loaded = 0;
    if (vfk_init() < 0) {
        snprintf(err, errlen, "libsodium cannot start");
        return -1;
    }
    return vfk_load(key, path, err, errlen) < 0 ? -1 : 0;
}

// The MAC of "verifsa/1", channel, raw[0..n) with its last VFK_MAC_BYTES bytes read as zero.
static int lcm_mac_raw(const vfkKey* key, const char* channel, const uint8_t* raw, size_t n,
                       uint8_t out[VFK_MAC_BYTES]) {
    static const uint8_t zero[VFK_MAC_BYTES];
    if (!key || !key->loaded || n < VFK_MAC_BYTES) return -1;
    const char* dom = VFK_LCM_DOMAIN;
    const size_t len[3] = {sizeof VFK_LCM_DOMAIN - 1, strlen(channel), n};
    const void* p[2] = {dom, channel};
    crypto_auth_hmacsha256_state st;
    hmac_start(key, &st);
    for (int i = 0; i < 3; i++) {  // bound: the three parts of vfk_lcmTag
        uint8_t be[4] = {(uint8_t)(len[i] >> 24), (uint8_t)(len[i] >> 16), (uint8_t)(len[i] >> 8), (uint8_t)len[i]};
        crypto_auth_hmacsha256_update(&st, be, sizeof be);
        if (i < 2 && len[i]) crypto_auth_hmacsha256_update(&st, p[i], len[i]);
    }
    if (n > VFK_MAC_BYTES) crypto_auth_hmacsha256_update(&st, raw, n - VFK_MAC_BYTES);
    crypto_auth_hmacsha256_update(&st, zero, VFK_MAC_BYTES);
    crypto_auth_hmacsha256_final(&st, out);
    sodium_memzero(&st, sizeof st);
    return 0;
}

int vfk_lcmCheckRaw(const vfkKey* key, const char* channel, const void* raw, int n, int32_t sender) {
    if (n < VFK_MAC_BYTES) return VFK_BADTAG;
    const uint8_t* tag = (const uint8_t*)raw + n - VFK_MAC_BYTES;
    int zero = 1;
    for (int i = 0; i < VFK_MAC_BYTES; i++) zero &= tag[i] == 0;  // bound: VFK_MAC_BYTES
    if (sender == 0 || zero) return VFK_UNTAGGED;
    uint8_t mac[VFK_MAC_BYTES];
    if (lcm_mac_raw(key, channel, raw, (size_t)n, mac) != 0) return VFK_BADTAG;
    int ok = sodium_memcmp(mac, tag, VFK_MAC_BYTES) == 0;
    sodium_memzero(mac, sizeof mac);
    return ok ? VFK_TAG_OK : VFK_BADTAG;
}

int vfk_lcmSeal(const vfkKey* key, const char* channel, void* buf, int n) {
    uint8_t mac[VFK_MAC_BYTES];
    if (n < VFK_MAC_BYTES || lcm_mac_raw(key, channel, buf, (size_t)n, mac) != 0) return -1;
    memcpy((uint8_t*)buf + n - VFK_MAC_BYTES, mac, VFK_MAC_BYTES);
    return 0;
}

int vfk_admit(const vfkRule* r, const vfkFollow* f, const char* channel, const void* raw, int n, int32_t sender,
              int64_t utime, int64_t seq, int64_t real_us, int64_t mono_us) {
    if (r->key) {  // 1: authentication
        int why = vfk_lcmCheckRaw(r->key, channel, raw, n, sender);
        if (why == VFK_UNTAGGED) return VFK_ADMIT_AUTH;
        if (why != VFK_TAG_OK) return VFK_ADMIT_MAC;
    }
    // 2: the publisher followed (without a key too: the sender id is then only a claim)
    if (r->follow_us >= 0 && f->seen && sender != f->sender && mono_us - f->last_mono <= r->follow_us)
        return VFK_ADMIT_SENDER;
    if (r->key) {  // 3: freshness (n >= VFK_MAC_BYTES here: the tag was right)
        if (r->fresh_us > 0 && utime < real_us - r->fresh_us) return VFK_ADMIT_REPLAY;
        const uint8_t* tag = (const uint8_t*)raw + n - VFK_MAC_BYTES;
        if (f->seen && !memcmp(tag, f->tag, VFK_MAC_BYTES)) return VFK_ADMIT_REPLAY;
        if (r->ordered && f->seen && (utime < f->utime || (utime == f->utime && seq < f->seq))) return VFK_ADMIT_REPLAY;
    }
    return VFK_ADMIT_OK;
}

void vfk_follow(vfkFollow* f, const void* raw, int n, int32_t sender, int64_t utime, int64_t seq, int64_t mono_us) {
    f->sender = sender;
    f->seen = 1;
    f->last_mono = mono_us;
    f->utime = utime;
    f->seq = seq;
    if (n >= VFK_MAC_BYTES)
        memcpy(f->tag, (const uint8_t*)raw + n - VFK_MAC_BYTES, VFK_MAC_BYTES);
    else
        memset(f->tag, 0, VFK_MAC_BYTES);
}

const char* vfk_admitName(int why) {
    static const char* const names[] = {"ok", "no tag or sender 0 (rej_auth)", "wrong tag (rej_mac)",
                                        "not the sender followed (rej_sender)", "replayed (rej_replay)"};
    return why >= VFK_ADMIT_OK && why <= VFK_ADMIT_REPLAY ? names[why] : "?";
}
