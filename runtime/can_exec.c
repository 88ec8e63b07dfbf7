// can_exec: the executor's side of the verifsa CAN protocol (see can_exec.h, docs/can.md).
#include "can_exec.h"

#include <stddef.h>
#include <string.h>

#define US_PER_MS  1000
#define MODE_STALE 3  // exec_status_t.STALE: the executor's mode before its first props
#define MODE_FAULT 4  // exec_status_t.FAULT: no further actions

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
    vf_can_secoc_init(&x->sec_hb, NULL, VF_CAN_ID_ARM_HEARTBEAT, 0);
}

void vf_can_exec_key(vf_can_exec* x, const vfkKey* key, int64_t now_us, int64_t real_us) {
    x->fv_offset_us = real_us - now_us;
    vf_can_secoc_init(&x->sec, key, VF_CAN_ID_ARM_STATUS, real_us);
    vf_can_secoc_init(&x->sec_hb, key, VF_CAN_ID_ARM_HEARTBEAT, real_us);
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

// A valid ARM_HEARTBEAT frame (authenticated, when a key is set): a sign of life if its counter
// is new. Before our first command a new one is also reported as the arm's status (seq 0, IDLE
// or BUSY, session 0: no command of ours): the only report an arm sends unasked, which
// --wait-arm waits for (can_exec.h). Returns 1 when *st holds that report.
static int heartbeat_rx(vf_can_exec* x, const vf_can_heartbeat* hb, int64_t now_us, int64_t real_us, vftStatus* st,
                        int* err) {
    if (x->arm_heard && hb->counter == x->arm_counter) {
        x->n.hb_repeat++;  // a stuck or duplicated frame is no sign of life
        return 0;
    }
    if (x->arm_heard) x->n.hb_lost += (uint8_t)(hb->counter - x->arm_counter - 1u);
    x->arm_heard = 1;
    x->arm_alive = 1;
    x->arm_counter = hb->counter;
    x->arm_state = hb->state;
    x->arm_session = hb->session;
    x->arm_last_us = now_us;
    x->n.rx_heartbeat++;
    if (x->cmd_seq != 0) return 0;  // from our first command on, ARM_STATUS reports on it
    memset(st, 0, sizeof *st);
    st->utime = real_us;  // the state now: stamped at reception, as a status
    st->state = hb->state == VF_CAN_ARM_BUSY ? (int8_t)VFT_BUSY : (int8_t)VFT_IDLE;  // DONE, FAILED: not moving
    *err = 0;
    x->n.rx_hb_status++;
    return 1;
}

int vf_can_exec_rx(vf_can_exec* x, const struct can_frame* f, int64_t now_us, int64_t real_us, vftStatus* st,
                   int* err) {
    x->n.rx_frames++;
    int keyed = x->sec.key != NULL;
    if (keyed &&
        (f->can_id == VF_CAN_ID_ARM_HEARTBEAT_AUTH ||
         (f->can_id == VF_CAN_ID_ARM_HEARTBEAT && f->can_dlc == VF_CAN_DLC_ARM_HEARTBEAT))) {
        struct can_frame pdu;
        vf_can_heartbeat hb;
        int rc = vf_can_secoc_rx(&x->sec_hb, f, now_us, now_us + x->fv_offset_us, &pdu);
        if (rc <= 0 || vf_can_decode_arm_heartbeat(&pdu, &hb) < 0) {
            x->n.rx_secoc++;  // held for its authenticator, or counted under its reason (sec_hb.n)
            return 0;
        }
        return heartbeat_rx(x, &hb, now_us, real_us, st, err);
    }
    if (f->can_id == VF_CAN_ID_ARM_HEARTBEAT) {  // unauthenticated (no key), or malformed
        vf_can_heartbeat hb;
        int rc = vf_can_decode_arm_heartbeat(f, &hb);
        if (rc < 0) {
            count_reject(x, rc);
            return 0;
        }
        return heartbeat_rx(x, &hb, now_us, real_us, st, err);  // without a key: a forger's choice too
    }
    if (keyed && f->can_id == VF_CAN_ID_ARM_STATUS_AUTH) {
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
    if (keyed && f->can_id == VF_CAN_ID_ARM_STATUS && f->can_dlc == VF_CAN_DLC_ARM_STATUS) {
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
    int ours = x->tag != VF_CAN_SESSION_NONE && s.session == x->tag;  // this session's (see can_exec.h)
    if (!ours) x->n.rx_other++;
    st->utime = real_us;  // the arm's clock is not on the bus: stamped at reception
    st->seq = s.seq;
    st->session = ours ? x->session : 0;
    st->state = (int8_t)s.state;
    st->error = s.error;
    copy_reason(st->reason, VFT_REASON_MAX, error_names[s.error]);
    int final = s.state == VF_CAN_ARM_DONE || s.state == VF_CAN_ARM_FAILED;
    if (ours && (int64_t)s.seq == x->cmd_seq) {
        x->cmd_answered = 1;
        if (final) {
            x->cmd_open = 0;
            x->cmd_final = 1;
        }
    }
    if (ours && x->cancel_open && (int64_t)s.seq == x->cancel_seq && s.state != VF_CAN_ARM_BUSY) x->cancel_open = 0;
    *err = 0;
    return 1;
}

int vf_can_exec_cmd(vf_can_exec* x, const vftCmd* cmd, int64_t now_us, struct can_frame* f, struct can_frame* auth) {
    if (x == NULL || cmd == NULL || f == NULL || (x->sec.key != NULL && auth == NULL)) return -VF_CAN_E_ARG;
    if (cmd->seq < VF_CAN_SEQ_MIN || cmd->seq > (int64_t)VF_CAN_SEQ_MAX || cmd->action < VF_CAN_ACTION_MIN ||
        cmd->action > VF_CAN_ACTION_MAX || cmd->timeout_ms < VF_CAN_TIMEOUT_MIN_MS ||
        cmd->timeout_ms > VF_CAN_TIMEOUT_MAX_MS)
        return -VF_CAN_E_RANGE;
    if (x->faulted) {
        x->n.refused++;
        return -VF_CAN_E_STATE;
    }
    if (!x->arm_alive) {
        x->n.refused++;
        return -VF_CAN_E_SILENT;
    }
    if (x->tag == VF_CAN_SESSION_NONE) {  // after the arm's, so never the predecessor's (can_exec.h)
        x->tag = (uint8_t)(x->arm_session % VF_CAN_SESSION_MAX + VF_CAN_SESSION_MIN);
        x->session = cmd->session;
    }
    vf_can_arm_cmd m = {(uint32_t)cmd->seq, (uint8_t)cmd->action, (uint16_t)cmd->timeout_ms, x->tag};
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
    x->cmd_final = 0;
    x->cmd_answered = 0;
    x->cmd_seq = cmd->seq;
    x->cmd_sent_us = now_us;
    x->cmd_repeats = 0;
    x->n.tx_cmd++;
    return nf;
}

// Append pdu and, with a key, its authenticator (a new FV from sender s) to tx. 1 when appended.
static int put_frame(vf_can_exec* x, vf_can_secoc* s, const struct can_frame* pdu, int64_t now_us,
                     struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx) {
    if (*ntx + (x->sec.key != NULL ? 2 : 1) > VF_CAN_EXEC_MAX_TX) return 0;
    if (x->sec.key != NULL && vf_can_secoc_tx(s, pdu, now_us + x->fv_offset_us, &tx[*ntx + 1]) < 0) return 0;
    tx[*ntx] = *pdu;
    *ntx += x->sec.key != NULL ? 2 : 1;
    return 1;
}

// Send the cancel (again) now into tx.
static void send_cancel(vf_can_exec* x, int64_t now_us, struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx) {
    if (put_frame(x, &x->sec, &x->cancel_frame, now_us, tx, ntx)) x->n.tx_cancel++;
    x->cancel_sent_us = now_us;
}

void vf_can_exec_cancel(vf_can_exec* x, int64_t now_us, struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx) {
    *ntx = 0;
    if (x->faulted) return;
    x->faulted = 1;
    x->cmd_open = 0;                              // never repeated again
    if (x->cmd_seq == 0 || x->cmd_final) return;  // nothing sent, or it ended: nothing to stop
    vf_can_arm_cancel m = {(uint32_t)x->cmd_seq, x->tag};
    if (vf_can_encode_arm_cancel(&m, &x->cancel_frame) < 0) return;  // cmd_seq and tag came from a sent command
    x->cancel_open = 1;
    x->cancel_seq = x->cmd_seq;
    x->cancel_repeats = 0;
    send_cancel(x, now_us, tx, ntx);
}

int vf_can_exec_poll(vf_can_exec* x, int64_t now_us, int mode, struct can_frame tx[VF_CAN_EXEC_MAX_TX], int* ntx) {
    *ntx = 0;
    (void)vf_can_secoc_poll(&x->sec, now_us);     // a status whose authenticator never came: dropped
    (void)vf_can_secoc_poll(&x->sec_hb, now_us);  // a heartbeat likewise
    if (mode >= 0 && mode <= VF_CAN_MODE_MAX) x->mode = (int8_t)mode;
    if (x->mode == MODE_FAULT && !x->faulted) vf_can_exec_cancel(x, now_us, tx, ntx);  // before any repeat
    if (now_us >= x->hb_next_us) {
        vf_can_heartbeat hb = {x->tx_counter, (uint8_t)x->mode, VF_CAN_SESSION_NONE};
        struct can_frame f;
        if (vf_can_encode_exec_heartbeat(&hb, &f) == 0 && put_frame(x, &x->sec_hb, &f, now_us, tx, ntx)) {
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
    if (x->cancel_open && x->cancel_repeats < VF_CAN_CMD_RETRIES &&
        now_us - x->cancel_sent_us >= VF_CAN_CMD_RETRY_MS * US_PER_MS) {
        x->cancel_repeats++;  // no report that it stopped yet: the arm may not have heard it
        send_cancel(x, now_us, tx, ntx);
    }
    if (x->cmd_open && !x->cmd_answered && x->arm_alive && x->cmd_repeats < VF_CAN_CMD_RETRIES &&
        now_us - x->cmd_sent_us >= VF_CAN_CMD_RETRY_MS * US_PER_MS) {
        (void)put_frame(x, &x->sec, &x->cmd_frame, now_us, tx, ntx);  // same seq: never run twice;
        x->cmd_repeats++;                                             // a new authenticator
        x->cmd_sent_us = now_us;
        x->n.tx_repeat++;
    }
    return 0;
}
