// can_secoc: AUTOSAR-SecOC-style authentication of the verifsa CAN frames (docs/can.md,
// "Authentication"). Pure functions and a small receiver state machine: no sockets, no
// allocation, O(1) per call (one or two HMAC-SHA-256 over 24 bytes, can/vf_key.h).
//
// Each authenticated frame (ARM_CANCEL, ARM_CMD, ARM_STATUS and both heartbeats: the "authentic
// PDU", unchanged, 1..8 bytes) is followed on the bus by its authenticator frame (the
// "cryptographic PDU", SecOC's secured-PDU collection) with ID = the PDU's ID +
// VF_CAN_AUTH_ID_OFFSET and 8 bytes:
//   0..3  freshness  low 32 bits of the full 64-bit freshness value (FV), little-endian
//   4..7  mac        the first VF_CAN_MAC_BYTES of HMAC-SHA-256(key, [id BE32, data[0..dlc-1],
//                    FV BE64]) (vfk_mac's length-prefixed parts: the DLC is in the MAC)
// The FV is a time-based counter: the sender's CLOCK_REALTIME in microseconds, made strictly
// increasing (FV = max(last FV + 1, now)); a restarted sender therefore continues above every
// value it sent before, without a persisted counter. The receiver reconstructs the full FV as the
// smallest value above the last accepted one that has the transmitted low 32 bits, accepts it only
// within VF_CAN_FV_WINDOW_US of its own clock, and starts (init) with "last accepted" = its start
// time, so nothing sent before it started is accepted.
// The receiver holds up to VF_CAN_SECOC_PENDING PDUs of its ID and pairs an authenticator with the
// held PDU its MAC verifies for: a frame without the key (a forged PDU or authenticator) between a
// genuine PDU and its authenticator costs nothing (issue 25, item 12).
//
// Return values: >= 0 success, else a negated VF_CAN_E_* code (can_proto.h).
#ifndef VF_CAN_SECOC_H
#define VF_CAN_SECOC_H

#include <linux/can.h>
#include <stdint.h>

#include "can_proto.h"
#include "vf_key.h"

#define VF_CAN_AUTH_ID_OFFSET         0x10u  // authenticator ID = PDU ID + this (higher: sent after it)
#define VF_CAN_ID_ARM_CANCEL_AUTH     (VF_CAN_ID_ARM_CANCEL + VF_CAN_AUTH_ID_OFFSET)      // 0x118
#define VF_CAN_ID_ARM_CMD_AUTH        (VF_CAN_ID_ARM_CMD + VF_CAN_AUTH_ID_OFFSET)         // 0x120
#define VF_CAN_ID_ARM_STATUS_AUTH     (VF_CAN_ID_ARM_STATUS + VF_CAN_AUTH_ID_OFFSET)      // 0x121
#define VF_CAN_ID_EXEC_HEARTBEAT_AUTH (VF_CAN_ID_EXEC_HEARTBEAT + VF_CAN_AUTH_ID_OFFSET)  // 0x720
#define VF_CAN_ID_ARM_HEARTBEAT_AUTH  (VF_CAN_ID_ARM_HEARTBEAT + VF_CAN_AUTH_ID_OFFSET)   // 0x721
#define VF_CAN_DLC_AUTH               8
#define VF_CAN_FV_TX_BYTES            4        // freshness bits on the bus: 32
#define VF_CAN_MAC_BYTES              4        // truncated MAC: 32 bits (>= VFK_MAC_MIN)
#define VF_CAN_FV_WINDOW_US           2000000  // accept an FV within +-2 s of the receiver's clock
#define VF_CAN_AUTH_WAIT_MS           100      // a PDU whose authenticator has not come by then: dropped
#define VF_CAN_SECOC_PENDING          4        // PDUs of one ID held for their authenticators at once

#if VF_CAN_MAC_BYTES < VFK_MAC_MIN || VF_CAN_FV_TX_BYTES + VF_CAN_MAC_BYTES != VF_CAN_DLC_AUTH
#error "the authenticator frame's layout does not add up"
#endif

// Receiver counters (monotonic from init): each rejected PDU is counted under exactly one reason.
typedef struct vf_can_secoc_counters_ {
    int64_t auth_ok;     // PDUs authenticated and passed on
    int64_t rej_unauth;  // PDUs without an authenticator (none verified for them within the wait,
                         // pushed out by VF_CAN_SECOC_PENDING newer ones, or older than the PDU an
                         // authenticator verified for), and authenticators with no PDU held
    int64_t rej_mac;     // authenticators whose MAC verifies for no held PDU (forged, wrong key,
                         // corrupted, or a foreign PDU's): the held PDUs stay for their own
    int64_t rej_replay;  // PDUs whose authenticator's MAC is right for an FV already accepted (replay)
    int64_t rej_fresh;   // PDUs whose authenticator's MAC is right but the FV outside the window
    int64_t tx_auth;     // authenticators made (sender side)
} vf_can_secoc_counters;

typedef struct vf_can_secoc_ {
    const vfkKey* key;  // NULL: unauthenticated (PDUs pass at once, no authenticator frames)
    canid_t pdu_id;     // the PDU this receiver authenticates (its authenticator: + offset)
    uint64_t tx_fv;     // last FV sent
    uint64_t rx_fv;     // last FV accepted (init: the receiver's start time)
    int npending;       // PDUs waiting for their authenticators, oldest first (<= VF_CAN_SECOC_PENDING)
    struct can_frame pending[VF_CAN_SECOC_PENDING];
    int64_t pending_us[VF_CAN_SECOC_PENDING];  // when each arrived [us, the caller's clock]
    vf_can_secoc_counters n;
} vf_can_secoc;

// Initialise s for a receiver of pdu_id (and a sender) at real_us (CLOCK_REALTIME [us]).
// key NULL: no authentication.
void vf_can_secoc_init(vf_can_secoc* s, const vfkKey* key, canid_t pdu_id, int64_t real_us);

// Sender: the authenticator frame for pdu (an encoded frame of any ID, 1..8 bytes) with a new FV
// taken from real_us. Fails: -VF_CAN_E_ARG (NULL, no key, pdu not 1..8 bytes of a standard ID).
int vf_can_secoc_tx(vf_can_secoc* s, const struct can_frame* pdu, int64_t real_us, struct can_frame* auth);

// Receiver: f is either this receiver's PDU (held until its authenticator arrives, the oldest
// held one dropped when VF_CAN_SECOC_PENDING are held; returns 0) or its authenticator, tried
// against each held PDU, oldest first (O(VF_CAN_SECOC_PENDING) MACs): returns 1 with *out = the
// PDU it verifies for (right MAC, fresh FV; the PDUs held before it are dropped, the later ones
// stay), else -VF_CAN_E_UNAUTH (nothing held), -VF_CAN_E_REPLAY or -VF_CAN_E_FRESH (right MAC
// for a held PDU, which is dropped), -VF_CAN_E_MAC (no held PDU's: they all stay), counted.
// real_us: the receiver's CLOCK_REALTIME [us]; now_us: its monotonic clock. Without a key, the PDU
// is returned at once (1). Frames of other IDs: -VF_CAN_E_ID (not counted here).
int vf_can_secoc_rx(vf_can_secoc* s, const struct can_frame* f, int64_t now_us, int64_t real_us, struct can_frame* out);

// Receiver: drop (and count as unauthenticated) the PDUs whose authenticator has not come within
// VF_CAN_AUTH_WAIT_MS. Returns the number dropped.
int vf_can_secoc_poll(vf_can_secoc* s, int64_t now_us);

// Pure helpers (vf_can_secoc_tx/_rx use them; so do the codec tool and the fuzz harness).
// The authenticator frame for pdu with the full freshness value fv.
// Fails: -VF_CAN_E_ARG (NULL, key not loaded, pdu not 1..8 bytes of a standard ID).
int vf_can_auth_encode(const vfkKey* key, const struct can_frame* pdu, uint64_t fv, struct can_frame* auth);

// Check auth (an authenticator frame for pdu) against the last accepted FV last_fv and the
// receiver's clock real_us. Returns 0 with *fv = the reconstructed full FV when authentic and
// fresh; else -VF_CAN_E_ID / -VF_CAN_E_LEN (auth is not pdu's authenticator frame), -VF_CAN_E_MAC,
// -VF_CAN_E_REPLAY (right MAC, FV <= last_fv but inside the window), -VF_CAN_E_FRESH (right
// MAC, FV outside real_us +- VF_CAN_FV_WINDOW_US). Nothing is changed.
int vf_can_auth_check(const vfkKey* key, const struct can_frame* pdu, const struct can_frame* auth, uint64_t last_fv,
                      int64_t real_us, uint64_t* fv);

#endif  // VF_CAN_SECOC_H
