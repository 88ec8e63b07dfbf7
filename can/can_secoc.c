// can_secoc: SecOC-style truncated MAC + freshness for the verifsa CAN frames (see can_secoc.h).
#include "can_secoc.h"

#include <stddef.h>
#include <string.h>

#define FV_TX_MASK 0xffffffffull  // the FV bits that travel (VF_CAN_FV_TX_BYTES)
#define FV_TX_SPAN 0x100000000ull
#define US_PER_MS  1000

static int is_pdu(const struct can_frame* f) {
    return f != NULL && (f->can_id & ~CAN_SFF_MASK) == 0 && f->can_dlc >= 1 && f->can_dlc <= CAN_MAX_DLEN;
}

// The parts the MAC covers: [Data ID (BE32), the PDU's dlc bytes, the full FV (BE64)].
typedef struct {
    uint8_t id[4], fv[8];
    vfkPart parts[3];
} mac_input;

static void mac_input_of(mac_input* m, const struct can_frame* pdu, uint64_t fv) {
    for (int i = 0; i < 4; i++) m->id[i] = (uint8_t)(pdu->can_id >> (8 * (3 - i)));  // 4 bytes
    for (int i = 0; i < 8; i++) m->fv[i] = (uint8_t)(fv >> (8 * (7 - i)));           // 8 bytes
    m->parts[0] = (vfkPart){m->id, sizeof m->id};
    m->parts[1] = (vfkPart){pdu->data, pdu->can_dlc};  // its length is in the MAC (vfk_mac)
    m->parts[2] = (vfkPart){m->fv, sizeof m->fv};
}

static int mac_of(const vfkKey* key, const struct can_frame* pdu, uint64_t fv, uint8_t mac[VFK_MAC_BYTES]) {
    mac_input m;
    mac_input_of(&m, pdu, fv);
    return vfk_mac(key, m.parts, 3, mac);
}

static int mac_ok(const vfkKey* key, const struct can_frame* pdu, uint64_t fv, const uint8_t* tag) {
    mac_input m;
    mac_input_of(&m, pdu, fv);
    return vfk_verify(key, m.parts, 3, tag, VF_CAN_MAC_BYTES);
}

static int in_window(uint64_t fv, uint64_t now) {
    return fv + VF_CAN_FV_WINDOW_US >= now && fv <= now + VF_CAN_FV_WINDOW_US;
}

int vf_can_auth_encode(const vfkKey* key, const struct can_frame* pdu, uint64_t fv, struct can_frame* auth) {
    uint8_t mac[VFK_MAC_BYTES];
    if (key == NULL || !key->loaded || !is_pdu(pdu) || auth == NULL) return -VF_CAN_E_ARG;
    if (mac_of(key, pdu, fv, mac) != 0) return -VF_CAN_E_ARG;
    memset(auth, 0, sizeof *auth);
    auth->can_id = pdu->can_id + VF_CAN_AUTH_ID_OFFSET;
    auth->can_dlc = VF_CAN_DLC_AUTH;
    for (int i = 0; i < VF_CAN_FV_TX_BYTES; i++) auth->data[i] = (uint8_t)(fv >> (8 * i));  // LE
    memcpy(&auth->data[VF_CAN_FV_TX_BYTES], mac, VF_CAN_MAC_BYTES);
    memset(mac, 0, sizeof mac);
    return VF_CAN_OK;
}

int vf_can_auth_check(const vfkKey* key, const struct can_frame* pdu, const struct can_frame* auth, uint64_t last_fv,
                      int64_t real_us, uint64_t* fv) {
    if (key == NULL || !key->loaded || !is_pdu(pdu) || auth == NULL || fv == NULL) return -VF_CAN_E_ARG;
    if (auth->can_id != pdu->can_id + VF_CAN_AUTH_ID_OFFSET) return -VF_CAN_E_ID;
    if (auth->can_dlc != VF_CAN_DLC_AUTH) return -VF_CAN_E_LEN;
    uint64_t low = 0;
    for (int i = VF_CAN_FV_TX_BYTES - 1; i >= 0; i--) low = (low << 8) | auth->data[i];  // LE
    const uint8_t* tag = &auth->data[VF_CAN_FV_TX_BYTES];
    // The largest value <= last_fv with these low bits (if any), and the smallest one above it.
    int have_back = 1;
    uint64_t back = (last_fv & ~FV_TX_MASK) | low;
    if (back > last_fv) {
        if (last_fv < FV_TX_SPAN)
            have_back = 0;
        else
            back -= FV_TX_SPAN;
    }
    uint64_t next = have_back ? back + FV_TX_SPAN : low;
    uint64_t now = real_us > 0 ? (uint64_t)real_us : 0;
    // The window first: right MAC but outside it is stale (or from the future); inside it, a value
    // at or below the last accepted one is a replay.
    if (mac_ok(key, pdu, next, tag)) {
        if (!in_window(next, now)) return -VF_CAN_E_FRESH;
        *fv = next;
        return VF_CAN_OK;
    }
    if (have_back && mac_ok(key, pdu, back, tag))  // a genuine frame we are past already
        return in_window(back, now) ? -VF_CAN_E_REPLAY : -VF_CAN_E_FRESH;
    return -VF_CAN_E_MAC;
}

void vf_can_secoc_init(vf_can_secoc* s, const vfkKey* key, canid_t pdu_id, int64_t real_us) {
    memset(s, 0, sizeof *s);
    s->key = key != NULL && key->loaded ? key : NULL;
    s->pdu_id = pdu_id;
    s->rx_fv = real_us > 0 ? (uint64_t)real_us - 1 : 0;  // nothing sent before we started is accepted
}

int vf_can_secoc_tx(vf_can_secoc* s, const struct can_frame* pdu, int64_t real_us, struct can_frame* auth) {
    if (s == NULL || s->key == NULL) return -VF_CAN_E_ARG;
    uint64_t fv = s->tx_fv + 1;
    if (real_us > 0 && (uint64_t)real_us > fv) fv = (uint64_t)real_us;
    int rc = vf_can_auth_encode(s->key, pdu, fv, auth);
    if (rc < 0) return rc;
    s->tx_fv = fv;
    s->n.tx_auth++;
    return VF_CAN_OK;
}

static int same_pdu(const struct can_frame* a, const struct can_frame* b) {
    return a->can_id == b->can_id && a->can_dlc == b->can_dlc && memcmp(a->data, b->data, a->can_dlc) == 0;
}

// Forget the held PDUs [0, n) (the caller counts them), moving the rest to the front.
static void drop_pending(vf_can_secoc* s, int n) {
    for (int i = n; i < s->npending; i++) {  // bound: VF_CAN_SECOC_PENDING
        s->pending[i - n] = s->pending[i];
        s->pending_us[i - n] = s->pending_us[i];
    }
    s->npending -= n;
}

int vf_can_secoc_rx(vf_can_secoc* s, const struct can_frame* f, int64_t now_us, int64_t real_us,
                    struct can_frame* out) {
    if (s == NULL || f == NULL || out == NULL) return -VF_CAN_E_ARG;
    if (f->can_id == s->pdu_id) {
        if (s->key == NULL) {
            *out = *f;
            return 1;
        }
        if (s->npending == VF_CAN_SECOC_PENDING) {  // the oldest one's authenticator never came
            s->n.rej_unauth++;
            drop_pending(s, 1);
        }
        s->pending[s->npending] = *f;
        s->pending_us[s->npending] = now_us;
        s->npending++;
        return 0;
    }
    if (s->key == NULL || f->can_id != s->pdu_id + VF_CAN_AUTH_ID_OFFSET) return -VF_CAN_E_ID;
    if (s->npending == 0) {
        s->n.rej_unauth++;  // an authenticator for nothing (its PDU lost, or a forgery)
        return -VF_CAN_E_UNAUTH;
    }
    if (f->can_dlc != VF_CAN_DLC_AUTH) {
        s->n.rej_mac++;  // an authenticator of the wrong length verifies for nothing
        return -VF_CAN_E_MAC;
    }
    // Oldest first: a sender's PDUs and authenticators keep their order, so those held before the
    // one that verifies will get none.
    for (int i = 0; i < s->npending; i++) {  // bound: VF_CAN_SECOC_PENDING
        uint64_t fv = 0;
        int rc = vf_can_auth_check(s->key, &s->pending[i], f, s->rx_fv, real_us, &fv);
        if (rc == -VF_CAN_E_MAC || rc == -VF_CAN_E_ARG) continue;  // not this one's authenticator
        if (rc == VF_CAN_OK) {
            *out = s->pending[i];
            s->rx_fv = fv;
            s->n.auth_ok++;
            s->n.rej_unauth += i;  // older ones: their authenticators did not come first
            drop_pending(s, i + 1);
            return 1;
        }
        // A replayed or stale pair: drop the newest held copy of its PDU (the replayed one; a
        // genuine PDU with the same bytes held before it keeps waiting for its own authenticator).
        int j = s->npending - 1;
        while (j > i && !same_pdu(&s->pending[j], &s->pending[i])) j--;  // bound: PENDING
        for (int k = j + 1; k < s->npending; k++) {                      // bound: VF_CAN_SECOC_PENDING
            s->pending[k - 1] = s->pending[k];
            s->pending_us[k - 1] = s->pending_us[k];
        }
        s->npending--;
        if (rc == -VF_CAN_E_REPLAY) {
            s->n.rej_replay++;
            return rc;
        }
        if (rc == -VF_CAN_E_FRESH) {
            s->n.rej_fresh++;
            return rc;
        }
        s->n.rej_unauth++;  // -VF_CAN_E_ID/_LEN: checked above, cannot happen
        return -VF_CAN_E_UNAUTH;
    }
    s->n.rej_mac++;  // forged, another key, another frame's: the held PDUs wait for their own
    return -VF_CAN_E_MAC;
}

int vf_can_secoc_poll(vf_can_secoc* s, int64_t now_us) {
    if (s == NULL) return 0;
    int n = 0;
    while (n < s->npending && now_us - s->pending_us[n] >= VF_CAN_AUTH_WAIT_MS * US_PER_MS) n++;  // bound: PENDING
    s->n.rej_unauth += n;
    drop_pending(s, n);
    return n;
}
