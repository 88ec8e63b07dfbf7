// fuzz_can_codec.c: libFuzzer harness of the CAN frame codecs (can/can_proto.c) against the
// DBC's rules written out here (can/verifsa.dbc, docs/can.md):
//   - decode: a frame decodes iff it has the message's exact ID (no EFF/RTR/ERR flag), exact DLC,
//     every signal in range and reserved bytes 0, with the error code of the first rule broken;
//     a decoded frame encodes back to the same ID, DLC and data bytes (round trip), and the
//     output struct is untouched on failure;
//   - encode: a struct encodes iff its fields are in range; the frame decodes back to the same
//     struct, unused data bytes are 0, and the frame is untouched on failure.
//   - authenticator (can_secoc.h), for every frame that decodes (all are authenticated): the
//     authenticator of the frame under a freshness value taken from the record checks (round
//     trip: the same full FV back) against the previous value; against itself it is a replay;
//     any flipped bit of the frame, the freshness or the MAC is a wrong MAC; outside the window
//     (the receiver's clock 3 s off) it is stale; an authenticator under another key is wrong.
// Input: a sequence of 14-byte records: which message (1), a frame (ID 4, DLC 1, data 8) that is
// also read as the struct to encode.
#include <linux/can.h>

#include "can_proto.h"
#include "can_secoc.h"
#include "fuzz_input.h"

#define REAL0 1700000000000000ull  // a wall clock [us]

enum { ARM_CMD, ARM_STATUS, EXEC_HB, ARM_HB, ARM_CANCEL, NMSG };

static const canid_t IDS[NMSG] = {VF_CAN_ID_ARM_CMD, VF_CAN_ID_ARM_STATUS, VF_CAN_ID_EXEC_HEARTBEAT,
                                  VF_CAN_ID_ARM_HEARTBEAT, VF_CAN_ID_ARM_CANCEL};
static const uint8_t DLCS[NMSG] = {VF_CAN_DLC_ARM_CMD, VF_CAN_DLC_ARM_STATUS, VF_CAN_DLC_EXEC_HEARTBEAT,
                                   VF_CAN_DLC_ARM_HEARTBEAT, VF_CAN_DLC_ARM_CANCEL};

static uint32_t le32(const uint8_t* p) {
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static uint16_t le16(const uint8_t* p) { return (uint16_t)(p[0] | p[1] << 8); }

// The DBC's verdict on frame f read as message k: 0 or the negated VF_CAN_E_* code.
static int dbc_verdict(int k, const struct can_frame* f) {
    if (f->can_id != IDS[k]) return -VF_CAN_E_ID;
    if (f->can_dlc != DLCS[k]) return -VF_CAN_E_LEN;
    const uint8_t* d = f->data;
    switch (k) {
        case ARM_CMD:  // seq >= 1, action >= 1, timeout >= 1 ms, session tag byte 7 >= 1
            return le32(d) >= 1 && d[4] >= 1 && le16(d + 5) >= 1 && d[7] >= 1 ? 0 : -VF_CAN_E_RANGE;
        case ARM_STATUS:  // state 0..3, error 0..5, session tag byte 6 any, reserved byte 7 = 0
            return d[4] <= VF_CAN_ARM_STATE_MAX && d[5] <= VF_CAN_ERR_MAX && d[7] == 0 ? 0 : -VF_CAN_E_RANGE;
        case ARM_CANCEL:  // seq >= 1, session tag byte 4 >= 1, reserved bytes 5..7 = 0
            return le32(d) >= 1 && d[4] >= 1 && d[5] == 0 && d[6] == 0 && d[7] == 0 ? 0 : -VF_CAN_E_RANGE;
        case EXEC_HB: return d[1] <= VF_CAN_MODE_MAX ? 0 : -VF_CAN_E_RANGE;
        default: return d[1] <= VF_CAN_ARM_STATE_MAX ? 0 : -VF_CAN_E_RANGE;
    }
}

typedef union {
    vf_can_arm_cmd cmd;
    vf_can_arm_status st;
    vf_can_arm_cancel cl;
    vf_can_heartbeat hb;
} anyMsg;

static int decode(int k, const struct can_frame* f, anyMsg* m) {
    switch (k) {
        case ARM_CMD: return vf_can_decode_arm_cmd(f, &m->cmd);
        case ARM_STATUS: return vf_can_decode_arm_status(f, &m->st);
        case ARM_CANCEL: return vf_can_decode_arm_cancel(f, &m->cl);
        case EXEC_HB: return vf_can_decode_exec_heartbeat(f, &m->hb);
        default: return vf_can_decode_arm_heartbeat(f, &m->hb);
    }
}

static int encode(int k, const anyMsg* m, struct can_frame* f) {
    switch (k) {
        case ARM_CMD: return vf_can_encode_arm_cmd(&m->cmd, f);
        case ARM_STATUS: return vf_can_encode_arm_status(&m->st, f);
        case ARM_CANCEL: return vf_can_encode_arm_cancel(&m->cl, f);
        case EXEC_HB: return vf_can_encode_exec_heartbeat(&m->hb, f);
        default: return vf_can_encode_arm_heartbeat(&m->hb, f);
    }
}

static int in_range(int k, const anyMsg* m) {
    switch (k) {
        case ARM_CMD: return m->cmd.seq >= 1 && m->cmd.action >= 1 && m->cmd.timeout_ms >= 1 && m->cmd.session >= 1;
        case ARM_STATUS: return m->st.state <= VF_CAN_ARM_STATE_MAX && m->st.error <= VF_CAN_ERR_MAX;
        case ARM_CANCEL: return m->cl.seq >= 1 && m->cl.session >= 1;
        case EXEC_HB: return m->hb.state <= VF_CAN_MODE_MAX;
        default: return m->hb.state <= VF_CAN_ARM_STATE_MAX;
    }
}

static int same_msg(int k, const anyMsg* a, const anyMsg* b) {
    switch (k) {
        case ARM_CMD:
            return a->cmd.seq == b->cmd.seq && a->cmd.action == b->cmd.action &&
                a->cmd.timeout_ms == b->cmd.timeout_ms && a->cmd.session == b->cmd.session;
        case ARM_STATUS:
            return a->st.seq == b->st.seq && a->st.state == b->st.state && a->st.error == b->st.error &&
                a->st.session == b->st.session;
        case ARM_CANCEL: return a->cl.seq == b->cl.seq && a->cl.session == b->cl.session;
        case EXEC_HB: return a->hb.counter == b->hb.counter && a->hb.state == b->hb.state;  // no session on the bus
        default: return a->hb.counter == b->hb.counter && a->hb.state == b->hb.state && a->hb.session == b->hb.session;
    }
}

static void check_decode(int k, const struct can_frame* f) {
    anyMsg m, untouched;
    memset(&m, 0xA5, sizeof m);
    untouched = m;
    int rc = decode(k, f, &m);
    FZ_CHECK(rc == dbc_verdict(k, f));
    if (rc < 0) {
        FZ_CHECK(memcmp(&m, &untouched, sizeof m) == 0);
        return;
    }
    struct can_frame g;
    FZ_CHECK(encode(k, &m, &g) == 0);  // round trip: the same frame
    FZ_CHECK(g.can_id == f->can_id && g.can_dlc == f->can_dlc && memcmp(g.data, f->data, f->can_dlc) == 0);
    for (int i = g.can_dlc; i < CAN_MAX_DLEN; i++) FZ_CHECK(g.data[i] == 0);
}

static void check_encode(int k, const uint8_t* raw) {
    anyMsg m;
    memset(&m, 0, sizeof m);
    switch (k) {
        case ARM_CMD:
            m.cmd.seq = le32(raw);
            m.cmd.action = raw[4];
            m.cmd.timeout_ms = le16(raw + 5);
            m.cmd.session = raw[7];
            break;
        case ARM_STATUS:
            m.st.seq = le32(raw);
            m.st.state = raw[4];
            m.st.error = raw[5];
            m.st.session = raw[6];
            break;
        case ARM_CANCEL:
            m.cl.seq = le32(raw);
            m.cl.session = raw[4];
            break;
        default:
            m.hb.counter = raw[0];
            m.hb.state = raw[1];
            m.hb.session = raw[2];
            break;
    }
    struct can_frame f, untouched;
    memset(&f, 0x5A, sizeof f);
    untouched = f;
    int rc = encode(k, &m, &f);
    if (!in_range(k, &m)) {
        FZ_CHECK(rc == -VF_CAN_E_RANGE && memcmp(&f, &untouched, sizeof f) == 0);
        return;
    }
    FZ_CHECK(rc == 0 && f.can_id == IDS[k] && f.can_dlc == DLCS[k]);
    for (int i = f.can_dlc; i < CAN_MAX_DLEN; i++) FZ_CHECK(f.data[i] == 0);
    FZ_CHECK(dbc_verdict(k, &f) == 0);
    anyMsg back;
    FZ_CHECK(decode(k, &f, &back) == 0 && same_msg(k, &m, &back));
}

static void check_auth(const struct can_frame* pdu, const uint8_t* raw) {
    static vfkKey key, other;
    if (!key.loaded) {
        FZ_CHECK(vfk_init() == 0);
        for (int i = 0; i < VFK_KEY_BYTES; i++) key.k[i] = (uint8_t)(3 * i + 1), other.k[i] = (uint8_t)(3 * i + 2);
        key.loaded = other.loaded = 1;
    }
    uint64_t fv = REAL0 + le32(raw) + ((uint64_t)raw[5] << 32), got = 0;
    struct can_frame a, b;
    FZ_CHECK(vf_can_auth_encode(&key, pdu, fv, &a) == 0);
    FZ_CHECK(a.can_id == pdu->can_id + VF_CAN_AUTH_ID_OFFSET && a.can_dlc == VF_CAN_DLC_AUTH);
    FZ_CHECK(le32(a.data) == (uint32_t)fv);
    uint64_t last = fv - 1 - raw[6];
    FZ_CHECK(vf_can_auth_check(&key, pdu, &a, last, (int64_t)fv, &got) == 0 && got == fv);
    FZ_CHECK(vf_can_auth_check(&key, pdu, &a, fv, (int64_t)fv, &got) == -VF_CAN_E_REPLAY);
    FZ_CHECK(vf_can_auth_check(&key, pdu, &a, last, (int64_t)(fv + 3000000), &got) == -VF_CAN_E_FRESH);
    FZ_CHECK(vf_can_auth_check(&other, pdu, &a, last, (int64_t)fv, &got) == -VF_CAN_E_MAC);
    int bit = raw[7] % (8 * pdu->can_dlc);  // one bit of the PDU
    struct can_frame q = *pdu;
    q.data[bit / 8] ^= (uint8_t)(1u << (bit % 8));
    FZ_CHECK(vf_can_auth_check(&key, &q, &a, last, (int64_t)fv, &got) == -VF_CAN_E_MAC);
    q = *pdu;  // the DLC is in the MAC too
    q.can_dlc = (uint8_t)(pdu->can_dlc % CAN_MAX_DLEN + 1);
    FZ_CHECK(vf_can_auth_check(&key, &q, &a, last, (int64_t)fv, &got) == -VF_CAN_E_MAC);
    bit = raw[7] % 64;
    b = a;  // one bit of the authenticator: freshness or MAC
    b.data[bit / 8] ^= (uint8_t)(1u << (bit % 8));
    int rc = vf_can_auth_check(&key, pdu, &b, last, (int64_t)fv, &got);
    FZ_CHECK(rc == -VF_CAN_E_MAC);  // a changed FV: the MAC was over another one
    b = a;
    b.can_dlc = 7;
    FZ_CHECK(vf_can_auth_check(&key, pdu, &b, last, (int64_t)fv, &got) == -VF_CAN_E_LEN);
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    fzIn in = {data, size};
    while (fz_left(&in)) {
        uint8_t sel = fz_u8(&in);
        int k = sel % NMSG;
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = fz_u32(&in);
        if (sel & 0x10) f.can_id = (f.can_id & ~CAN_SFF_MASK) | IDS[k];  // near misses: the ID plus flags
        if (sel & 0x20) f.can_id = IDS[k];
        f.can_dlc = fz_u8(&in) % (CAN_MAX_DLEN + 1);
        if (sel & 0x40) f.can_dlc = DLCS[k];
        uint8_t raw[CAN_MAX_DLEN] = {0};
        fz_bytes(&in, raw, sizeof raw);
        memcpy(f.data, raw, sizeof raw);  // bytes beyond the DLC too: a decoder must not read them
        for (int j = 0; j < NMSG; j++) check_decode(j, &f);
        check_encode(k, raw);
        anyMsg m;
        if (decode(k, &f, &m) == 0) check_auth(&f, raw);
        FZ_CHECK(vf_can_strerror((int)f.can_id) != NULL);  // any code has a text
    }
    return 0;
}
