// can_secoc: AUTOSAR-SecOC-style authentication of the verifsa CAN frames (docs/can.md,
// "Authentication"). Pure functions and a small receiver state machine: no sockets, no
// allocation, O(1) per call (one or two HMAC-SHA-256 over 24 bytes, can/vf_key.h).
//
// Each authenticated frame (ARM_CMD, ARM_STATUS: the "authentic PDU", unchanged, 8 bytes) is
// followed on the bus by its authenticator frame (the "cryptographic PDU", SecOC's secured-PDU
// collection) with ID = the PDU's ID + VF_CAN_AUTH_ID_OFFSET and 8 bytes:
//   0..3  freshness  low 32 bits of the full 64-bit freshness value (FV), little-endian
//   4..7  mac        the first VF_CAN_MAC_BYTES of HMAC-SHA-256(key, [id BE32, data[0..7], FV BE64])
//                    (vfk_mac's length-prefixed parts)
// The FV is a time-based counter: the sender's CLOCK_REALTIME in microseconds, made strictly
// increasing (FV = max(last FV + 1, now)); a restarted sender therefore continues above every
// value it sent before, without a persisted counter. The receiver reconstructs the full FV as the
// smallest value above the last accepted one that has the transmitted low 32 bits, accepts it only
// within VF_CAN_FV_WINDOW_US of its own clock, and starts (init) with "last accepted" = its start
// time, so nothing sent before it started is accepted.
//
// Return values: >= 0 success, else a negated VF_CAN_E_* code (can_proto.h).
#ifndef VF_CAN_SECOC_H
#define VF_CAN_SECOC_H

#include <linux/can.h>
#include <stdint.h>

#include "can_proto.h"
#include "vf_key.h"

#define VF_CAN_AUTH_ID_OFFSET     0x10u  // authenticator ID = PDU ID + this (higher: sent after it)
#define VF_CAN_ID_ARM_CMD_AUTH    (VF_CAN_ID_ARM_CMD + VF_CAN_AUTH_ID_OFFSET)     // 0x120
#define VF_CAN_ID_ARM_STATUS_AUTH (VF_CAN_ID_ARM_STATUS + VF_CAN_AUTH_ID_OFFSET)  // 0x121
#define VF_CAN_DLC_AUTH           8
#define VF_CAN_FV_TX_BYTES        4        // freshness bits on the bus: 32
#define VF_CAN_MAC_BYTES          4        // truncated MAC: 32 bits (>= VFK_MAC_MIN)
#define VF_CAN_FV_WINDOW_US       2000000  // accept an FV within +-2 s of the receiver's clock
#define VF_CAN_AUTH_WAIT_MS       100      // a PDU whose authenticator has not come by then: dropped

#if VF_CAN_MAC_BYTES < VFK_MAC_MIN || VF_CAN_FV_TX_BYTES + VF_CAN_MAC_BYTES != VF_CAN_DLC_AUTH
#error "the authenticator frame's layout does not add up"
#endif

// Receiver counters (monotonic from init): each rejected PDU is counted under exactly one reason.
typedef struct vf_can_secoc_counters_ {
    int64_t auth_ok;     // PDUs authenticated and passed on
    int64_t rej_unauth;  // PDUs without an authenticator (none followed within the wait, or another
                         // PDU came first), and authenticators with no PDU before them
    int64_t rej_mac;     // wrong MAC (forged, wrong key, corrupted, or paired with a foreign PDU)
    int64_t rej_replay;  // right MAC for a freshness value already accepted (replayed frame)
    int64_t rej_fresh;   // right MAC but the FV outside the window (stale, delayed, from the future)
    int64_t tx_auth;     // authenticators made (sender side)
} vf_can_secoc_counters;

typedef struct vf_can_secoc_ {
    const vfkKey* key;  // NULL: unauthenticated (PDUs pass at once, as protocol v1)
    canid_t pdu_id;     // the PDU this receiver authenticates (its authenticator: + offset)
    uint64_t tx_fv;     // last FV sent
    uint64_t rx_fv;     // last FV accepted (init: the receiver's start time)
    int have_pending;   // a PDU waits for its authenticator
    struct can_frame pending;
    int64_t pending_us;  // when it arrived [us, the caller's clock]
    vf_can_secoc_counters n;
} vf_can_secoc;

// Initialise s for a receiver of pdu_id (and a sender) at real_us (CLOCK_REALTIME [us]).
// key NULL: no authentication.
void vf_can_secoc_init(vf_can_secoc* s, const vfkKey* key, canid_t pdu_id, int64_t real_us);

// Sender: the authenticator frame for pdu (an encoded ARM_CMD or ARM_STATUS) with a new FV taken
// from real_us. Fails: -VF_CAN_E_ARG (NULL, no key, pdu not 8 bytes of a standard ID).
int vf_can_secoc_tx(vf_can_secoc* s, const struct can_frame* pdu, int64_t real_us, struct can_frame* auth);

// Receiver: f is either this receiver's PDU (kept until its authenticator arrives; returns 0) or
// its authenticator (returns 1 with *out = the PDU when authentic; else -VF_CAN_E_UNAUTH,
// -VF_CAN_E_MAC, -VF_CAN_E_REPLAY or -VF_CAN_E_FRESH, counted). real_us: the receiver's
// CLOCK_REALTIME [us]; now_us: its monotonic clock. Without a key, the PDU is returned at once (1).
// Frames of other IDs: -VF_CAN_E_ID (not counted here).
int vf_can_secoc_rx(vf_can_secoc* s, const struct can_frame* f, int64_t now_us, int64_t real_us, struct can_frame* out);

// Receiver: drop (and count as unauthenticated) a PDU whose authenticator has not come within
// VF_CAN_AUTH_WAIT_MS. Returns 1 when one was dropped.
int vf_can_secoc_poll(vf_can_secoc* s, int64_t now_us);

// Pure helpers (vf_can_secoc_tx/_rx use them; so do the codec tool and the fuzz harness).
// The authenticator frame for pdu with the full freshness value fv.
// Fails: -VF_CAN_E_ARG (NULL, key not loaded, pdu not 8 bytes of a standard ID).
int vf_can_auth_encode(const vfkKey* key, const struct can_frame* pdu, uint64_t fv, struct can_frame* auth);

// Check auth (an authenticator frame for pdu) against the last accepted FV last_fv and the
// receiver's clock real_us. Returns 0 with *fv = the reconstructed full FV when authentic and
// fresh; else -VF_CAN_E_ID / -VF_CAN_E_LEN (auth is not pdu's authenticator frame), -VF_CAN_E_MAC,
// -VF_CAN_E_REPLAY (right MAC, FV <= last_fv but inside the window), -VF_CAN_E_FRESH (right
// MAC, FV outside real_us +- VF_CAN_FV_WINDOW_US). Nothing is changed.
int vf_can_auth_check(const vfkKey* key, const struct can_frame* pdu, const struct can_frame* auth, uint64_t last_fv,
                      int64_t real_us, uint64_t* fv);

#endif  // VF_CAN_SECOC_H
