// can_exec: the executor's side of the verifsa CAN protocol (see can_exec.h, docs/can.md).
#include "can_exec.h"

#include <stddef.h>
#include <string.h>

#define US_PER_MS  1000
#define MODE_STALE 3  // exec_status_t.STALE: the executor's mode before its first props

#if VF_CAN_HEARTBEAT_TIMEOUT_MS < 2 * VF_CAN_HEARTBEAT_PERIOD_MS
#error "the heartbeat timeout must cover at least two periods"
#endif

// Names of the arm_status_t E_* codes, the reason of a report decoded from CAN.
static const char* const error_names[VF_CAN_ERR_MAX + 1] = {
    "", "E_UNKNOWN_ACTION", "E_BAD_SEQ", "E_BUSY", "E_PRECONDITION", "E_MOTION",
};

// Copy src into dst[size], NUL-terminated, truncating (as vft_copyString, without needing
// transport.c: the unit tests link this file alone).
static void copy_reason(char* dst, size_t size, const char* src) {
    size_t n = 0;
    for (; n + 1 < size && src[n] != '\0'; n++) dst[n] = src[n];  // bound: size
    dst[n] = '\0';
}

void vf_can_exec_init(vf_can_exec* x, int64_t now_us) {
    memset(x, 0, sizeof *x);
    x->hb_next_us = now_us;
    x->mode = MODE_STALE;
    vf_can_secoc_init(&x->sec, NULL, VF_CAN_ID_ARM_STATUS, 0);
}

void vf_can_exec_key(vf_can_exec* x, const vfkKey* key, int64_t now_us, int64_t real_us) {
    x->fv_offset_us = real_us - now_us;
    vf_can_secoc_init(&x->sec, key, VF_CAN_ID_ARM_STATUS, real_us);
}

static int to_vft_error(int can_err) {
    switch (can_err) {
        case -VF_CAN_E_LEN: return -VFT_ESIZE;
        case -VF_CAN_E_RANGE: return -VFT_ERANGE;
        default: return -VFT_EDECODE;
    }
}

static void count_reject(vf_can_exec* x, int rc) {
    if (rc == -VF_CAN_E_LEN)
        x->n.rej_len++;
    else if (rc == -VF_CAN_E_RANGE)
        x->n.rej_range++;
    else
        x->n.rej_id++;
}

static int status_rx(vf_can_exec* x, const struct can_frame* f, int64_t real_us, vftStatus* st, int* err);

int vf_can_exec_rx(vf_can_exec* x, const struct can_frame* f, int64_t now_us, int64_t real_us, vftStatus* st,
                   int* err) {
    x->n.rx_frames++;
    if (f->can_id == VF_CAN_ID_ARM_HEARTBEAT) {
        vf_can_heartbeat hb;
        int rc = vf_can_decode_arm_heartbeat(f, &hb);
        if (rc < 0) {
            count_reject(x, rc);
            return 0;
        }
        if (x->arm_heard && hb.counter == x->arm_counter) {
            x->n.hb_repeat++;  // a stuck or duplicated frame is no sign of life
            return 0;
        }
        if (x->arm_heard) x->n.hb_lost += (uint8_t)(hb.counter - x->arm_counter - 1u);
        x->arm_heard = 1;
        x->arm_alive = 1;
        x->arm_counter = hb.counter;
        x->arm_state = hb.state;
        x->arm_last_us = now_us;
        x->n.rx_heartbeat++;
        return 0;
    }
    if (x->sec.key != NULL && f->can_id == VF_CAN_ID_ARM_STATUS_AUTH) {
        struct can_frame pdu;
        int rc = vf_can_secoc_rx(&x->sec, f, now_us, now_us + x->fv_offset_us, &pdu);
        if (rc <= 0) {
            x->n.rx_secoc++;
            return 0;  // counted under its reason (sec.n); never reported
        }
        return status_rx(x, &pdu, real_us, st, err);
    }
    if ((f->can_id & ~CAN_EFF_FLAG & ~CAN_RTR_FLAG & ~CAN_ERR_FLAG) != VF_CAN_ID_ARM_STATUS) {
        x->n.rej_id++;  // the kernel filter keeps these out; counted if one gets through anyway
        return 0;
    }
    if (x->sec.key != NULL && f->can_id == VF_CAN_ID_ARM_STATUS && f->can_dlc == VF_CAN_DLC_ARM_STATUS) {
        struct can_frame pdu;
        (void)vf_can_secoc_rx(&x->sec, f, now_us, now_us + x->fv_offset_us, &pdu);  // waits for its auth
        x->n.rx_secoc++;
        return 0;
    }
    return status_rx(x, f, real_us, st, err);
}

// An ARM_STATUS frame (authenticated, when a key is set): decode and report it.
static int status_rx(vf_can_exec* x, const struct can_frame* f, int64_t real_us, vftStatus* st, int* err) {
    memset(st, 0, sizeof *st);
    vf_can_arm_status s;
    int rc = vf_can_decode_arm_status(f, &s);
    if (rc < 0) {
        count_reject(x, rc);
        *err = to_vft_error(rc);
        return 1;  // a malformed status: the executor counts it (rej_arm)
    }
    x->n.rx_status++;
    st->utime = real_us;  // the arm's clock is not on the bus: stamped at reception
    st->seq = s.seq;
    st->state = (int8_t)s.state;
    st->error = s.error;
    copy_reason(st->reason, VFT_REASON_MAX, error_names[s.error]);
    if (x->cmd_open && (int64_t)s.seq == x->cmd_seq) {
        x->cmd_answered = 1;
        if (s.state == VF_CAN_ARM_DONE || s.state == VF_CAN_ARM_FAILED) x->cmd_open = 0;
    }
    *err = 0;
    return 1;
}

int vf_can_exec_cmd(vf_can_exec* x, const vftCmd* cmd, int64_t now_us, struct can_frame* f, struct can_frame* auth) {
    if (x == NULL || cmd == NULL || f == NULL || (x->sec.key != NULL && auth == NULL)) return -VF_CAN_E_ARG;
    if (cmd->seq < VF_CAN_SEQ_MIN || cmd->seq > (int64_t)VF_CAN_SEQ_MAX || cmd->action < VF_CAN_ACTION_MIN ||
        cmd->action > VF_CAN_ACTION_MAX || cmd->timeout_ms < VF_CAN_TIMEOUT_MIN_MS ||
        cmd->timeout_ms > VF_CAN_TIMEOUT_MAX_MS)
        return -VF_CAN_E_RANGE;
    if (!x->arm_alive) {
        x->n.refused++;
        return -VF_CAN_E_SILENT;
    }
    vf_can_arm_cmd m = {(uint32_t)cmd->seq, (uint8_t)cmd->action, (uint16_t)cmd->timeout_ms};
    int rc = vf_can_encode_arm_cmd(&m, f);
    if (rc < 0) return rc;
    int nf = 1;
    if (x->sec.key != NULL) {
        rc = vf_can_secoc_tx(&x->sec, f, now_us + x->fv_offset_us, auth);
        if (rc < 0) return rc;
        nf = 2;
    }
    x->cmd_frame = *f;
    x->cmd_open = 1;
    x->cmd_answered = 0;
    x->cmd_seq = cmd->seq;
    x->cmd_sent_us = now_us;
    x->cmd_repeats = 0;
    x->n.tx_cmd++;
    return nf;
}

int vf_can_exec_poll(vf_can_exec* x, int64_t now_us, int mode, struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx) {
    *ntx = 0;
    (void)vf_can_secoc_poll(&x->sec, now_us);  // a status whose authenticator never came: dropped
    if (mode >= 0 && mode <= VF_CAN_MODE_MAX) x->mode = (int8_t)mode;
    if (now_us >= x->hb_next_us) {
        vf_can_heartbeat hb = {x->tx_counter, (uint8_t)x->mode};
        if (vf_can_encode_exec_heartbeat(&hb, &tx[*ntx]) == 0) {
            (*ntx)++;
            x->tx_counter++;  // wraps 255 -> 0 (uint8_t)
            x->n.tx_heartbeat++;
        }
        x->hb_next_us += VF_CAN_HEARTBEAT_PERIOD_MS * US_PER_MS;
        if (x->hb_next_us <= now_us) x->hb_next_us = now_us + VF_CAN_HEARTBEAT_PERIOD_MS * US_PER_MS;
    }
    if (x->arm_alive && now_us - x->arm_last_us > VF_CAN_HEARTBEAT_TIMEOUT_MS * US_PER_MS) {
        x->arm_alive = 0;
        x->n.silences++;
        x->cmd_open = 0;  // the executor faults on the report: nothing is repeated any more
        return 1;
    }
    if (x->cmd_open && !x->cmd_answered && x->arm_alive && x->cmd_repeats < VF_CAN_CMD_RETRIES &&
        now_us - x->cmd_sent_us >= VF_CAN_CMD_RETRY_MS * US_PER_MS) {
        tx[(*ntx)++] = x->cmd_frame;  // same seq: the firmware will not run it twice
        if (x->sec.key != NULL) {     // a new authenticator: the old one would be a replay
            if (vf_can_secoc_tx(&x->sec, &x->cmd_frame, now_us + x->fv_offset_us, &tx[*ntx]) == 0)
                (*ntx)++;
            else
                (*ntx)--;
        }
        x->cmd_repeats++;
        x->cmd_sent_us = now_us;
        x->n.tx_repeat++;
    }
    return 0;
}
