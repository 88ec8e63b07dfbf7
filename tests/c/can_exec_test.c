// can_exec_test: unit tests of the executor's CAN protocol rules (can_exec.h) on the host, with a
// simulated clock; built with ASan/UBSan by `make can-host`, run by tests/test_can_exec.py.
// Prints one line per failed check and "can_exec_test: PASS" (exit 0) or "FAIL" (exit 1).
#include <stdio.h>
#include <string.h>

#include "can_exec.h"
#include "can_proto.h"

#define MS 1000  // us per ms

static int failures, checks;

#define CHECK(cond)                                                                                                    \
    do {                                                                                                               \
        checks++;                                                                                                      \
        if (!(cond)) {                                                                                                 \
            failures++;                                                                                                \
            printf("can_exec_test:%d: FAIL: %s\n", __LINE__, #cond);                                                   \
        }                                                                                                              \
    } while (0)

#define TAG 1  // the executor's session tag when the arm's heartbeat names none (0 + 1)

static struct can_frame arm_hb_of(uint8_t counter, uint8_t session) {
    struct can_frame f;
    vf_can_heartbeat hb = {counter, VF_CAN_ARM_IDLE, session};
    (void)vf_can_encode_arm_heartbeat(&hb, &f);
    return f;
}

static struct can_frame arm_hb(uint8_t counter) { return arm_hb_of(counter, VF_CAN_SESSION_NONE); }

static struct can_frame status_of(uint32_t seq, uint8_t state, uint8_t error, uint8_t session) {
    struct can_frame f;
    vf_can_arm_status s = {seq, state, error, session};
    (void)vf_can_encode_arm_status(&s, &f);
    return f;
}

static struct can_frame status(uint32_t seq, uint8_t state, uint8_t error) { return status_of(seq, state, error, TAG); }

static int rx(vf_can_exec* x, struct can_frame f, int64_t t, vftStatus* st, int* err) {
    return vf_can_exec_rx(x, &f, t, t + 1000000, st, err);
}

// Poll at t; returns the number of frames, copies them to tx; *rep set to the silence flag.
static int poll_at(vf_can_exec* x, int64_t t, int mode, struct can_frame tx[VF_CAN_EXEC_MAX_TX], vftStatus* st,
                   int* rep) {
    (void)st;
    int ntx = -1;
    *rep = vf_can_exec_poll(x, t, mode, tx, &ntx);
    return ntx;
}

static void test_refused_until_heard_then_repeats(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    vftCmd cmd = {.utime = 1, .seq = 1, .action = 3, .timeout_ms = 30000, .name = "place_block"};
    struct can_frame f, tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int err = 0, rep = 0;
    CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f, NULL) == -VF_CAN_E_SILENT);  // never heard
    CHECK(x.n.refused == 1);
    CHECK(rx(&x, arm_hb(7), 10 * MS, &st, &err) == 1 && x.arm_alive && st.seq == 0);  // the arm's state
    CHECK(vf_can_exec_cmd(&x, &cmd, 20 * MS, &f, NULL) == 1);
    CHECK(f.can_id == VF_CAN_ID_ARM_CMD && f.can_dlc == 8);
    CHECK(memcmp(f.data, "\x01\x00\x00\x00\x03\x30\x75\x01", 8) == 0);  // session tag 1 (the arm's 0 + 1)
    vftCmd bad = cmd;
    bad.action = 0;
    CHECK(vf_can_exec_cmd(&x, &bad, 20 * MS, &f, NULL) == -VF_CAN_E_RANGE);
    bad = cmd;
    bad.seq = 0x100000000LL;
    CHECK(vf_can_exec_cmd(&x, &bad, 20 * MS, &f, NULL) == -VF_CAN_E_RANGE);
    bad = cmd;
    bad.timeout_ms = 70000;
    CHECK(vf_can_exec_cmd(&x, &bad, 20 * MS, &f, NULL) == -VF_CAN_E_RANGE);
    // No status: repeated unchanged after VF_CAN_CMD_RETRY_MS, VF_CAN_CMD_RETRIES times at most.
    int repeats = 0;
    uint8_t hbc = 8;
    for (int64_t t = 30 * MS; t < 2000 * MS; t += 50 * MS) {  // 40 polls
        (void)rx(&x, arm_hb(hbc++), t, &st, &err);            // the arm stays alive
        int n = poll_at(&x, t, 1, tx, &st, &rep);
        CHECK(rep == 0);
        for (int i = 0; i < n; i++)
            if (tx[i].can_id == VF_CAN_ID_ARM_CMD) {
                repeats++;
                CHECK(memcmp(&tx[i], &f, sizeof f) == 0 || memcmp(tx[i].data, "\x01\x00\x00\x00\x03", 5) == 0);
            }
    }
    CHECK(repeats == VF_CAN_CMD_RETRIES);
    CHECK(x.n.tx_repeat == VF_CAN_CMD_RETRIES);
}

static void test_status_stops_repeats_and_done_closes(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    vftCmd cmd = {.seq = 5, .action = 1, .timeout_ms = 20000};
    struct can_frame f, tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int err = 0, rep = 0;
    (void)rx(&x, arm_hb(0), 0, &st, &err);
    CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f, NULL) == 1);
    CHECK(rx(&x, status(5, VF_CAN_ARM_BUSY, 0), 50 * MS, &st, &err) == 1 && err == 0);
    CHECK(st.seq == 5 && st.state == VFT_BUSY && st.utime == 50 * MS + 1000000);
    (void)rx(&x, arm_hb(1), 100 * MS, &st, &err);
    int n = poll_at(&x, 300 * MS, 0, tx, &st, &rep);
    for (int i = 0; i < n; i++) CHECK(tx[i].can_id != VF_CAN_ID_ARM_CMD);  // answered: no repeat
    // A stale status (older seq) and a repeated one are reported as they are; the core judges.
    CHECK(rx(&x, status(4, VF_CAN_ARM_DONE, 0), 310 * MS, &st, &err) == 1 && st.seq == 4 && x.cmd_open);
    CHECK(rx(&x, status(5, VF_CAN_ARM_DONE, 0), 320 * MS, &st, &err) == 1 && st.state == VFT_DONE);
    CHECK(!x.cmd_open);
    CHECK(rx(&x, status(5, VF_CAN_ARM_DONE, 0), 330 * MS, &st, &err) == 1 && st.state == VFT_DONE);
    CHECK(rx(&x, status(5, VF_CAN_ARM_FAILED, 4), 340 * MS, &st, &err) == 1 &&
          strcmp(st.reason, "E_PRECONDITION") == 0 && st.error == 4);
    // Silence with no command open: reported too (the executor faults), and commands are refused.
    n = poll_at(&x, 700 * MS, 0, tx, &st, &rep);
    CHECK(rep == 1 && !x.arm_alive && x.n.silences == 1);
    n = poll_at(&x, 800 * MS, 0, tx, &st, &rep);
    CHECK(rep == 0);  // once per silence
    cmd.seq = 6;
    CHECK(vf_can_exec_cmd(&x, &cmd, 710 * MS, &f, NULL) == -VF_CAN_E_SILENT);
    // The arm comes back: commands go again.
    (void)rx(&x, arm_hb(2), 800 * MS, &st, &err);
    CHECK(x.arm_alive && vf_can_exec_cmd(&x, &cmd, 810 * MS, &f, NULL) == 1);
}

static void test_never_heard_is_not_a_silence(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int rep = 0, reports = 0;
    for (int64_t t = 0; t < 5000 * MS; t += 100 * MS) {  // 50 polls
        (void)poll_at(&x, t, 3, tx, &st, &rep);
        reports += rep;
    }
    CHECK(reports == 0 && x.n.silences == 0 && !x.arm_heard);  // start-up order is free
}

static void test_silence_with_command_open_reports_once(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    vftCmd cmd = {.seq = 9, .action = 2, .timeout_ms = 20000};
    struct can_frame f, tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int err = 0, rep = 0, reports = 0;
    (void)rx(&x, arm_hb(200), 0, &st, &err);
    CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f, NULL) == 1);
    CHECK(rx(&x, status(9, VF_CAN_ARM_BUSY, 0), 10 * MS, &st, &err) == 1);
    // The arm's frames keep coming with the SAME heartbeat counter: a stuck sender, not alive.
    for (int64_t t = 100 * MS; t <= 1000 * MS; t += 100 * MS) {  // 10 polls
        (void)rx(&x, arm_hb(200), t, &st, &err);
        (void)poll_at(&x, t, 1, tx, &st, &rep);
        if (rep) {
            reports++;
            CHECK(t > VF_CAN_HEARTBEAT_TIMEOUT_MS * MS && t <= (VF_CAN_HEARTBEAT_TIMEOUT_MS + 100) * MS);
            CHECK(!x.cmd_open);  // no repeats after the silence
        }
    }
    CHECK(reports == 1);
    CHECK(x.n.hb_repeat == 10);
}

static void test_malformed_frames(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    vftStatus st;
    int err = 0;
    struct can_frame f = status(1, VF_CAN_ARM_DONE, 0);
    f.can_dlc = 6;
    CHECK(rx(&x, f, 0, &st, &err) == 1 && err == -VFT_ESIZE);
    f = status(1, VF_CAN_ARM_DONE, 0);
    f.data[4] = 9;  // state 9
    CHECK(rx(&x, f, 0, &st, &err) == 1 && err == -VFT_ERANGE);
    f = status(1, VF_CAN_ARM_DONE, 0);
    f.can_id |= CAN_EFF_FLAG;
    CHECK(rx(&x, f, 0, &st, &err) == 1 && err == -VFT_EDECODE);
    f = status(1, VF_CAN_ARM_DONE, 0);
    f.can_id = 0x123;
    CHECK(rx(&x, f, 0, &st, &err) == 0);
    f = arm_hb(1);
    f.can_dlc = 2;
    CHECK(rx(&x, f, 0, &st, &err) == 0 && !x.arm_heard);  // a malformed heartbeat is no heartbeat
    f = arm_hb(1);
    f.data[1] = 7;
    CHECK(rx(&x, f, 0, &st, &err) == 0 && !x.arm_heard);
    CHECK(x.n.rej_len == 2 && x.n.rej_range == 2 && x.n.rej_id == 2 && x.n.rx_frames == 6);
}

static void test_heartbeats(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int err = 0, rep = 0, sent = 0;
    uint8_t last = 0;
    for (int64_t t = 0; t < 30000 * MS; t += 10 * MS) {  // 3000 polls: 300 heartbeats
        int n = poll_at(&x, t, t < 15000 * MS ? 0 : 4, tx, &st, &rep);
        for (int i = 0; i < n; i++) {
            vf_can_heartbeat hb;
            CHECK(vf_can_decode_exec_heartbeat(&tx[i], &hb) == 0);
            if (sent > 0) CHECK(hb.counter == (uint8_t)(last + 1));  // wraps 255 -> 0
            CHECK(hb.state == (t < 15000 * MS ? 0 : 4));
            last = hb.counter;
            sent++;
        }
    }
    CHECK(sent == 300);
    // Gaps in the arm's counter are counted, the wrap is not a gap.
    (void)rx(&x, arm_hb(254), 0, &st, &err);
    (void)rx(&x, arm_hb(255), 0, &st, &err);
    (void)rx(&x, arm_hb(0), 0, &st, &err);
    (void)rx(&x, arm_hb(3), 0, &st, &err);
    CHECK(x.n.hb_lost == 2 && x.n.rx_heartbeat == 4);
}

// ---- authentication (can_secoc.h): a key, the arm as a second party with the same key ----
#define REAL0 1700000000000000LL  // the wall clock at t = 0 [us]

static vfkKey test_key(uint8_t b) {
    vfkKey k;
    memset(&k, 0, sizeof k);
    for (int i = 0; i < VFK_KEY_BYTES; i++) k.k[i] = (uint8_t)(b + i);
    k.loaded = 1;
    return k;
}

// Feed a PDU and (if auth != NULL) its authenticator at t; returns the report flag of the last.
static int rx_pair(vf_can_exec* x, struct can_frame pdu, const struct can_frame* auth, int64_t t, vftStatus* st,
                   int* err) {
    int r = rx(x, pdu, t, st, err);
    if (auth != NULL) r = rx(x, *auth, t, st, err);
    return r;
}

// The executor with key at t = 0, and the arm's side (sender of status, receiver of commands).
static void keyed(vf_can_exec* x, vf_can_secoc* arm, const vfkKey* key) {
    vf_can_exec_init(x, 0);
    vf_can_exec_key(x, key, 0, REAL0);
    vf_can_secoc_init(arm, key, VF_CAN_ID_ARM_CMD, REAL0);
}

static void test_authenticated_status(void) {
    vfkKey key = test_key(1), other = test_key(2);
    vf_can_exec x;
    vf_can_secoc arm;  // the arm's sender
    keyed(&x, &arm, &key);
    vftStatus st;
    int err = 0, rep = 0;
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    struct can_frame s1 = status(1, VF_CAN_ARM_BUSY, 0), a1;
    CHECK(vf_can_secoc_tx(&arm, &s1, REAL0 + 10 * MS, &a1) == 0);
    CHECK(a1.can_id == VF_CAN_ID_ARM_STATUS_AUTH && a1.can_dlc == 8);
    // The status alone is held, not reported; with its authenticator it is.
    CHECK(rx(&x, s1, 10 * MS, &st, &err) == 0);
    CHECK(rx(&x, a1, 10 * MS, &st, &err) == 1 && err == 0 && st.seq == 1 && st.state == VF_CAN_ARM_BUSY);
    CHECK(x.sec.n.auth_ok == 1);
    // Replayed pair: right MAC, freshness already accepted.
    CHECK(rx_pair(&x, s1, &a1, 20 * MS, &st, &err) == 0 && x.sec.n.rej_replay == 1 && x.sec.npending == 0);
    // Forged authenticators (a wrong MAC bit, another key): counted, the status stays held for its own.
    struct can_frame s2 = status(1, VF_CAN_ARM_DONE, 0), a2, bad;
    CHECK(vf_can_secoc_tx(&arm, &s2, REAL0 + 30 * MS, &a2) == 0);
    bad = a2;
    bad.data[7] ^= 0x01;
    CHECK(rx_pair(&x, s2, &bad, 30 * MS, &st, &err) == 0 && x.sec.n.rej_mac == 1 && x.sec.npending == 1);
    CHECK(vf_can_auth_encode(&other, &s2, REAL0 + 30 * MS + 1, &bad) == 0);
    CHECK(rx(&x, bad, 30 * MS, &st, &err) == 0 && x.sec.n.rej_mac == 2);
    // A forged status between costs nothing either; the genuine authenticator finds its status.
    struct can_frame s3 = status(1, VF_CAN_ARM_FAILED, 5);
    CHECK(rx(&x, s3, 30 * MS, &st, &err) == 0 && x.sec.npending == 2);
    CHECK(rx(&x, a2, 30 * MS, &st, &err) == 1 && st.state == VF_CAN_ARM_DONE && x.sec.n.auth_ok == 2);
    CHECK(x.sec.npending == 1);  // s3, newer than s2, waits for an authenticator of its own
    CHECK(rx(&x, a2, 30 * MS, &st, &err) == 0 && x.sec.n.rej_mac == 3);  // s2's, not s3's
    (void)poll_at(&x, 30 * MS + VF_CAN_AUTH_WAIT_MS * MS, -1, tx, &st, &rep);
    CHECK(x.sec.n.rej_unauth == 1 && x.sec.npending == 0);
    // Outside the freshness window: stale (3 s old) and from the future (3 s ahead), right MACs.
    CHECK(vf_can_auth_encode(&key, &s2, REAL0 - 3000 * MS, &bad) == 0);
    CHECK(rx_pair(&x, s2, &bad, 140 * MS, &st, &err) == 0 && x.sec.n.rej_fresh == 1);
    CHECK(vf_can_auth_encode(&key, &s2, REAL0 + 3100 * MS, &bad) == 0);
    CHECK(rx_pair(&x, s2, &bad, 140 * MS, &st, &err) == 0 && x.sec.n.rej_fresh == 2 && x.sec.npending == 0);
    // Unauthenticated: a status whose authenticator never comes, an authenticator with no status,
    // more statuses held than VF_CAN_SECOC_PENDING (the oldest goes).
    CHECK(rx(&x, s2, 150 * MS, &st, &err) == 0);
    (void)poll_at(&x, 150 * MS + VF_CAN_AUTH_WAIT_MS * MS, -1, tx, &st, &rep);
    CHECK(x.sec.n.rej_unauth == 2);
    CHECK(rx(&x, a2, 260 * MS, &st, &err) == 0 && x.sec.n.rej_unauth == 3);
    for (int i = 0; i <= VF_CAN_SECOC_PENDING; i++) CHECK(rx(&x, s2, 270 * MS, &st, &err) == 0);
    CHECK(x.sec.n.rej_unauth == 4 && x.sec.npending == VF_CAN_SECOC_PENDING);
    (void)poll_at(&x, 270 * MS + VF_CAN_AUTH_WAIT_MS * MS, -1, tx, &st, &rep);
    CHECK(x.sec.n.rej_unauth == 4 + VF_CAN_SECOC_PENDING);
    // A genuine pair after all that; the old one replayed is refused.
    struct can_frame s4 = status(2, VF_CAN_ARM_BUSY, 0), a4;
    CHECK(vf_can_secoc_tx(&arm, &s4, REAL0 + 380 * MS, &a4) == 0);
    CHECK(rx_pair(&x, s4, &a4, 380 * MS, &st, &err) == 1 && st.seq == 2 && x.sec.n.auth_ok == 3);
    CHECK(rx_pair(&x, s2, &a2, 390 * MS, &st, &err) == 0 && x.sec.n.rej_replay == 2);
    CHECK(x.n.rx_status == 3);  // nothing else became a status
    // Without a key the status passes at once (protocol v1); its authenticator is a foreign ID.
    vf_can_exec y;
    vf_can_exec_init(&y, 0);
    CHECK(rx(&y, s1, 0, &st, &err) == 1 && rx(&y, a1, 0, &st, &err) == 0 && y.n.rej_id == 1);
}

// Issue 25, item 12: one unauthenticated frame between a genuine status and its authenticator
// (a forged status with the same ID) must not cost the genuine DONE.
static void test_forged_status_between_status_and_authenticator(void) {
    vfkKey key = test_key(3);
    vf_can_exec x;
    vf_can_secoc arm;
    keyed(&x, &arm, &key);
    vftStatus st;
    int err = 0;
    struct can_frame done = status(1, VF_CAN_ARM_DONE, 0), auth, forged = status(1, VF_CAN_ARM_FAILED, 5);
    CHECK(vf_can_secoc_tx(&arm, &done, REAL0 + 10 * MS, &auth) == 0);
    CHECK(rx(&x, done, 10 * MS, &st, &err) == 0);
    CHECK(rx(&x, forged, 10 * MS, &st, &err) == 0);  // the attacker's, no authenticator
    CHECK(rx(&x, auth, 10 * MS, &st, &err) == 1 && err == 0 && st.seq == 1 && st.state == VF_CAN_ARM_DONE);
    CHECK(x.sec.n.auth_ok == 1 && x.sec.n.rej_mac == 0);
}

// The arm's authenticated heartbeat (sender hb) with counter c at t.
static void rx_hb_keyed(vf_can_exec* x, vf_can_secoc* hb, uint8_t c, int64_t t) {
    struct can_frame f = arm_hb(c), a;
    vftStatus st;
    int err = 0;
    CHECK(vf_can_secoc_tx(hb, &f, REAL0 + t, &a) == 0);
    (void)rx_pair(x, f, &a, t, &st, &err);
}

static void test_authenticated_commands(void) {
    vfkKey key = test_key(7);
    vf_can_exec x;
    vf_can_secoc arm, arm_hb_tx;  // the arm's receiver, its heartbeat's sender
    keyed(&x, &arm, &key);
    vf_can_secoc_init(&arm_hb_tx, &key, VF_CAN_ID_ARM_HEARTBEAT, REAL0);
    vftStatus st;
    int rep = 0;
    vftCmd cmd = {.utime = 1, .seq = 1, .action = 3, .timeout_ms = 30000, .name = "place_block"};
    struct can_frame f, a, out, tx[VF_CAN_EXEC_MAX_TX];
    rx_hb_keyed(&x, &arm_hb_tx, 1, 0);
    CHECK(x.arm_alive);
    CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f, NULL) == -VF_CAN_E_ARG);  // no room for the authenticator
    CHECK(vf_can_exec_cmd(&x, &cmd, 10 * MS, &f, &a) == 2 && a.can_id == VF_CAN_ID_ARM_CMD_AUTH);
    CHECK(vf_can_secoc_rx(&arm, &f, 10 * MS, REAL0 + 10 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&arm, &a, 10 * MS, REAL0 + 10 * MS, &out) == 1 && memcmp(&out, &f, sizeof f) == 0);
    // The repeat: the same command with a new authenticator, which the arm accepts; the first one
    // replayed is refused.
    rx_hb_keyed(&x, &arm_hb_tx, 2, 150 * MS);
    int n = poll_at(&x, 10 * MS + VF_CAN_CMD_RETRY_MS * MS, -1, tx, &st, &rep);
    int k = -1;
    for (int i = 0; i < n; i++)
        if (tx[i].can_id == VF_CAN_ID_ARM_CMD) k = i;
    CHECK(k >= 0 && k + 1 < n && memcmp(&tx[k], &f, sizeof f) == 0);
    CHECK(k >= 0 && k + 1 < n && tx[k + 1].can_id == VF_CAN_ID_ARM_CMD_AUTH && memcmp(&tx[k + 1], &a, sizeof a) != 0);
    if (k >= 0 && k + 1 < n) {
        CHECK(vf_can_secoc_rx(&arm, &tx[k], 210 * MS, REAL0 + 210 * MS, &out) == 0);
        CHECK(vf_can_secoc_rx(&arm, &tx[k + 1], 210 * MS, REAL0 + 210 * MS, &out) == 1);
    }
    CHECK(vf_can_secoc_rx(&arm, &f, 220 * MS, REAL0 + 220 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&arm, &a, 220 * MS, REAL0 + 220 * MS, &out) == -VF_CAN_E_REPLAY);
    CHECK(arm.n.auth_ok == 2 && arm.n.rej_replay == 1 && x.sec.n.tx_auth == 2);
}

// A restarted sender continues above every freshness value it sent (the FV is wall-clock based);
// a restarted receiver accepts nothing sent before it started.
static void test_restart(void) {
    vfkKey key = test_key(9);
    vf_can_secoc tx1, tx2, rx1, rx2;
    struct can_frame p = status(4, VF_CAN_ARM_DONE, 0), a_old, a_new, out;
    vf_can_secoc_init(&tx1, &key, VF_CAN_ID_ARM_STATUS, REAL0);
    vf_can_secoc_init(&rx1, &key, VF_CAN_ID_ARM_STATUS, REAL0);
    CHECK(vf_can_secoc_tx(&tx1, &p, REAL0 + 5 * MS, &a_old) == 0);
    CHECK(vf_can_secoc_rx(&rx1, &p, 0, REAL0 + 5 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&rx1, &a_old, 0, REAL0 + 5 * MS, &out) == 1);
    vf_can_secoc_init(&tx2, &key, VF_CAN_ID_ARM_STATUS, REAL0 + 500 * MS);  // the sender restarts
    CHECK(vf_can_secoc_tx(&tx2, &p, REAL0 + 500 * MS, &a_new) == 0);
    CHECK(vf_can_secoc_rx(&rx1, &p, 0, REAL0 + 500 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&rx1, &a_new, 0, REAL0 + 500 * MS, &out) == 1);
    vf_can_secoc_init(&rx2, &key, VF_CAN_ID_ARM_STATUS, REAL0 + 600 * MS);  // the receiver restarts
    CHECK(vf_can_secoc_rx(&rx2, &p, 0, REAL0 + 600 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&rx2, &a_new, 0, REAL0 + 600 * MS, &out) == -VF_CAN_E_REPLAY);
    CHECK(vf_can_secoc_rx(&rx2, &p, 0, REAL0 + 600 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&rx2, &a_old, 0, REAL0 + 600 * MS, &out) == -VF_CAN_E_REPLAY);
    CHECK(vf_can_secoc_tx(&tx2, &p, REAL0 + 601 * MS, &a_new) == 0);
    CHECK(vf_can_secoc_rx(&rx2, &p, 0, REAL0 + 601 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&rx2, &a_new, 0, REAL0 + 601 * MS, &out) == 1);
}

// Issue 25, item 1: after FAULT no command frame goes out any more (not even the repeat of the
// unanswered open command); an ARM_CANCEL for it does, at once, repeated until the arm reports the
// seq not BUSY; later commands are refused.
static int count_id(const struct can_frame* tx, int n, canid_t id) {
    int k = 0;
    for (int i = 0; i < n; i++) k += tx[i].can_id == id;  // <= VF_CAN_EXEC_MAX_TX
    return k;
}

static void test_fault_cancels_the_open_command(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    vftCmd cmd = {.seq = 3, .action = 3, .timeout_ms = 100, .session = 77};
    struct can_frame f, tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int err = 0, rep = 0, cmds = 0, cancels = 0;
    (void)rx(&x, arm_hb(0), 0, &st, &err);
    CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f, NULL) == 1);
    // The action's timeout (100 ms) passes without any status: the executor says FAULT in its
    // next heartbeat; from then on the CAN layer sends no command frame.
    uint8_t hbc = 1;
    for (int64_t t = 150 * MS; t < 3000 * MS; t += 50 * MS) {  // 57 polls
        (void)rx(&x, arm_hb(hbc++), t, &st, &err);             // the arm stays alive
        int n = poll_at(&x, t, 4, tx, &st, &rep);
        cmds += count_id(tx, n, VF_CAN_ID_ARM_CMD);
        for (int i = 0; i < n; i++) {
            vf_can_arm_cancel c;
            if (tx[i].can_id != VF_CAN_ID_ARM_CANCEL) continue;
            CHECK(vf_can_decode_arm_cancel(&tx[i], &c) == 0 && c.seq == 3 && c.session == TAG);
            if (cancels == 0) CHECK(t == 150 * MS);  // at once, with the first FAULT heartbeat
            cancels++;
        }
    }
    CHECK(cmds == 0);
    CHECK(cancels == 1 + VF_CAN_CMD_RETRIES && x.n.tx_cancel == cancels);  // no report: repeated
    CHECK(vf_can_exec_cmd(&x, &cmd, 3000 * MS, &f, NULL) == -VF_CAN_E_STATE);
    // The transport's cancel() path: idempotent, stops repeating once the arm says it stopped.
    vf_can_exec y;
    vf_can_exec_init(&y, 0);
    int ntx = -1;
    (void)rx(&y, arm_hb(0), 0, &st, &err);
    cmd.seq = 1;
    CHECK(vf_can_exec_cmd(&y, &cmd, 0, &f, NULL) == 1);
    CHECK(rx(&y, status(1, VF_CAN_ARM_BUSY, 0), 10 * MS, &st, &err) == 1);
    vf_can_exec_cancel(&y, 20 * MS, tx, &ntx);
    CHECK(ntx == 1 && tx[0].can_id == VF_CAN_ID_ARM_CANCEL);
    vf_can_exec_cancel(&y, 21 * MS, tx, &ntx);
    CHECK(ntx == 0);
    CHECK(rx(&y, status(1, VF_CAN_ARM_BUSY, 0), 30 * MS, &st, &err) == 1 && y.cancel_open);  // still BUSY
    CHECK(rx(&y, status(1, VF_CAN_ARM_FAILED, 5), 40 * MS, &st, &err) == 1 && !y.cancel_open);
    cancels = 0;
    for (int64_t t = 50 * MS; t < 1000 * MS; t += 50 * MS) {  // 19 polls
        (void)rx(&y, arm_hb(hbc++), t, &st, &err);
        int n = poll_at(&y, t, 4, tx, &st, &rep);
        cancels += count_id(tx, n, VF_CAN_ID_ARM_CANCEL);
        CHECK(count_id(tx, n, VF_CAN_ID_ARM_CMD) == 0);
    }
    CHECK(cancels == 0);
    // A FAULT after DONE: nothing runs, nothing to cancel; commands are refused all the same.
    vf_can_exec z;
    vf_can_exec_init(&z, 0);
    (void)rx(&z, arm_hb(0), 0, &st, &err);
    CHECK(vf_can_exec_cmd(&z, &cmd, 0, &f, NULL) == 1);
    CHECK(rx(&z, status(1, VF_CAN_ARM_DONE, 0), 10 * MS, &st, &err) == 1);
    CHECK(poll_at(&z, 20 * MS, 4, tx, &st, &rep) >= 0 && z.n.tx_cancel == 0 && z.faulted);
    cmd.seq = 2;
    CHECK(vf_can_exec_cmd(&z, &cmd, 30 * MS, &f, NULL) == -VF_CAN_E_STATE);
}

// With a key the cancel goes with an authenticator the arm's receiver accepts.
static void test_cancel_is_authenticated(void) {
    vfkKey key = test_key(5);
    vf_can_exec x;
    vf_can_secoc arm_cmd, arm_cancel, arm_hb_tx;
    keyed(&x, &arm_cmd, &key);
    vf_can_secoc_init(&arm_cancel, &key, VF_CAN_ID_ARM_CANCEL, REAL0);
    vf_can_secoc_init(&arm_hb_tx, &key, VF_CAN_ID_EXEC_HEARTBEAT, REAL0);
    vftStatus st;
    int err = 0, ntx = 0;
    struct can_frame hb = arm_hb(0), hba, f, a, out, tx[VF_CAN_EXEC_MAX_TX];
    CHECK(vf_can_secoc_tx(&arm_hb_tx, &hb, REAL0 + 1 * MS, &hba) == 0);
    CHECK(rx_pair(&x, hb, &hba, 1 * MS, &st, &err) == 1 && x.arm_alive);
    vftCmd cmd = {.seq = 1, .action = 2, .timeout_ms = 500, .session = 5};
    CHECK(vf_can_exec_cmd(&x, &cmd, 2 * MS, &f, &a) == 2);
    vf_can_exec_cancel(&x, 3 * MS, tx, &ntx);
    CHECK(ntx == 2 && tx[0].can_id == VF_CAN_ID_ARM_CANCEL && tx[1].can_id == VF_CAN_ID_ARM_CANCEL_AUTH);
    CHECK(vf_can_secoc_rx(&arm_cancel, &tx[0], 3 * MS, REAL0 + 3 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&arm_cancel, &tx[1], 3 * MS, REAL0 + 3 * MS, &out) == 1);
}

// Issue 25, item 2: the session tag. The executor's tag is the one after the arm's (so never its
// predecessor's); a status with another tag is another session's: session 0, it answers nothing.
static void test_sessions(void) {
    vf_can_exec x;
    vf_can_exec_init(&x, 0);
    vftCmd cmd = {.seq = 1, .action = 1, .timeout_ms = 20000, .session = 1234};
    struct can_frame f, tx[VF_CAN_EXEC_MAX_TX];
    vftStatus st;
    int err = 0, rep = 0;
    (void)rx(&x, arm_hb_of(0, 7), 0, &st, &err);  // the arm serves tag 7 (the predecessor)
    CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f, NULL) == 1 && f.data[7] == 8 && x.tag == 8);
    // The predecessor's DONE of its own seq 1 (same seq, stamped now): not this session's.
    CHECK(rx(&x, status_of(1, VF_CAN_ARM_DONE, 0, 7), 10 * MS, &st, &err) == 1 && st.session == 0);
    CHECK(rx(&x, status_of(1, VF_CAN_ARM_DONE, 0, VF_CAN_SESSION_NONE), 20 * MS, &st, &err) == 1 && st.session == 0);
    CHECK(x.cmd_open && !x.cmd_answered && x.n.rx_other == 2);
    (void)rx(&x, arm_hb_of(1, 7), 150 * MS, &st, &err);
    int n = poll_at(&x, 210 * MS, 1, tx, &st, &rep);
    CHECK(count_id(tx, n, VF_CAN_ID_ARM_CMD) == 1);  // still unanswered: repeated
    CHECK(rx(&x, status_of(1, VF_CAN_ARM_BUSY, 0, 8), 220 * MS, &st, &err) == 1 && st.session == 1234);
    CHECK(rx(&x, status_of(1, VF_CAN_ARM_DONE, 0, 8), 230 * MS, &st, &err) == 1 && st.session == 1234);
    CHECK(!x.cmd_open);
    // The tag stays for the process; the arm's heartbeat naming it changes nothing.
    (void)rx(&x, arm_hb_of(2, 8), 240 * MS, &st, &err);
    cmd.seq = 2;
    CHECK(vf_can_exec_cmd(&x, &cmd, 250 * MS, &f, NULL) == 1 && f.data[7] == 8);
    // Wrap: after 255 comes 1, never 0 (a status's "no session").
    vf_can_exec y;
    vf_can_exec_init(&y, 0);
    (void)rx(&y, arm_hb_of(0, 255), 0, &st, &err);
    cmd.seq = 1;
    CHECK(vf_can_exec_cmd(&y, &cmd, 0, &f, NULL) == 1 && f.data[7] == 1);
    // Before our first command every status is another session's (or none).
    vf_can_exec z;
    vf_can_exec_init(&z, 0);
    CHECK(rx(&z, status_of(0, VF_CAN_ARM_IDLE, 0, 0), 0, &st, &err) == 1 && st.session == 0);
}

// Issue 25, item 14: with a key, the arm's heartbeat is a sign of life only with its genuine
// authenticator: forged heartbeats neither make an unheard arm alive nor hide a dead arm's silence.
// Ours go out with an authenticator the arm accepts.
static void test_heartbeats_authenticated(void) {
    vfkKey key = test_key(4), other = test_key(6);
    vf_can_exec x;
    vf_can_secoc arm;
    keyed(&x, &arm, &key);
    vf_can_secoc arm_hb_tx, arm_hb_rx;
    vf_can_secoc_init(&arm_hb_tx, &key, VF_CAN_ID_ARM_HEARTBEAT, REAL0);
    vf_can_secoc_init(&arm_hb_rx, &key, VF_CAN_ID_EXEC_HEARTBEAT, REAL0);
    vftStatus st;
    int err = 0, rep = 0, silences = 0;
    struct can_frame f, a, out, tx[VF_CAN_EXEC_MAX_TX];
    // Forged: no authenticator, another key's. Never alive: commands refused.
    for (uint8_t c = 0; c < 5; c++) {  // 5 heartbeats
        f = arm_hb(c);
        CHECK(vf_can_auth_encode(&other, &f, (uint64_t)(REAL0 + c * 100 * MS), &a) == 0);
        CHECK(rx(&x, f, c * 100 * MS, &st, &err) == 0);
        if (c % 2) CHECK(rx(&x, a, c * 100 * MS, &st, &err) == 0);
    }
    CHECK(!x.arm_heard && x.n.rx_heartbeat == 0 && x.sec_hb.n.rej_mac == 2);
    vftCmd cmd = {.seq = 1, .action = 1, .timeout_ms = 20000};
    CHECK(vf_can_exec_cmd(&x, &cmd, 500 * MS, &f, &a) == -VF_CAN_E_SILENT);
    // Genuine heartbeats: alive; then the arm dies and an attacker keeps sending heartbeats with
    // new counters (no authenticator): the silence is reported all the same, on time.
    int64_t t = 600 * MS;
    uint8_t c = 10;
    for (; t < 1200 * MS; t += 100 * MS, c++) {  // 6 genuine heartbeats
        f = arm_hb(c);
        CHECK(vf_can_secoc_tx(&arm_hb_tx, &f, REAL0 + t, &a) == 0);
        CHECK(rx_pair(&x, f, &a, t, &st, &err) == 1);  // no command yet: the arm's state (IDLE)
        (void)poll_at(&x, t, 1, tx, &st, &rep);
    }
    CHECK(x.arm_alive && x.n.rx_heartbeat == 6);
    int64_t last = t - 100 * MS, reported = 0;
    for (; t < 2500 * MS; t += 100 * MS, c++) {  // 13 forged heartbeats
        f = arm_hb(c);
        (void)rx(&x, f, t, &st, &err);
        (void)poll_at(&x, t, 1, tx, &st, &rep);
        if (rep) {
            silences++;
            reported = t;
        }
    }
    CHECK(silences == 1 && reported > last + VF_CAN_HEARTBEAT_TIMEOUT_MS * MS &&
          reported <= last + (VF_CAN_HEARTBEAT_TIMEOUT_MS + 100) * MS);
    CHECK(x.n.rx_heartbeat == 6 && !x.arm_alive);
    // Our heartbeats: each followed by its authenticator, which the arm's receiver accepts.
    vf_can_exec y;
    vf_can_secoc unused;
    keyed(&y, &unused, &key);
    int n = poll_at(&y, 10 * MS, 3, tx, &st, &rep);
    CHECK(n == 2 && tx[0].can_id == VF_CAN_ID_EXEC_HEARTBEAT && tx[1].can_id == VF_CAN_ID_EXEC_HEARTBEAT_AUTH);
    CHECK(vf_can_secoc_rx(&arm_hb_rx, &tx[0], 10 * MS, REAL0 + 10 * MS, &out) == 0);
    CHECK(vf_can_secoc_rx(&arm_hb_rx, &tx[1], 10 * MS, REAL0 + 10 * MS, &out) == 1);
}

// The arm's authenticated heartbeat with counter c, state and session tag at t: its PDU and
// authenticator into *f, *a.
static void hb_keyed(vf_can_secoc* hb, uint8_t c, uint8_t state, uint8_t session, int64_t t, struct can_frame* f,
                     struct can_frame* a) {
    vf_can_heartbeat m = {c, state, session};
    CHECK(vf_can_encode_arm_heartbeat(&m, f) == 0);
    CHECK(vf_can_secoc_tx(hb, f, REAL0 + t, a) == 0);
}

// Issue 25 follow-up (items 2, 3, 14): `vf-exec --can --wait-arm` waits for an arm report that
// says the arm is free, and over CAN the arm sends ARM_STATUS only in answer to a command. Before
// our first command, each new authenticated heartbeat is reported as the arm's status: seq 0,
// session 0 (no command of ours), BUSY while it says BUSY (a predecessor's command runs), else
// IDLE, stamped at reception. A forged, replayed or unauthenticated one reports nothing; from
// the first command on, heartbeats report nothing (ARM_STATUS does).
static void test_arm_state_from_heartbeat(void) {
    vfkKey key = test_key(8), other = test_key(9);
    vf_can_exec x;
    vf_can_secoc arm, arm_hb_tx;
    keyed(&x, &arm, &key);
    vf_can_secoc_init(&arm_hb_tx, &key, VF_CAN_ID_ARM_HEARTBEAT, REAL0);
    vftStatus st;
    int err = 0;
    struct can_frame f, a, forged;
    // The predecessor's command runs (tag 7): BUSY, no command of ours.
    hb_keyed(&arm_hb_tx, 1, VF_CAN_ARM_BUSY, 7, 100 * MS, &f, &a);
    CHECK(rx(&x, f, 100 * MS, &st, &err) == 0);  // held for its authenticator
    memset(&st, 0x55, sizeof st);
    err = 99;
    CHECK(rx(&x, a, 100 * MS, &st, &err) == 1 && err == 0);
    CHECK(st.seq == 0 && st.session == 0 && st.state == VFT_BUSY && st.error == 0 && st.reason[0] == '\0');
    CHECK(st.utime == 100 * MS + 1000000);  // at reception (rx(): real = t + 1 s)
    // A forger says IDLE: no authenticator, another key's, a replay of a genuine one. Nothing.
    vf_can_heartbeat idle = {2, VF_CAN_ARM_IDLE, 7};
    CHECK(vf_can_encode_arm_heartbeat(&idle, &forged) == 0);
    CHECK(rx(&x, forged, 200 * MS, &st, &err) == 0);
    struct can_frame fa;
    CHECK(vf_can_auth_encode(&other, &forged, (uint64_t)(REAL0 + 210 * MS), &fa) == 0);
    CHECK(rx(&x, fa, 210 * MS, &st, &err) == 0);
    CHECK(rx_pair(&x, forged, &fa, 220 * MS, &st, &err) == 0);
    CHECK(rx_pair(&x, f, &a, 230 * MS, &st, &err) == 0);  // the BUSY one replayed
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    int rep = 0;
    (void)poll_at(&x, 240 * MS + VF_CAN_AUTH_WAIT_MS * MS, -1, tx, &st, &rep);  // drop what waits
    CHECK(x.sec_hb.n.rej_mac >= 2 && x.sec_hb.n.rej_replay == 1);
    // The predecessor's command ends: its DONE in the heartbeat is IDLE here (seq 0: DONE of no
    // command of ours would be refused by the executor as ANOSEQ, and the arm is not moving).
    int64_t t = 300 * MS;
    hb_keyed(&arm_hb_tx, 3, VF_CAN_ARM_DONE, 7, t, &f, &a);
    CHECK(rx_pair(&x, f, &a, t, &st, &err) == 1 && err == 0);
    CHECK(st.seq == 0 && st.session == 0 && st.state == VFT_IDLE && st.utime == t + 1000000);
    hb_keyed(&arm_hb_tx, 4, VF_CAN_ARM_FAILED, 7, t + 100 * MS, &f, &a);
    CHECK(rx_pair(&x, f, &a, t + 100 * MS, &st, &err) == 1 && st.state == VFT_IDLE);
    hb_keyed(&arm_hb_tx, 5, VF_CAN_ARM_IDLE, 7, t + 200 * MS, &f, &a);
    CHECK(rx_pair(&x, f, &a, t + 200 * MS, &st, &err) == 1 && st.state == VFT_IDLE);
    // Our first command: from now on ARM_STATUS reports on it and heartbeats report nothing.
    vftCmd cmd = {.seq = 1, .action = 1, .timeout_ms = 20000, .session = 42};
    struct can_frame cf, ca;
    CHECK(vf_can_exec_cmd(&x, &cmd, t + 250 * MS, &cf, &ca) == 2);
    hb_keyed(&arm_hb_tx, 6, VF_CAN_ARM_BUSY, 8, t + 300 * MS, &f, &a);
    CHECK(rx_pair(&x, f, &a, t + 300 * MS, &st, &err) == 0 && x.arm_counter == 6);
    CHECK(x.n.rx_heartbeat == 5);
    // Without a key a heartbeat is reported too (as every status is then: unauthenticated).
    vf_can_exec y;
    vf_can_exec_init(&y, 0);
    CHECK(rx(&y, arm_hb_of(1, 7), 10 * MS, &st, &err) == 1 && st.seq == 0 && st.state == VFT_IDLE);
    CHECK(rx(&y, arm_hb_of(1, 7), 20 * MS, &st, &err) == 0 && y.n.hb_repeat == 1);  // a repeated counter: none
}

int main(void) {
    if (vfk_init() != 0) return 1;
    test_authenticated_status();
    test_forged_status_between_status_and_authenticator();
    test_fault_cancels_the_open_command();
    test_cancel_is_authenticated();
    test_sessions();
    test_heartbeats_authenticated();
    test_arm_state_from_heartbeat();
    test_authenticated_commands();
    test_restart();
    test_refused_until_heard_then_repeats();
    test_status_stops_repeats_and_done_closes();
    test_never_heard_is_not_a_silence();
    test_silence_with_command_open_reports_once();
    test_malformed_frames();
    test_heartbeats();
    printf("can_exec_test: %d checks, %s\n", checks, failures ? "FAIL" : "PASS");
    return failures ? 1 : 0;
}
