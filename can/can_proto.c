// verifsa CAN protocol v2: encoders and decoders (see can_proto.h, can/verifsa.dbc).
// All signals are little-endian ("@1+" in the DBC), byte-aligned, unsigned.
#include "can_proto.h"

#include <stddef.h>
#include <string.h>

#if (VF_CAN_ID_ARM_CANCEL | VF_CAN_ID_ARM_CMD | VF_CAN_ID_ARM_STATUS | VF_CAN_ID_EXEC_HEARTBEAT |                      \
     VF_CAN_ID_ARM_HEARTBEAT) &                                                                                        \
    ~CAN_SFF_MASK
#error "verifsa frame IDs must be 11-bit standard IDs"
#endif

static void put_u16(uint8_t* p, uint16_t v) {
    p[0] = (uint8_t)(v & 0xffu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t* p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)((v >> (8 * i)) & 0xffu);  // 4 bytes
}

static uint16_t get_u16(const uint8_t* p) { return (uint16_t)(p[0] | (uint16_t)(p[1] << 8)); }

static uint32_t get_u32(const uint8_t* p) {
    uint32_t v = 0;
    for (int i = 3; i >= 0; i--) v = (v << 8) | p[i];  // 4 bytes
    return v;
}

static void frame_init(struct can_frame* f, canid_t id, uint8_t dlc) {
    memset(f, 0, sizeof *f);
    f->can_id = id;
    f->can_dlc = dlc;
}

// Checks shared by every decoder: exact ID without flags, exact DLC.
static int check_frame(const struct can_frame* f, canid_t id, uint8_t dlc) {
    if (f->can_id != id) return -VF_CAN_E_ID;  // exact: also rejects the EFF, RTR and ERR flags
    if (f->can_dlc != dlc) return -VF_CAN_E_LEN;
    return VF_CAN_OK;
}

int vf_can_encode_arm_cmd(const vf_can_arm_cmd* m, struct can_frame* f) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    if (m->seq < VF_CAN_SEQ_MIN || m->action < VF_CAN_ACTION_MIN || m->timeout_ms < VF_CAN_TIMEOUT_MIN_MS ||
        m->session < VF_CAN_SESSION_MIN)
        return -VF_CAN_E_RANGE;
    frame_init(f, VF_CAN_ID_ARM_CMD, VF_CAN_DLC_ARM_CMD);
    put_u32(&f->data[0], m->seq);
    f->data[4] = m->action;
    put_u16(&f->data[5], m->timeout_ms);
    f->data[7] = m->session;
    return VF_CAN_OK;
}

int vf_can_decode_arm_cmd(const struct can_frame* f, vf_can_arm_cmd* m) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    int rc = check_frame(f, VF_CAN_ID_ARM_CMD, VF_CAN_DLC_ARM_CMD);
    if (rc < 0) return rc;
    vf_can_arm_cmd v = {get_u32(&f->data[0]), f->data[4], get_u16(&f->data[5]), f->data[7]};
    if (v.seq < VF_CAN_SEQ_MIN || v.action < VF_CAN_ACTION_MIN || v.timeout_ms < VF_CAN_TIMEOUT_MIN_MS ||
        v.session < VF_CAN_SESSION_MIN)
        return -VF_CAN_E_RANGE;
    *m = v;
    return VF_CAN_OK;
}

int vf_can_encode_arm_cancel(const vf_can_arm_cancel* m, struct can_frame* f) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    if (m->seq < VF_CAN_SEQ_MIN || m->session < VF_CAN_SESSION_MIN) return -VF_CAN_E_RANGE;
    frame_init(f, VF_CAN_ID_ARM_CANCEL, VF_CAN_DLC_ARM_CANCEL);
    put_u32(&f->data[0], m->seq);
    f->data[4] = m->session;  // 5..7 reserved: 0 (frame_init)
    return VF_CAN_OK;
}

int vf_can_decode_arm_cancel(const struct can_frame* f, vf_can_arm_cancel* m) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    int rc = check_frame(f, VF_CAN_ID_ARM_CANCEL, VF_CAN_DLC_ARM_CANCEL);
    if (rc < 0) return rc;
    vf_can_arm_cancel v = {get_u32(&f->data[0]), f->data[4]};
    if (v.seq < VF_CAN_SEQ_MIN || v.session < VF_CAN_SESSION_MIN || f->data[5] != 0 || f->data[6] != 0 ||
        f->data[7] != 0)
        return -VF_CAN_E_RANGE;
    *m = v;
    return VF_CAN_OK;
}

int vf_can_encode_arm_status(const vf_can_arm_status* m, struct can_frame* f) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    if (m->state > VF_CAN_ARM_STATE_MAX || m->error > VF_CAN_ERR_MAX) return -VF_CAN_E_RANGE;
    frame_init(f, VF_CAN_ID_ARM_STATUS, VF_CAN_DLC_ARM_STATUS);
    put_u32(&f->data[0], m->seq);
    f->data[4] = m->state;
    f->data[5] = m->error;
    f->data[6] = m->session;
    f->data[7] = 0;  // reserved
    return VF_CAN_OK;
}

int vf_can_decode_arm_status(const struct can_frame* f, vf_can_arm_status* m) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    int rc = check_frame(f, VF_CAN_ID_ARM_STATUS, VF_CAN_DLC_ARM_STATUS);
    if (rc < 0) return rc;
    vf_can_arm_status v = {get_u32(&f->data[0]), f->data[4], f->data[5], f->data[6]};
    if (v.state > VF_CAN_ARM_STATE_MAX || v.error > VF_CAN_ERR_MAX || f->data[7] != 0) return -VF_CAN_E_RANGE;
    *m = v;
    return VF_CAN_OK;
}

// Heartbeats: counter, state, and (dlc 3, ARM_HEARTBEAT) the session tag.
static int encode_heartbeat(const vf_can_heartbeat* m, struct can_frame* f, canid_t id, uint8_t dlc,
                            uint8_t state_max) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    if (m->state > state_max) return -VF_CAN_E_RANGE;
    frame_init(f, id, dlc);
    f->data[0] = m->counter;
    f->data[1] = m->state;
    if (dlc > 2) f->data[2] = m->session;
    return VF_CAN_OK;
}

static int decode_heartbeat(const struct can_frame* f, vf_can_heartbeat* m, canid_t id, uint8_t dlc,
                            uint8_t state_max) {
    if (m == NULL || f == NULL) return -VF_CAN_E_ARG;
    int rc = check_frame(f, id, dlc);
    if (rc < 0) return rc;
    if (f->data[1] > state_max) return -VF_CAN_E_RANGE;
    m->counter = f->data[0];
    m->state = f->data[1];
    m->session = dlc > 2 ? f->data[2] : VF_CAN_SESSION_NONE;
    return VF_CAN_OK;
}

int vf_can_encode_exec_heartbeat(const vf_can_heartbeat* m, struct can_frame* f) {
    return encode_heartbeat(m, f, VF_CAN_ID_EXEC_HEARTBEAT, VF_CAN_DLC_EXEC_HEARTBEAT, VF_CAN_MODE_MAX);
}

int vf_can_decode_exec_heartbeat(const struct can_frame* f, vf_can_heartbeat* m) {
    return decode_heartbeat(f, m, VF_CAN_ID_EXEC_HEARTBEAT, VF_CAN_DLC_EXEC_HEARTBEAT, VF_CAN_MODE_MAX);
}

int vf_can_encode_arm_heartbeat(const vf_can_heartbeat* m, struct can_frame* f) {
    return encode_heartbeat(m, f, VF_CAN_ID_ARM_HEARTBEAT, VF_CAN_DLC_ARM_HEARTBEAT, VF_CAN_ARM_STATE_MAX);
}

int vf_can_decode_arm_heartbeat(const struct can_frame* f, vf_can_heartbeat* m) {
    return decode_heartbeat(f, m, VF_CAN_ID_ARM_HEARTBEAT, VF_CAN_DLC_ARM_HEARTBEAT, VF_CAN_ARM_STATE_MAX);
}

const char* vf_can_strerror(int code) {
    static const char* const text[VF_CAN_E_MAX + 1] = {
        "ok",
        "bad argument",
        "wrong frame ID or flags",
        "wrong frame length",
        "signal out of range",
        "system call failed",
        "would block",
        "no such CAN interface",
        "peer silent (heartbeat lost)",
        "not valid in this state",
        "not authenticated (no authenticator frame)",
        "wrong MAC",
        "replayed (freshness value already accepted)",
        "freshness value outside the acceptance window",
    };
    if (code < -VF_CAN_E_MAX || code > VF_CAN_E_MAX) return "unknown error";  // before negating: INT_MIN
    if (code < 0) code = -code;
    return text[code];
}
