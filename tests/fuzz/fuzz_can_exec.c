// fuzz_can_exec.c: libFuzzer harness of the executor's CAN protocol state machine
// (runtime/can_exec.c) against the rules of docs/can.md, kept here as a small shadow model:
//   - every frame is counted once: status, new heartbeat, repeated heartbeat, or a rejection;
//   - a frame with the ARM_STATUS ID (flags ignored) becomes exactly one report: the decoded
//     status stamped with the reception time, or a malformed report (-VFT_E*, zeroed status);
//     nothing else ever becomes a report;
//   - a command is encoded iff it is in the DBC's range and the arm is alive (heard, a new
//     heartbeat counter within VF_CAN_HEARTBEAT_TIMEOUT_MS); the frame decodes to it;
//   - poll sends at most one heartbeat, with the next counter and the last mode given, and one
//     is sent whenever VF_CAN_HEARTBEAT_PERIOD_MS passed since the last; a repeat is the open
//     command's frame unchanged, only with no status for it for VF_CAN_CMD_RETRY_MS, at most
//     VF_CAN_CMD_RETRIES times; silence is reported once, only when the alive arm's heartbeat is
//     older than the timeout, and it closes the open command.
// With a key (op 6 turns it on; the arm is then a second party holding the same key):
//   - a status becomes a report only when followed by its genuine, fresh authenticator: nothing
//     is reported (acted on) from a status without one, with a flipped MAC bit, under another
//     key, with a replayed or a stale authenticator, and each is counted under its reason;
//   - any other frame (random ID, length, data) is never a valid report;
//   - every command and every repeat goes out with an authenticator the arm's side accepts.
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
    int open, answered, repeats;
    int64_t cmd_seq, sent_at;
    struct can_frame cmd;
    int keyed;            // op 6 ran: authentication on
    vf_can_secoc arm_tx;  // the arm's sender (ARM_STATUS authenticators)
    vf_can_secoc arm_rx;  // the arm's receiver (ARM_CMD authenticators)
    int have_prev;        // a genuine status + authenticator pair sent before (for replays)
    struct can_frame prev_pdu, prev_auth;
    int64_t prev_at;  // when it was sent
} S;

static vfkKey KEY, OTHER;

static int64_t counted(const vf_can_exec* x) {
    const vf_can_exec_counters* n = &x->n;
    return n->rx_status + n->rx_heartbeat + n->hb_repeat + n->rej_id + n->rej_len + n->rej_range + n->rx_secoc;
}

// Keyed: a frame of case 2 (anything) is never a valid report; returns after its checks.
static int rx_keyed_any(vf_can_exec* x, const struct can_frame* f, int rc, int err) {
    if (!S.keyed) return 0;
    FZ_CHECK(rc == 0 || (rc == 1 && err < 0));  // only a malformed report (not acted on)
    (void)x;
    vf_can_heartbeat hb;
    if (vf_can_decode_arm_heartbeat(f, &hb) == 0 && !(S.heard && hb.counter == S.arm_counter)) {
        S.heard = S.alive = 1;
        S.arm_counter = hb.counter;
        S.arm_last = S.now;
    }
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
    if (S.open && (int64_t)s.seq == S.cmd_seq) {
        S.answered = 1;
        if (s.state == VF_CAN_ARM_DONE || s.state == VF_CAN_ARM_FAILED) S.open = 0;
    }
}

// Keyed: the arm's receiver takes a command frame and its authenticator: accepted, the same frame.
static void arm_accepts(const struct can_frame* f, const struct can_frame* auth) {
    struct can_frame out;
    FZ_CHECK(vf_can_secoc_rx(&S.arm_rx, f, S.now, S.now + REAL0, &out) == 0);
    FZ_CHECK(vf_can_secoc_rx(&S.arm_rx, auth, S.now, S.now + REAL0, &out) == 1);
    FZ_CHECK(memcmp(&out, f, sizeof out) == 0);
}

static void rx(vf_can_exec* x, const struct can_frame* f) {
    vftStatus st;
    int err = 12345;
    int64_t real = S.now + REAL0;
    int rc = rx_raw(x, f, &st, &err);
    if (rx_keyed_any(x, f, rc, err)) return;
    if ((f->can_id & CAN_SFF_MASK) != VF_CAN_ID_ARM_STATUS ||
        (f->can_id & ~(CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))) {
        FZ_CHECK(rc == 0);  // not a status: never a report
        vf_can_heartbeat hb;
        if (vf_can_decode_arm_heartbeat(f, &hb) == 0) {
            if (S.heard && hb.counter == S.arm_counter) return;  // a repeat: no sign of life
            S.heard = S.alive = 1;
            S.arm_counter = hb.counter;
            S.arm_last = S.now;
        }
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
    if (S.open && (int64_t)s.seq == S.cmd_seq) {
        S.answered = 1;
        if (s.state == VF_CAN_ARM_DONE || s.state == VF_CAN_ARM_FAILED) S.open = 0;
    }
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
    if (!S.alive) {
        FZ_CHECK(rc == -VF_CAN_E_SILENT && x->n.refused == refused + 1);
        return;
    }
    FZ_CHECK(rc == (S.keyed ? 2 : 1));
    if (S.keyed) arm_accepts(&f, &auth);
    vf_can_arm_cmd m;
    FZ_CHECK(vf_can_decode_arm_cmd(&f, &m) == 0);
    FZ_CHECK(m.seq == (uint32_t)c->seq && m.action == c->action && m.timeout_ms == c->timeout_ms);
    S.open = 1;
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
    int hbs = 0, repeats = 0;
    for (int i = 0; i < ntx; i++) {
        vf_can_heartbeat hb;
        if (vf_can_decode_exec_heartbeat(&tx[i], &hb) == 0) {
            FZ_CHECK(hb.counter == S.tx_counter && hb.state == S.mode);
            S.tx_counter++;
            S.sent_hb = 1;
            S.last_hb = S.now;
            hbs++;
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
    FZ_CHECK(hbs <= 1 && repeats <= 1);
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
            case 0: {      // the arm's heartbeat, next counter or a jump
                vf_can_heartbeat hb = {(uint8_t)(S.arm_counter + (op & 0x80 ? fz_u8(&in) : 1)),
                                       (uint8_t)(fz_u8(&in) % 4)};
                FZ_CHECK(vf_can_encode_arm_heartbeat(&hb, &f) == 0);
                rx(&x, &f);
                break;
            }
            case 1: {  // a status around the last command
                vf_can_arm_status s = {(uint32_t)(S.cmd_seq + (op >> 6) - 1), (uint8_t)(fz_u8(&in) % 4), 0};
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
                S.keyed = 1;
                S.have_prev = 0;
                break;
            default: poll_(&x, -1); break;
        }
    }
    return 0;
}
