// fuzz_can_exec.c: libFuzzer harness of the executor's CAN protocol state machine
// (runtime/can_exec.c) against the rules of docs/can.md, kept here as a small shadow model:
//   - every frame is counted once: status, new heartbeat, repeated heartbeat, or a rejection;
//   - a frame with the ARM_STATUS ID (flags ignored) becomes exactly one report: the decoded
//     status stamped with the reception time, or a malformed report (-VFT_E*, zeroed status);
//     before the first command, a new arm heartbeat (authenticated, with a key) becomes the
//     arm's status (seq 0, session 0, BUSY or IDLE); nothing else ever becomes a report;
//   - a command is encoded iff it is in the DBC's range and the arm is alive (heard, a new
//     heartbeat counter within VF_CAN_HEARTBEAT_TIMEOUT_MS); the frame decodes to it;
//   - poll sends at most one heartbeat, with the next counter and the last mode given, and one
//     is sent whenever VF_CAN_HEARTBEAT_PERIOD_MS passed since the last; a repeat is the open
//     command's frame unchanged, only with no status for it for VF_CAN_CMD_RETRY_MS, at most
//     VF_CAN_CMD_RETRIES times; silence is reported once, only when the alive arm's heartbeat is
//     older than the timeout, and it closes the open command;
//   - sessions: the first command fixes the tag (the one after the arm's heartbeat's); only a
//     status with that tag is this session's (st.session the commands' session, else 0) and
//     answers or closes the open command;
//   - FAULT (a poll with mode 4): no command frame from then on, commands refused; one ARM_CANCEL
//     of the open command at once when one was sent and did not end, repeats only while the arm
//     reports no end of it.
// With a key (op 6 turns it on; the arm is then a second party holding the same key):
//   - a status becomes a report only when followed by its genuine, fresh authenticator: nothing
//     is reported (acted on) from a status without one, with a flipped MAC bit, under another
//     key, with a replayed or a stale authenticator, and each is counted under its reason;
//   - any other frame (random ID, length, data) is never a valid report;
//   - every command, repeat, cancel and heartbeat goes out with an authenticator the arm's side
//     accepts; the arm's heartbeat is a sign of life only with its own (unauthenticated ones,
//     whatever their counter, never are).
// Input: events until the input ends (tests/fuzz/README.md has the format).
#include <linux/can.h>

#include "can_exec.h"
#include "can_proto.h"
#include "can_secoc.h"
#include "fuzz_input.h"

#define MS    1000
#define REAL0 1700000000000000LL  // the wall clock at monotonic 0 [us], both parties

static struct {
    int64_t now;  // monotonic clock [us]
    int heard, alive;
    uint8_t arm_counter;
    int64_t arm_last;  // when the last new heartbeat arrived
    uint8_t tx_counter;
    int sent_hb;      // a heartbeat was sent
    int64_t last_hb;  // when
    int mode;
    int open, answered, repeats, final;
    int64_t cmd_seq, sent_at;
    struct can_frame cmd;
    uint8_t arm_session, tag;  // the arm's heartbeat's session tag; ours (0 until the first command)
    int64_t session;           // the first command's session
    int faulted, cancel_open;  // a poll with mode FAULT came; a cancel awaits the arm's end of it
    int keyed;                 // op 6 ran: authentication on
    vf_can_secoc arm_tx;       // the arm's sender (ARM_STATUS authenticators)
    vf_can_secoc arm_rx;       // the arm's receiver (ARM_CMD authenticators)
    vf_can_secoc arm_hb_tx;    // the arm's heartbeat sender
    vf_can_secoc arm_hb_rx;    // the arm's receiver of our heartbeats
    vf_can_secoc arm_cl_rx;    // the arm's receiver of our cancels
    int have_prev;             // a genuine status + authenticator pair sent before (for replays)
    struct can_frame prev_pdu, prev_auth;
    int64_t prev_at;  // when it was sent
} S;

static vfkKey KEY, OTHER;

static int64_t counted(const vf_can_exec* x) {
    const vf_can_exec_counters* n = &x->n;
    return n->rx_status + n->rx_heartbeat + n->hb_repeat + n->rej_id + n->rej_len + n->rej_range + n->rx_secoc;
}

// A status s just reported: this session's when it carries our tag.
static void shadow_status(const vf_can_arm_status* s, const vftStatus* st) {
    int ours = S.tag != 0 && s->session == S.tag;
    FZ_CHECK(st->session == (ours ? S.session : 0));
    if (!ours) return;
    int final = s->state == VF_CAN_ARM_DONE || s->state == VF_CAN_ARM_FAILED;
    if ((int64_t)s->seq == S.cmd_seq) {
        S.answered = 1;
        if (final) S.open = 0, S.final = 1;
    }
    if (S.cancel_open && (int64_t)s->seq == S.cmd_seq && s->state != VF_CAN_ARM_BUSY) S.cancel_open = 0;
}

// A heartbeat (authenticated with a key) arrived, rc and *st what vf_can_exec_rx said: a sign of
// life unless it repeats the counter; before the first command a new one is also the arm's
// status (seq 0, session 0, BUSY or IDLE, stamped at reception), else never a report.
static void shadow_heartbeat(const vf_can_heartbeat* hb, int rc, const vftStatus* st, int err) {
    if (S.heard && hb->counter == S.arm_counter) {
        FZ_CHECK(rc == 0);
        return;
    }
    S.heard = S.alive = 1;
    S.arm_counter = hb->counter;
    S.arm_session = hb->session;
    S.arm_last = S.now;
    FZ_CHECK(rc == (S.cmd_seq == 0));
    if (rc != 1) return;
    FZ_CHECK(err == 0 && st->seq == 0 && st->session == 0 && st->error == 0 && st->utime == S.now + REAL0);
    FZ_CHECK(st->state == (hb->state == VF_CAN_ARM_BUSY ? VFT_BUSY : VFT_IDLE) && st->reason[0] == '\0');
}

// Keyed: a frame of case 2 (anything) is never a valid report nor a sign of life (no genuine
// authenticator follows it); returns after its checks.
static int rx_keyed_any(vf_can_exec* x, const struct can_frame* f, int rc, int err) {
    if (!S.keyed) return 0;
    FZ_CHECK(rc == 0 || (rc == 1 && err < 0));  // only a malformed report (not acted on)
    (void)x;
    (void)f;
    return 1;
}

static int rx_raw(vf_can_exec* x, const struct can_frame* f, vftStatus* st, int* err) {
    memset(st, 0xA5, sizeof *st);
    *err = 12345;
    int rc = vf_can_exec_rx(x, f, S.now, S.now + REAL0, st, err);
    FZ_CHECK(x->n.rx_frames == counted(x));
    return rc;
}

// Keyed: a status from the arm with an authenticator chosen by how (0 genuine, 1 replay of the
// last genuine pair, 2 a flipped MAC bit, 3 none, 4 stale, 5 another key).
static void rx_status_keyed(vf_can_exec* x, const struct can_frame* f, int how) {
    vftStatus st;
    int err = 0;
    struct can_frame pdu = *f, auth;
    int64_t real = S.now + REAL0 + 1;
    if (how == 1 && S.have_prev)
        pdu = S.prev_pdu, auth = S.prev_auth;
    else if (how == 4)
        FZ_CHECK(vf_can_auth_encode(&KEY, &pdu, (uint64_t)(real - 3000 * MS), &auth) == 0);
    else if (how == 5)
        FZ_CHECK(vf_can_auth_encode(&OTHER, &pdu, (uint64_t)real, &auth) == 0);
    else
        FZ_CHECK(vf_can_secoc_tx(&S.arm_tx, &pdu, real, &auth) == 0);
    if (how == 2) auth.data[4 + S.arm_counter % 4] ^= (uint8_t)(1u << (S.tx_counter % 8));
    FZ_CHECK(rx_raw(x, &pdu, &st, &err) == 0);  // held, never reported alone
    if (how == 3) return;
    vf_can_secoc_counters before = x->sec.n;
    int64_t reports = x->n.rx_status;
    int rc = rx_raw(x, &auth, &st, &err);
    int genuine = how == 0 || (how == 1 && !S.have_prev);
    FZ_CHECK(rc == genuine);
    FZ_CHECK(x->n.rx_status == reports + genuine && x->sec.n.auth_ok == before.auth_ok + genuine);
    if (!genuine) {
        FZ_CHECK(x->sec.n.rej_mac + x->sec.n.rej_replay + x->sec.n.rej_fresh + x->sec.n.rej_unauth ==
                 before.rej_mac + before.rej_replay + before.rej_fresh + before.rej_unauth + 1);
        if (how == 1) {  // a replay inside the freshness window; older than it: stale
            int64_t age = S.now - S.prev_at, w = VF_CAN_FV_WINDOW_US;
            int replay = x->sec.n.rej_replay == before.rej_replay + 1,
                fresh = x->sec.n.rej_fresh == before.rej_fresh + 1;
            FZ_CHECK(age < w - 10 * MS ? replay : age > w + 10 * MS ? fresh : replay || fresh);
        }
        if (how == 2 || how == 5) FZ_CHECK(x->sec.n.rej_mac == before.rej_mac + 1);
        if (how == 4) FZ_CHECK(x->sec.n.rej_fresh == before.rej_fresh + 1);
        return;
    }
    S.have_prev = 1;
    S.prev_pdu = pdu;
    S.prev_auth = auth;
    S.prev_at = S.now;
    vf_can_arm_status s;
    FZ_CHECK(vf_can_decode_arm_status(&pdu, &s) == 0 && err == 0 && st.seq == (int64_t)s.seq && st.state == s.state);
    shadow_status(&s, &st);
}

// Keyed: the arm's receiver r takes a frame and its authenticator: accepted, the same frame.
static void accepts(vf_can_secoc* r, const struct can_frame* f, const struct can_frame* auth) {
    struct can_frame out;
    FZ_CHECK(vf_can_secoc_rx(r, f, S.now, S.now + REAL0, &out) == 0);
    FZ_CHECK(vf_can_secoc_rx(r, auth, S.now, S.now + REAL0, &out) == 1);
    FZ_CHECK(memcmp(&out, f, sizeof out) == 0);
}

static void arm_accepts(const struct can_frame* f, const struct can_frame* auth) { accepts(&S.arm_rx, f, auth); }

static void rx(vf_can_exec* x, const struct can_frame* f) {
    vftStatus st;
    int err = 12345;
    int64_t real = S.now + REAL0;
    int rc = rx_raw(x, f, &st, &err);
    if (rx_keyed_any(x, f, rc, err)) return;
    if ((f->can_id & CAN_SFF_MASK) != VF_CAN_ID_ARM_STATUS ||
        (f->can_id & ~(CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))) {
        vf_can_heartbeat hb;
        if (vf_can_decode_arm_heartbeat(f, &hb) == 0)
            shadow_heartbeat(&hb, rc, &st, err);
        else
            FZ_CHECK(rc == 0);  // neither a status nor a heartbeat: never a report
        return;
    }
    FZ_CHECK(rc == 1);
    vf_can_arm_status s;
    if (vf_can_decode_arm_status(f, &s) < 0) {
        static const vftStatus zero;
        FZ_CHECK(err == -VFT_ESIZE || err == -VFT_ERANGE || err == -VFT_EDECODE);
        FZ_CHECK(memcmp(&st, &zero, sizeof st) == 0);
        return;
    }
    FZ_CHECK(err == 0 && st.seq == (int64_t)s.seq && st.state == s.state && st.error == s.error && st.utime == real);
    FZ_CHECK(st.state >= VFT_IDLE && st.state <= VFT_FAILED && memchr(st.reason, 0, sizeof st.reason));
    shadow_status(&s, &st);
}

// The arm's heartbeat: with a key followed by its genuine authenticator (held, then taken).
static void rx_heartbeat(vf_can_exec* x, const struct can_frame* f) {
    if (!S.keyed) {
        rx(x, f);
        return;
    }
    struct can_frame a;
    vftStatus st;
    int err = 0;
    FZ_CHECK(vf_can_secoc_tx(&S.arm_hb_tx, f, S.now + REAL0, &a) == 0);
    FZ_CHECK(rx_raw(x, f, &st, &err) == 0);  // held, no sign of life alone
    int64_t before = x->n.rx_heartbeat + x->n.hb_repeat;
    int rc = rx_raw(x, &a, &st, &err);
    FZ_CHECK(x->n.rx_heartbeat + x->n.hb_repeat == before + 1);
    vf_can_heartbeat hb;
    FZ_CHECK(vf_can_decode_arm_heartbeat(f, &hb) == 0);
    shadow_heartbeat(&hb, rc, &st, err);
}

static void cmd(vf_can_exec* x, const vftCmd* c) {
    struct can_frame f, auth;
    int64_t refused = x->n.refused;
    int rc = vf_can_exec_cmd(x, c, S.now, &f, &auth);
    int in_range = c->seq >= 1 && c->seq <= (int64_t)UINT32_MAX && c->action >= 1 && c->action <= 255 &&
        c->timeout_ms >= 1 && c->timeout_ms <= 65535;
    if (!in_range) {
        FZ_CHECK(rc == -VF_CAN_E_RANGE);
        return;
    }
    if (S.faulted) {
        FZ_CHECK(rc == -VF_CAN_E_STATE && x->n.refused == refused + 1);
        return;
    }
    if (!S.alive) {
        FZ_CHECK(rc == -VF_CAN_E_SILENT && x->n.refused == refused + 1);
        return;
    }
    FZ_CHECK(rc == (S.keyed ? 2 : 1));
    if (S.keyed) arm_accepts(&f, &auth);
    vf_can_arm_cmd m;
    FZ_CHECK(vf_can_decode_arm_cmd(&f, &m) == 0);
    if (S.tag == 0) {
        S.tag = (uint8_t)(S.arm_session % 255 + 1);
        S.session = c->session;
    }
    FZ_CHECK(m.seq == (uint32_t)c->seq && m.action == c->action && m.timeout_ms == c->timeout_ms && m.session == S.tag);
    S.open = 1;
    S.final = 0;
    S.answered = 0;
    S.repeats = 0;
    S.cmd_seq = c->seq;
    S.sent_at = S.now;
    S.cmd = f;
}

static void poll_(vf_can_exec* x, int mode) {
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    int ntx = -1;
    int silent = vf_can_exec_poll(x, S.now, mode, tx, &ntx);
    if (mode >= 0 && mode <= VF_CAN_MODE_MAX) S.mode = mode;
    FZ_CHECK(ntx >= 0 && ntx <= VF_CAN_EXEC_MAX_TX);
    int cancel_now = 0;
    if (S.mode == 4 && !S.faulted) {  // FAULT: the open command is closed for good
        S.faulted = 1;
        S.open = 0;
        cancel_now = S.cancel_open = S.cmd_seq > 0 && !S.final;
    }
    int hbs = 0, repeats = 0, cancels = 0;
    for (int i = 0; i < ntx; i++) {
        vf_can_heartbeat hb;
        vf_can_arm_cancel cl;
        if (vf_can_decode_exec_heartbeat(&tx[i], &hb) == 0) {
            FZ_CHECK(hb.counter == S.tx_counter && hb.state == S.mode);
            S.tx_counter++;
            S.sent_hb = 1;
            S.last_hb = S.now;
            hbs++;
            if (S.keyed) {  // followed by its authenticator, which the arm accepts
                FZ_CHECK(i + 1 < ntx && tx[i + 1].can_id == VF_CAN_ID_EXEC_HEARTBEAT_AUTH);
                accepts(&S.arm_hb_rx, &tx[i], &tx[i + 1]);
                i++;
            }
        } else if (vf_can_decode_arm_cancel(&tx[i], &cl) == 0) {
            FZ_CHECK(S.faulted && (int64_t)cl.seq == S.cmd_seq && cl.session == S.tag);
            cancels++;
            if (S.keyed) {
                FZ_CHECK(i + 1 < ntx && tx[i + 1].can_id == VF_CAN_ID_ARM_CANCEL_AUTH);
                accepts(&S.arm_cl_rx, &tx[i], &tx[i + 1]);
                i++;
            }
        } else {
            FZ_CHECK(memcmp(&tx[i], &S.cmd, sizeof tx[i]) == 0);  // a repeat, unchanged
            repeats++;
            if (S.keyed) {  // followed by a new authenticator the arm accepts
                FZ_CHECK(i + 1 < ntx && tx[i + 1].can_id == VF_CAN_ID_ARM_CMD_AUTH);
                arm_accepts(&tx[i], &tx[i + 1]);
                i++;
            }
        }
    }
    FZ_CHECK(hbs <= 1 && repeats <= 1 && cancels <= 1);
    FZ_CHECK(!S.faulted || repeats == 0);    // after FAULT never a command frame
    if (cancel_now) FZ_CHECK(cancels == 1);  // the cancel goes at once
    if (cancels) FZ_CHECK(S.cancel_open || cancel_now);
    if (hbs == 0) FZ_CHECK(S.sent_hb && S.now - S.last_hb < VF_CAN_HEARTBEAT_PERIOD_MS * MS);
    int goes_silent = S.alive && S.now - S.arm_last > VF_CAN_HEARTBEAT_TIMEOUT_MS * MS;
    FZ_CHECK(silent == goes_silent);
    if (silent) {
        S.alive = 0;
        S.open = 0;
        FZ_CHECK(repeats == 0);
        return;
    }
    int due = S.open && !S.answered && S.alive && S.repeats < VF_CAN_CMD_RETRIES &&
        S.now - S.sent_at >= VF_CAN_CMD_RETRY_MS * MS;
    FZ_CHECK(repeats == due);
    if (due) {
        S.repeats++;
        S.sent_at = S.now;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    fzIn in = {data, size};
    memset(&S, 0, sizeof S);
    if (!KEY.loaded) {
        FZ_CHECK(vfk_init() == 0);
        for (int i = 0; i < VFK_KEY_BYTES; i++) KEY.k[i] = (uint8_t)(5 * i), OTHER.k[i] = (uint8_t)(5 * i + 1);
        KEY.loaded = OTHER.loaded = 1;
    }
    S.now = 5 * MS;
    S.mode = 3;  // STALE until the executor says otherwise
    static vf_can_exec x;
    vf_can_exec_init(&x, S.now);
    for (int k = 0; fz_left(&in) && k < 4096; k++) {  // bound: 4096 events per input
        uint8_t op = fz_u8(&in);
        struct can_frame f;
        memset(&f, 0, sizeof f);
        switch (op & 7) {  // the low 3 bits choose, the high ones are flags
            case 0: {      // the arm's heartbeat, next counter or a jump, a session tag or none
                vf_can_heartbeat hb = {(uint8_t)(S.arm_counter + (op & 0x80 ? fz_u8(&in) : 1)),
                                       (uint8_t)(fz_u8(&in) % 4), (uint8_t)(op & 0x40 ? fz_u8(&in) : 0)};
                FZ_CHECK(vf_can_encode_arm_heartbeat(&hb, &f) == 0);
                rx_heartbeat(&x, &f);
                break;
            }
            case 1: {  // a status around the last command, of our session (mostly) or another's
                vf_can_arm_status s = {(uint32_t)(S.cmd_seq + (op >> 6) - 1), (uint8_t)(fz_u8(&in) % 4), 0,
                                       (uint8_t)(op & 0x20 ? fz_u8(&in) : S.tag)};
                if (s.state == VF_CAN_ARM_FAILED) s.error = (uint8_t)(1 + fz_u8(&in) % 5);
                FZ_CHECK(vf_can_encode_arm_status(&s, &f) == 0);
                if (S.keyed)
                    rx_status_keyed(&x, &f, fz_u8(&in) % 6);
                else
                    rx(&x, &f);
                break;
            }
            case 2:  // any frame
                f.can_id = fz_u32(&in);
                if (op & 0x40)
                    f.can_id =
                        (f.can_id & ~CAN_SFF_MASK) | (op & 0x80 ? VF_CAN_ID_ARM_STATUS : VF_CAN_ID_ARM_HEARTBEAT);
                f.can_dlc = fz_u8(&in) % (CAN_MAX_DLEN + 1);
                fz_bytes(&in, f.data, CAN_MAX_DLEN);
                rx(&x, &f);
                break;
            case 3: {  // the executor commands: next seq normally
                vftCmd c;
                memset(&c, 0, sizeof c);
                c.seq = op & 0x80 ? (int64_t)fz_u64(&in) : S.cmd_seq + 1;
                c.action = op & 0x40 ? (int32_t)fz_u32(&in) : 1 + fz_u8(&in) % 8;
                c.timeout_ms = op & 0x20 ? (int32_t)fz_u32(&in) : 20000;
                cmd(&x, &c);
                break;
            }
            case 4:  // time passes, then poll (as the backend does every period)
                S.now += (int64_t)fz_u16(&in) * (op & 0x80 ? 100 : 10);
                poll_(&x, op & 0x40 ? (int)(int8_t)fz_u8(&in) : S.mode);
                break;
            case 6:  // authentication on (both parties hold the key from now on)
                vf_can_exec_key(&x, &KEY, S.now, S.now + REAL0);
                vf_can_secoc_init(&S.arm_tx, &KEY, VF_CAN_ID_ARM_STATUS, S.now + REAL0);
                vf_can_secoc_init(&S.arm_rx, &KEY, VF_CAN_ID_ARM_CMD, S.now + REAL0);
                vf_can_secoc_init(&S.arm_hb_tx, &KEY, VF_CAN_ID_ARM_HEARTBEAT, S.now + REAL0);
                vf_can_secoc_init(&S.arm_hb_rx, &KEY, VF_CAN_ID_EXEC_HEARTBEAT, S.now + REAL0);
                vf_can_secoc_init(&S.arm_cl_rx, &KEY, VF_CAN_ID_ARM_CANCEL, S.now + REAL0);
                S.keyed = 1;
                S.have_prev = 0;
                break;
            default: poll_(&x, -1); break;
        }
    }
    return 0;
}
