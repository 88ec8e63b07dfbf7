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

#define VFK_HMAC_STATE_BYTES 256  // room for libsodium's crypto_auth_hmacsha256_state (208 B; asserted)

typedef struct vfkKey_ {
    uint8_t k[VFK_KEY_BYTES];
    int loaded;  // 1 after a successful vfk_load
    // HMAC-SHA-256 keyed with k (its two pad blocks hashed: 2 of a props tag's 8 SHA-256 blocks),
    // made once by vfk_load / vfk_prepare; each MAC starts from a copy. Used only while pk == k and
    // prepared is VFK_PREPARED (a key filled in by hand is MACed from k, as before).
    uint32_t prepared;
    uint8_t pk[VFK_KEY_BYTES];
    _Alignas(16) uint8_t hmac[VFK_HMAC_STATE_BYTES];
} vfkKey;
#define VFK_PREPARED 0x76666b50u  // vfkKey.prepared when hmac holds k's keyed state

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

// Hash k's pad blocks once (vfkKey.hmac), so that each MAC hashes only its message; vfk_load
// does it. A MAC is the same with or without it.
void vfk_prepare(vfkKey* key);

// libsodium started (vfk_init) and the key file at path read (vfk_load): what every program that
// takes --key calls, once, at start-up. Returns 0, or -1 with a one-line reason in err ("libsodium
// cannot start", or vfk_load's, quoting the path).
int vfk_open(vfkKey* key, const char* path, char* err, size_t errlen);

// --- the receive rule (docs/runtime.md "Receive rules"), one for every LCM receiver -------------
// The executor (runtime/vf_lcm.c: props, arm status) and the simulated arm (sim/lcm_io.c: arm
// commands) admit a received message with vfk_admit and, once they acted on it, move the mark with
// vfk_follow. Every tagged message has its mac[VFK_MAC_BYTES] field last (lcmtypes/*.lcm), so the
// tag is the last VFK_MAC_BYTES bytes of the received encoding and is checked in place: one MAC,
// no re-encode and no copy (vfk_lcmCheckRaw).

// Freshness window by default (vf-exec --fresh-ms, the simulator's arm commands) [us].
#define VFK_FRESH_US_DEFAULT 30000000

// What vfk_admit says: VFK_ADMIT_OK (it goes on), or why it is dropped (counted by the caller).
#define VFK_ADMIT_OK     0
#define VFK_ADMIT_AUTH   1  // rule 1, key set: sender 0 or an all-zero tag (rej_auth)
#define VFK_ADMIT_MAC    2  // rule 1, key set: a tag that is not right (rej_mac)
#define VFK_ADMIT_SENDER 3  // rule 2: not the sender followed (rej_sender)
#define VFK_ADMIT_REPLAY 4  // rule 3, key set: too old, the same tag again, or out of order (rej_replay)

// How a receiver applies the rule to one channel.
typedef struct vfkRule_ {
    const vfkKey* key;  // NULL: UNAUTHENTICATED (rules 1 and 3 off; tags not checked)
    int64_t fresh_us;   // rule 3: stamped longer than this before the receiver's clock: a replay (<= 0: off)
    int64_t follow_us;  // rule 2: another sender is followed after the followed one was silent this
                        // long [us]; < 0: rule 2 off (the simulated arm obeys whoever has the key)
    int ordered;        // rule 3: a stamp before the last accepted one, or as old with a lower seq, is
                        // a replay (props, arm commands); 0: only the same tag again (arm status)
} vfkRule;

// The publisher followed on one channel and the replay mark (zero it before the first message).
typedef struct vfkFollow_ {
    int32_t sender;              // the publisher followed (valid when seen)
    int seen;                    // 1 after the first accepted message
    int64_t last_mono;           // when the last accepted message arrived [us, monotonic]
    int64_t utime, seq;          // of the last accepted message: the replay high-water mark
    uint8_t tag[VFK_MAC_BYTES];  // and its tag
} vfkFollow;

// The tag check of rule 1 on a received encoding raw[0..n) whose last VFK_MAC_BYTES bytes are its
// tag: VFK_UNTAGGED (sender 0 or an all-zero tag), VFK_BADTAG (n < VFK_MAC_BYTES, or not the
// vfk_lcmTag of channel and raw with those bytes zero), else VFK_TAG_OK. Reads raw only: the MAC
// covers raw[0..n-VFK_MAC_BYTES) and VFK_MAC_BYTES zero bytes. Constant time in the tag.
int vfk_lcmCheckRaw(const vfkKey* key, const char* channel, const void* raw, int n, int32_t sender);

// Whether a message received on channel may go on (VFK_ADMIT_OK) or why not (VFK_ADMIT_*), by
// rules 1 to 3 in this order: raw[0..n): the received encoding (mac last; only read with a key);
// sender, utime, seq: its decoded fields; real_us, mono_us: the receiver's clocks now. Changes
// nothing: the caller judges the message, then calls vfk_follow if it was accepted.
int vfk_admit(const vfkRule* r, const vfkFollow* f, const char* channel, const void* raw, int n, int32_t sender,
              int64_t utime, int64_t seq, int64_t real_us, int64_t mono_us);

// The message admitted (raw[0..n), its tag last) was accepted: follow its sender, move the mark.
void vfk_follow(vfkFollow* f, const void* raw, int n, int32_t sender, int64_t utime, int64_t seq, int64_t mono_us);

// The tag of the message buf[0..n) (mac last, all zero) on channel written into its last
// VFK_MAC_BYTES bytes in place: one encode and one MAC to send a tagged message. Returns 0, or -1
// (key not loaded, n < VFK_MAC_BYTES: buf unchanged).
int vfk_lcmSeal(const vfkKey* key, const char* channel, void* buf, int n);

// The admission reason's name, as counted ("wrong tag (rej_mac)"); "?" for another value.
const char* vfk_admitName(int why);

#endif  // VF_KEY_H
