// vf_key.h: the per-deployment message key and its MAC (issue 15). Prefix vfk_.
//
// One key authenticates every message of a deployment: LCM props, decisions, arm commands, arm
// status and executor status (full 32-byte HMAC-SHA-256 tags), and the CAN frames of the actuator
// link (the same HMAC truncated, AUTOSAR SecOC style). The crypto is libsodium's
// (crypto_auth_hmacsha256, sodium_memcmp); nothing here is home-made but the framing.
//
// Key file (made by `core/authkey.py`, docs/runtime.md "Security model"): one line of 64 hex
// digits (32 bytes), an optional trailing newline, nothing else; a regular file that only its owner
// may read or write (mode 0600 or 0400). Anything else is refused with a message that says why.
//
// The MAC is over a list of parts, each preceded by its length as 4 big-endian bytes, so that no
// two different lists give the same bytes (channel "ab" + message "c" is not "a" + "bc").
#ifndef VF_KEY_H
#define VF_KEY_H

#include <stddef.h>
#include <stdint.h>

#define VFK_KEY_BYTES 32  // key length [bytes]
#define VFK_MAC_BYTES 32  // full HMAC-SHA-256 tag [bytes]
#define VFK_MAC_MIN   4   // shortest truncated tag vfk_verify accepts [bytes]
#define VFK_PARTS_MAX 8   // parts one MAC may cover

typedef struct vfkKey_ {
    uint8_t k[VFK_KEY_BYTES];
    int loaded;  // 1 after a successful vfk_load
} vfkKey;

typedef struct vfkPart_ {
    const void* p;
    size_t n;
} vfkPart;

// Initialise libsodium. Returns 0, or -1 when it cannot start (then nothing here may be used).
int vfk_init(void);

// Read the key file at path into key. Returns 0, or -1 with a one-line reason in err (quoting the
// path, the mode or the offending content) when the file is missing, unreadable, not a regular
// file, readable or writable by group or others, or not exactly 64 hex digits.
int vfk_load(vfkKey* key, const char* path, char* err, size_t errlen);

// The HMAC-SHA-256 of the length-prefixed parts under key into out[VFK_MAC_BYTES].
// n must be 1..VFK_PARTS_MAX. Returns 0, or -1 when key is not loaded or n is out of range.
int vfk_mac(const vfkKey* key, const vfkPart* parts, int n, uint8_t out[VFK_MAC_BYTES]);

// 1 when tag (the first taglen bytes of the MAC of parts, VFK_MAC_MIN..VFK_MAC_BYTES) is right,
// 0 when it is not or the arguments are out of range. Constant time in the tag's content.
int vfk_verify(const vfkKey* key, const vfkPart* parts, int n, const uint8_t* tag, size_t taglen);

// The tag of an LCM message (docs/runtime.md "Security model"): the MAC of the parts
// "verifsa/1", channel, enc[0..n) (the message LCM-encoded with its mac field all zero) into
// out[VFK_MAC_BYTES]. Returns 0, or -1 (key not loaded; out is then all zero).
#define VFK_LCM_DOMAIN "verifsa/1"
int vfk_lcmTag(const vfkKey* key, const char* channel, const void* enc, size_t n, uint8_t out[VFK_MAC_BYTES]);

// 1 when tag is the right vfk_lcmTag of channel and enc[0..n), else 0 (constant time).
int vfk_lcmVerify(const vfkKey* key, const char* channel, const void* enc, size_t n, const uint8_t tag[VFK_MAC_BYTES]);

// The tag check every LCM receiver applies (the executor's props and arm status, the arm's
// commands; docs/runtime.md "Receive rules" 1): VFK_UNTAGGED when sender is 0 or the tag is all
// zero, VFK_BADTAG when it is not the right vfk_lcmTag of channel and zeroed[0..n) (the message
// re-encoded with its tag zeroed; n < 0: it could not be), else VFK_TAG_OK.
#define VFK_TAG_OK   0
#define VFK_UNTAGGED 1
#define VFK_BADTAG   2
int vfk_lcmCheck(const vfkKey* key, const char* channel, const void* zeroed, int n, int32_t sender,
                 const uint8_t tag[VFK_MAC_BYTES]);

// Overwrite the key (sodium_memzero) and mark it not loaded.
void vfk_wipe(vfkKey* key);

#endif  // VF_KEY_H
