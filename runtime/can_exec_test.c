// can_exec_test: unit tests of the executor's CAN protocol rules (can_exec.h) on the host, with a
// simulated clock; built with ASan/UBSan by `make can-host`, run by tests/test_can_exec.py.
// Prints one line per failed check and "can_exec_test: PASS" (exit 0) or "FAIL" (exit 1).
#include <stdio.h>
#include <string.h>

#include "can_exec.h"
#include "can_proto.h"

#define MS 1000  // us per ms

static int failures, checks;

#define CHECK(cond)                                                        \
  do {                                                                     \
    checks++;                                                              \
    if (!(cond)) {                                                         \
      failures++;                                                          \
      printf("can_exec_test:%d: FAIL: %s\n", __LINE__, #cond);             \
    }                                                                      \
  } while (0)

static struct can_frame arm_hb(uint8_t counter) {
  struct can_frame f;
  vf_can_heartbeat hb = {counter, VF_CAN_ARM_IDLE};
  (void)vf_can_encode_arm_heartbeat(&hb, &f);
  return f;
}

static struct can_frame status(uint32_t seq, uint8_t state, uint8_t error) {
  struct can_frame f;
  vf_can_arm_status s = {seq, state, error};
  (void)vf_can_encode_arm_status(&s, &f);
  return f;
}

static int rx(vf_can_exec *x, struct can_frame f, int64_t t, vftStatus *st, int *err) {
  return vf_can_exec_rx(x, &f, t, t + 1000000, st, err);
}

// Poll at t; returns the number of frames, copies them to tx; *rep set to the silence flag.
static int poll_at(vf_can_exec *x, int64_t t, int mode, struct can_frame tx[VF_CAN_EXEC_MAX_TX],
                   vftStatus *st, int *rep) {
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
  CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f) == -VF_CAN_E_SILENT);  // never heard
  CHECK(x.n.refused == 1);
  CHECK(rx(&x, arm_hb(7), 10 * MS, &st, &err) == 0 && x.arm_alive);
  CHECK(vf_can_exec_cmd(&x, &cmd, 20 * MS, &f) == 0);
  CHECK(f.can_id == VF_CAN_ID_ARM_CMD && f.can_dlc == 8);
  CHECK(memcmp(f.data, "\x01\x00\x00\x00\x03\x30\x75\x00", 8) == 0);
  vftCmd bad = cmd;
  bad.action = 0;
  CHECK(vf_can_exec_cmd(&x, &bad, 20 * MS, &f) == -VF_CAN_E_RANGE);
  bad = cmd;
  bad.seq = 0x100000000LL;
  CHECK(vf_can_exec_cmd(&x, &bad, 20 * MS, &f) == -VF_CAN_E_RANGE);
  bad = cmd;
  bad.timeout_ms = 70000;
  CHECK(vf_can_exec_cmd(&x, &bad, 20 * MS, &f) == -VF_CAN_E_RANGE);
  // No status: repeated unchanged after VF_CAN_CMD_RETRY_MS, VF_CAN_CMD_RETRIES times at most.
  int repeats = 0;
  uint8_t hbc = 8;
  for (int64_t t = 30 * MS; t < 2000 * MS; t += 50 * MS) {  // 40 polls
    (void)rx(&x, arm_hb(hbc++), t, &st, &err);  // the arm stays alive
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
  CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f) == 0);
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
  CHECK(vf_can_exec_cmd(&x, &cmd, 710 * MS, &f) == -VF_CAN_E_SILENT);
  // The arm comes back: commands go again.
  (void)rx(&x, arm_hb(2), 800 * MS, &st, &err);
  CHECK(x.arm_alive && vf_can_exec_cmd(&x, &cmd, 810 * MS, &f) == 0);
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
  CHECK(vf_can_exec_cmd(&x, &cmd, 0, &f) == 0);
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
  f.can_dlc = 3;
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

int main(void) {
  test_refused_until_heard_then_repeats();
  test_status_stops_repeats_and_done_closes();
  test_never_heard_is_not_a_silence();
  test_silence_with_command_open_reports_once();
  test_malformed_frames();
  test_heartbeats();
  printf("can_exec_test: %d checks, %s\n", checks, failures ? "FAIL" : "PASS");
  return failures ? 1 : 0;
}
