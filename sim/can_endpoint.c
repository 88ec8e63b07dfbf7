// SocketCAN transport of vf-sim (see can_endpoint.h). Frames: can/can_proto.h; socket:
// can/can_sock.h (shared with the executor's backend, so both ends read the DBC the same way).

#define _DEFAULT_SOURCE
#include "can_endpoint.h"

#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../can/can_proto.h"
#include "../can/can_secoc.h"
#include "../can/can_sock.h"
#include "../can/vf_key.h"

#define CAN_HANDLE_MAX_RX 64  // frames handled per vf_canHandle call
#define US_PER_MS         1000

struct vfCan_ {
    int fd;          // the socket
    char iface[32];  // its interface (for logs)
    vfFirmware* fw;  // where commands go
    int verbose;
    uint8_t tx_counter;  // our next heartbeat counter
    int64_t hb_next_us;  // when our next heartbeat is due [us, monotonic]
    int exec_heard;      // the executor's heartbeat was seen
    int exec_alive;
    uint8_t exec_counter;          // its last counter
    int64_t exec_last_us;          // when it last changed
    int have_cmd;                  // a command of the current session was handed to the firmware
    vf_can_arm_cmd last_cmd;       // the last one
    int have_status;               // a status for last_cmd was sent
    struct can_frame last_status;  // the last one
    uint8_t cur_tag;               // the session tag served now (VF_CAN_SESSION_NONE: none yet)
    int64_t cur_session;           // the firmware's session for it (vfFwCmd.session) [us]
    int answering;                 // 1 while vf_fwCommand answers a command of the current session
    uint8_t run_tag;               // the tag of the session whose command the firmware runs
    int64_t run_session;           // its firmware session
    uint8_t cancel_tag;            // the last cancel: (tag, seq); commands up to it never run
    uint32_t cancel_seq;
    vfkKey key;               // --key: loaded = frames authenticated (can_secoc.h)
    vf_can_secoc sec;         // ARM_CMD's freshness (receiver), ARM_STATUS's (sender)
    vf_can_secoc sec_cancel;  // ARM_CANCEL's freshness (receiver)
    vf_can_secoc sec_hb;      // EXEC_HEARTBEAT's freshness (receiver), ARM_HEARTBEAT's (sender)
    int64_t fv_offset_us;     // freshness clock = monotonic + this (wall clock at start)
    vfCanCounters n;
};

static void log_frame(const vfCan* c, const char* dir, const struct can_frame* f) {
    if (c->verbose < 2) {
        return;
    }
    fprintf(stderr, "vf-sim: can %s %03X#", dir, (unsigned)f->can_id);
    for (int i = 0; i < f->can_dlc && i < CAN_MAX_DLEN; i++) {
        fprintf(stderr, "%02X", f->data[i]);
    }
    fprintf(stderr, "\n");
}

static void send_frame(vfCan* c, const struct can_frame* f, int64_t* counter) {
    int rc = vf_can_sock_send(c->fd, f);
    if (rc == 0) {
        (*counter)++;
        log_frame(c, "tx", f);
    } else if (rc == -VF_CAN_E_AGAIN) {
        c->n.tx_dropped++;
    } else {
        c->n.tx_errors++;
        fprintf(stderr, "vf-sim: can %s: send failed: %s\n", c->iface, strerror(errno));
    }
}

// Send a frame and, with a key, its authenticator from sender s (a new freshness value each time,
// also when the same status is sent again for a repeated command).
static void send_pdu(vfCan* c, vf_can_secoc* s, const struct can_frame* f, int64_t* counter) {
    send_frame(c, f, counter);
    if (!c->key.loaded) {
        return;
    }
    int64_t now = vf_can_mono_us();
    struct can_frame auth;
    if (now < 0 || vf_can_secoc_tx(s, f, now + c->fv_offset_us, &auth) < 0) {
        c->n.tx_errors++;
        return;
    }
    send_frame(c, &auth, &c->n.tx_auth);
}

static void send_status(vfCan* c, const struct can_frame* f) { send_pdu(c, &c->sec, f, &c->n.tx_status); }

// The tag a firmware status goes out with: its command's session tag while that session is the one
// served now, else VF_CAN_SESSION_NONE (an older session's: its executor is gone; docs/can.md).
static uint8_t status_tag(vfCan* c, const vfFwStatus* st) {
    uint8_t tag = c->answering ? c->cur_tag : c->run_tag;
    int64_t session = c->answering ? c->cur_session : c->run_session;
    if (c->answering && st->state == VF_FW_BUSY) {  // this command runs now
        c->run_tag = c->cur_tag;
        c->run_session = c->cur_session;
    }
    return tag == c->cur_tag && session == c->cur_session && c->fw->session == c->cur_session ? tag
                                                                                              : VF_CAN_SESSION_NONE;
}

// Status sink of the firmware: encode and send ARM_STATUS.
static void onStatus(const vfFwStatus* st, void* arg) {
    vfCan* c = arg;
    vf_can_arm_status s = {(uint32_t)st->seq, (uint8_t)st->state, (uint8_t)st->error, status_tag(c, st)};
    struct can_frame f;
    if (st->seq < 0 || st->seq > (int64_t)VF_CAN_SEQ_MAX || st->error < 0 || vf_can_encode_arm_status(&s, &f) < 0) {
        c->n.tx_errors++;
        fprintf(stderr, "vf-sim: can: status seq %lld state %d error %d does not fit ARM_STATUS\n", (long long)st->seq,
                (int)st->state, (int)st->error);
        return;
    }
    if (c->have_cmd && st->seq == (int64_t)c->last_cmd.seq && s.session == c->last_cmd.session) {
        c->have_status = 1;
        c->last_status = f;
    }
    send_status(c, &f);
}

vfCan* vf_canMake(const char* iface, vfFirmware* fw, int verbose, const char* key_path, char* err, int err_sz) {
    const canid_t ids_plain[] = {VF_CAN_ID_ARM_CANCEL, VF_CAN_ID_ARM_CMD, VF_CAN_ID_EXEC_HEARTBEAT};
    const canid_t ids_auth[] = {VF_CAN_ID_ARM_CANCEL,   VF_CAN_ID_ARM_CANCEL_AUTH, VF_CAN_ID_ARM_CMD,
                                VF_CAN_ID_ARM_CMD_AUTH, VF_CAN_ID_EXEC_HEARTBEAT,  VF_CAN_ID_EXEC_HEARTBEAT_AUTH};
    int64_t now = vf_can_mono_us();
    int64_t real = vf_can_now_us();
    if (now < 0 || real < 0) {
        snprintf(err, (size_t)err_sz, "clock_gettime: %s", strerror(errno));
        return NULL;
    }
    vfCan* c = calloc(1, sizeof(*c));
    if (!c) {
        snprintf(err, (size_t)err_sz, "out of memory");
        return NULL;
    }
    if (key_path && vfk_open(&c->key, key_path, err, (size_t)err_sz) != 0) {
        free(c);
        return NULL;
    }
    c->fv_offset_us = real - now;
    vf_can_secoc_init(&c->sec, c->key.loaded ? &c->key : NULL, VF_CAN_ID_ARM_CMD, real);
    vf_can_secoc_init(&c->sec_cancel, c->key.loaded ? &c->key : NULL, VF_CAN_ID_ARM_CANCEL, real);
    vf_can_secoc_init(&c->sec_hb, c->key.loaded ? &c->key : NULL, VF_CAN_ID_EXEC_HEARTBEAT, real);
    c->fd = c->key.loaded ? vf_can_sock_open(iface, ids_auth, sizeof(ids_auth) / sizeof(ids_auth[0]))
                          : vf_can_sock_open(iface, ids_plain, sizeof(ids_plain) / sizeof(ids_plain[0]));
    if (c->fd < 0) {
        snprintf(err, (size_t)err_sz, "CAN interface %s: %s%s%s", iface, vf_can_strerror(c->fd),
                 c->fd == -VF_CAN_E_SYS ? ": " : "", c->fd == -VF_CAN_E_SYS ? strerror(errno) : "");
        vfk_wipe(&c->key);
        free(c);
        return NULL;
    }
    if (c->key.loaded) {
        fprintf(stderr, "vf-sim: can %s: frames authenticated (%d-bit MAC, %d-bit freshness; docs/can.md)\n", iface,
                8 * VF_CAN_MAC_BYTES, 8 * VF_CAN_FV_TX_BYTES);
    } else {
        fprintf(stderr, "vf-sim: can %s: no --key: CAN runs UNAUTHENTICATED (anyone on the bus can command the arm)\n",
                iface);
    }
    snprintf(c->iface, sizeof(c->iface), "%s", iface);
    c->fw = fw;
    c->verbose = verbose;
    c->hb_next_us = now;
    if (vf_fwAddSink(fw, onStatus, c) != 0) {
        snprintf(err, (size_t)err_sz, "firmware has %d status sinks already", VF_FW_MAXSINK);
        (void)vf_can_sock_close(c->fd);
        vfk_wipe(&c->key);
        free(c);
        return NULL;
    }
    return c;
}

void vf_canFree(vfCan* c) {
    if (!c) {
        return;
    }
    if (c->verbose >= 1) {
        const vfCanCounters* n = &c->n;
        fprintf(stderr,
                "vf-sim: can %s: rx %lld (cmd %lld, repeats %lld, rejected %lld, exec heartbeats %lld, "
                "exec silences %lld, cancels %lld stopped %lld, refused cancelled %lld, sessions %lld), "
                "tx status %lld heartbeat %lld dropped %lld errors %lld\n",
                c->iface, (long long)n->rx_frames, (long long)n->rx_cmd, (long long)n->repeats, (long long)n->rejected,
                (long long)n->exec_heartbeats, (long long)n->exec_silences, (long long)n->rx_cancel,
                (long long)n->cancel_stopped, (long long)n->refused_cancelled, (long long)n->sessions,
                (long long)n->tx_status, (long long)n->tx_heartbeat, (long long)n->tx_dropped, (long long)n->tx_errors);
        if (c->key.loaded) {
            const vf_can_secoc_counters* a = &c->sec.n;
            const vf_can_secoc_counters* k = &c->sec_cancel.n;
            const vf_can_secoc_counters* h = &c->sec_hb.n;
            fprintf(stderr,
                    "vf-sim: can %s: auth ok %lld, rejected unauth %lld mac %lld replay %lld fresh %lld, "
                    "tx auth %lld\n",
                    c->iface, (long long)a->auth_ok, (long long)a->rej_unauth, (long long)a->rej_mac,
                    (long long)a->rej_replay, (long long)a->rej_fresh, (long long)c->n.tx_auth);
            fprintf(stderr,
                    "vf-sim: can %s: cancel auth ok %lld, rejected unauth %lld mac %lld replay %lld fresh %lld\n",
                    c->iface, (long long)k->auth_ok, (long long)k->rej_unauth, (long long)k->rej_mac,
                    (long long)k->rej_replay, (long long)k->rej_fresh);
            fprintf(stderr,
                    "vf-sim: can %s: heartbeat auth ok %lld, rejected unauth %lld mac %lld replay %lld fresh %lld\n",
                    c->iface, (long long)h->auth_ok, (long long)h->rej_unauth, (long long)h->rej_mac,
                    (long long)h->rej_replay, (long long)h->rej_fresh);
        }
    }
    vfk_wipe(&c->key);
    if (vf_can_sock_close(c->fd) < 0) {
        perror("vf-sim: can close");
    }
    free(c);  // the firmware's sink list still names c: call only at exit
}

// Answer (session tag, seq) directly, without the firmware (a refused or cancelled command).
static void answer(vfCan* c, uint32_t seq, uint8_t tag, uint8_t state, uint8_t error) {
    vf_can_arm_status s = {seq, state, error, tag};
    struct can_frame f;
    if (vf_can_encode_arm_status(&s, &f) == 0) {
        send_status(c, &f);
    }
}

static void onCmd(vfCan* c, const vf_can_arm_cmd* m) {
    c->n.rx_cmd++;
    if (m->session != c->cur_tag) {  // a new executor session: its seq counts from 1 again
        int64_t real = vf_can_now_us();
        c->cur_tag = m->session;
        c->cur_session = real > c->cur_session ? real : c->cur_session + 1;  // strictly newer
        c->have_cmd = 0;
        c->n.sessions++;
        if (c->verbose >= 1) {
            fprintf(stderr, "vf-sim: can: session tag %u (firmware session %lld)\n", (unsigned)m->session,
                    (long long)c->cur_session);
        }
    }
    const vfScene* sc = c->fw->sim->scene;
    vfFwCmd cmd;
    memset(&cmd, 0, sizeof(cmd));
    cmd.seq = m->seq;
    cmd.action = m->action;
    cmd.timeout_ms = m->timeout_ms;
    cmd.session = c->cur_session;
    for (int i = 0; i < sc->naction && i < VF_MAXACTION; i++) {
        if (sc->action_id[i] == m->action) {
            snprintf(cmd.name, sizeof(cmd.name), "%s", sc->action[i]);
        }
    }
    // A copy of the last command (firmware.h vf_fwRepeat; asked before the cancel check: a copy
    // of a cancelled command is told its status, FAILED "cancelled"): never run twice.
    if (c->have_cmd && vf_fwRepeat(c->fw, &cmd)) {
        c->n.repeats++;  // the executor got no status: tell it again
        if (c->have_status) {
            send_status(c, &c->last_status);
        }
        return;
    }
    if (m->session == c->cancel_tag && m->seq <= c->cancel_seq) {  // FAULT said: never start it
        c->n.refused_cancelled++;
        fprintf(stderr, "vf-sim: can: cmd %lu of session tag %u refused: cancelled\n", (unsigned long)m->seq,
                (unsigned)m->session);
        answer(c, m->seq, m->session, VF_CAN_ARM_FAILED, (uint8_t)-VF_E_BADSEQ);
        return;
    }
    c->have_cmd = 1;
    c->last_cmd = *m;
    c->have_status = 0;
    c->answering = 1;
    vf_fwCommand(c->fw, &cmd);  // answers through onStatus
    c->answering = 0;
}

// ARM_CANCEL (the executor's FAULT): stop the command if it runs, never start it later (a repeat
// still queued), and say how it stands: FAILED "cancelled" from the firmware when it ran, else
// its last status when it ended already, else IDLE (it never ran).
static void onCancel(vfCan* c, const vf_can_arm_cancel* m) {
    c->n.rx_cancel++;
    if (m->session != c->cur_tag) {  // not the session served now: nothing of it runs
        answer(c, m->seq, VF_CAN_SESSION_NONE, VF_CAN_ARM_IDLE, 0);
        return;
    }
    c->cancel_tag = m->session;
    c->cancel_seq = m->seq;
    fprintf(stderr, "vf-sim: can: cancel of cmd %lu (session tag %u)\n", (unsigned long)m->seq, (unsigned)m->session);
    if (c->run_tag == c->cur_tag && c->run_session == c->cur_session) {
        c->answering = 1;  // the FAILED goes out with the current tag
        int stopped = vf_fwCancel(c->fw, m->seq);
        c->answering = 0;
        if (stopped) {
            c->n.cancel_stopped++;
            return;
        }
    }
    if (c->have_cmd && c->have_status && c->last_cmd.seq == m->seq && c->last_status.data[4] != VF_CAN_ARM_BUSY) {
        send_status(c, &c->last_status);  // it ended before the cancel came
        return;
    }
    answer(c, m->seq, m->session, VF_CAN_ARM_IDLE, 0);
}

static void onExecHeartbeat(vfCan* c, const vf_can_heartbeat* hb, int64_t now) {
    if (c->exec_heard && hb->counter == c->exec_counter) {
        return;  // a repeated frame is no sign of life
    }
    if (!c->exec_alive && c->exec_heard && c->verbose >= 1) {
        fprintf(stderr, "vf-sim: can: executor heartbeat back\n");
    }
    c->exec_heard = 1;
    c->exec_alive = 1;
    c->exec_counter = hb->counter;
    c->exec_last_us = now;
    c->n.exec_heartbeats++;
}

// The receiver of f's ID (its PDU or its authenticator) with a key, NULL when f has none.
static vf_can_secoc* receiver_of(vfCan* c, const struct can_frame* f) {
    vf_can_secoc* rx[] = {&c->sec, &c->sec_cancel, &c->sec_hb};
    static const uint8_t dlc[] = {VF_CAN_DLC_ARM_CMD, VF_CAN_DLC_ARM_CANCEL, VF_CAN_DLC_EXEC_HEARTBEAT};
    if (!c->key.loaded) {
        return NULL;
    }
    for (int i = 0; i < 3; i++) {  // the three authenticated IDs
        if (f->can_id == rx[i]->pdu_id + VF_CAN_AUTH_ID_OFFSET ||
            (f->can_id == rx[i]->pdu_id && f->can_dlc == dlc[i])) {
            return rx[i];
        }
    }
    return NULL;
}

static void onFrame(vfCan* c, const struct can_frame* f, int64_t now) {
    c->n.rx_frames++;
    log_frame(c, "rx", f);
    struct can_frame pdu;
    vf_can_secoc* rx = receiver_of(c, f);
    if (rx != NULL) {
        int rc = vf_can_secoc_rx(rx, f, now, now + c->fv_offset_us, &pdu);
        if (rc == 0) {
            return;  // a frame waiting for its authenticator
        }
        if (rc < 0) {
            if (c->verbose >= 1) {
                fprintf(stderr, "vf-sim: can: %03X dropped: %s\n", (unsigned)rx->pdu_id, vf_can_strerror(rc));
            }
            return;  // counted under its reason (sec*.n); never acted on
        }
        f = &pdu;  // authentic: decode it as without a key
    } else if (c->key.loaded && f->can_id == VF_CAN_ID_EXEC_HEARTBEAT) {
        c->n.rejected++;  // the wrong length for a heartbeat; with a key never a sign of life anyway
        return;
    }
    if (f->can_id == VF_CAN_ID_ARM_CMD) {
        vf_can_arm_cmd m;
        int rc = vf_can_decode_arm_cmd(f, &m);
        if (rc < 0) {
            c->n.rejected++;
            if (c->verbose >= 1) {
                fprintf(stderr, "vf-sim: can: ARM_CMD dropped: %s\n", vf_can_strerror(rc));
            }
            return;
        }
        onCmd(c, &m);
    } else if (f->can_id == VF_CAN_ID_ARM_CANCEL) {
        vf_can_arm_cancel m;
        int rc = vf_can_decode_arm_cancel(f, &m);
        if (rc < 0) {
            c->n.rejected++;
            if (c->verbose >= 1) {
                fprintf(stderr, "vf-sim: can: ARM_CANCEL dropped: %s\n", vf_can_strerror(rc));
            }
            return;
        }
        onCancel(c, &m);
    } else if (f->can_id == VF_CAN_ID_EXEC_HEARTBEAT) {
        vf_can_heartbeat hb;
        if (vf_can_decode_exec_heartbeat(f, &hb) < 0) {
            c->n.rejected++;
            return;
        }
        onExecHeartbeat(c, &hb, now);
    } else {
        c->n.rejected++;  // the kernel filter keeps these out
    }
}

static void service(vfCan* c, int64_t now) {
    if (vf_can_secoc_poll(&c->sec, now) && c->verbose >= 1) {
        fprintf(stderr, "vf-sim: can: ARM_CMD dropped: no authenticator within %d ms\n", VF_CAN_AUTH_WAIT_MS);
    }
    if (vf_can_secoc_poll(&c->sec_cancel, now) && c->verbose >= 1) {
        fprintf(stderr, "vf-sim: can: ARM_CANCEL dropped: no authenticator within %d ms\n", VF_CAN_AUTH_WAIT_MS);
    }
    (void)vf_can_secoc_poll(&c->sec_hb, now);  // an unauthenticated heartbeat: no sign of life
    if (now >= c->hb_next_us) {
        const vfFirmware* fw = c->fw;
        uint8_t state = fw->busy                                              ? VF_CAN_ARM_BUSY
            : (fw->last.state >= 0 && fw->last.state <= VF_CAN_ARM_STATE_MAX) ? (uint8_t)fw->last.state
                                                                              : VF_CAN_ARM_IDLE;
        vf_can_heartbeat hb = {c->tx_counter++, state, c->cur_tag};
        struct can_frame f;
        if (vf_can_encode_arm_heartbeat(&hb, &f) == 0) {
            send_pdu(c, &c->sec_hb, &f, &c->n.tx_heartbeat);
        }
        c->hb_next_us += VF_CAN_HEARTBEAT_PERIOD_MS * US_PER_MS;
        if (c->hb_next_us <= now) {
            c->hb_next_us = now + VF_CAN_HEARTBEAT_PERIOD_MS * US_PER_MS;
        }
    }
    if (c->exec_alive && now - c->exec_last_us > VF_CAN_HEARTBEAT_TIMEOUT_MS * US_PER_MS) {
        c->exec_alive = 0;
        c->n.exec_silences++;
        if (c->verbose >= 1) {
            fprintf(stderr, "vf-sim: can: executor silent (no heartbeat for %d ms)\n", VF_CAN_HEARTBEAT_TIMEOUT_MS);
        }
    }
}

int vf_canHandle(vfCan* c, double timeout) {
    int64_t now = vf_can_mono_us();
    if (now < 0) {
        return VF_EIO;
    }
    int64_t until = now + (int64_t)((timeout > 0 ? timeout : 0) * 1e6);
    int handled = 0;
    for (int k = 0; k < CAN_HANDLE_MAX_RX; k++) {  // bounded: frames handled per call
        service(c, now);
        struct can_frame f;
        int rc = vf_can_sock_recv(c->fd, &f, NULL);
        if (rc == -VF_CAN_E_AGAIN) {
            int64_t left = until - now;
            int64_t to_hb = c->hb_next_us - now;
            if (left <= 0) {
                break;
            }
            if (to_hb < left) {
                left = to_hb > 0 ? to_hb : 0;
            }
            struct pollfd p = {.fd = c->fd, .events = POLLIN};
            int n = poll(&p, 1, (int)((left + 999) / 1000));
            if (n < 0 && errno != EINTR) {
                return VF_EIO;
            }
            if (n < 0) {
                break;  // a signal: let the caller look at it
            }
            now = vf_can_mono_us();
            if (now < 0) {
                return VF_EIO;
            }
            continue;
        }
        if (rc == -VF_CAN_E_LEN) {
            c->n.rx_frames++;
            c->n.rejected++;
            continue;
        }
        if (rc < 0) {
            return VF_EIO;
        }
        now = vf_can_mono_us();
        if (now < 0) {
            return VF_EIO;
        }
        onFrame(c, &f, now);
        handled++;
    }
    service(c, now);
    return handled;
}

int vf_canFd(const vfCan* c) { return c ? c->fd : -1; }

const vfCanCounters* vf_canCounters(const vfCan* c) { return &c->n; }

const vf_can_secoc_counters* vf_canAuthCounters(const vfCan* c) { return &c->sec.n; }
