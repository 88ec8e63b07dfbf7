// can_selftest IFACE: checks can_sock.h and can_proto.h against a real kernel CAN stack
// (run in the qemu guest on vcan0 by tools/qemu/tests/smoke.sh, with candump listening).
//
// 1. a missing interface is refused with -VF_CAN_E_IFACE;
// 2. an empty socket answers -VF_CAN_E_AGAIN at once (non-blocking);
// 3. the kernel filter passes only the given standard IDs: of 0x123, 0x110 with the EFF flag,
//    0x110 as a remote frame, 0x110 with DLC 7, and a valid ARM_CMD, only the last two arrive,
//    and the decoder refuses the DLC-7 one with -VF_CAN_E_LEN;
// 4. a valid ARM_CMD then ARM_STATUS round trip decodes to what was sent.
// Prints one line per check and "selftest: PASS" last; exit status 0 only then, 1 otherwise.
#define _DEFAULT_SOURCE
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>

#include "can_proto.h"
#include "can_sock.h"

#define WAIT_MS 1000  // longest wait for one expected frame

static int failures;

static void check(int ok, const char* what) {
    printf("selftest: %s: %s\n", ok ? "ok" : "FAIL", what);
    if (!ok) failures++;
}

// Wait for one frame on fd (up to WAIT_MS). Returns 0, -VF_CAN_E_AGAIN on timeout, or an error.
static int recv_wait(int fd, struct can_frame* f) {
    struct pollfd p = {.fd = fd, .events = POLLIN};
    int n = poll(&p, 1, WAIT_MS);
    if (n < 0) return -VF_CAN_E_SYS;
    if (n == 0) return -VF_CAN_E_AGAIN;
    return vf_can_sock_recv(fd, f, NULL);
}

int main(int argc, char** argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: can_selftest IFACE\n");
        return 2;
    }
    const char* iface = argv[1];
    check(vf_can_sock_open("vfnosuch0", NULL, 0) == -VF_CAN_E_IFACE, "missing interface refused");

    const canid_t arm_ids[] = {VF_CAN_ID_ARM_CMD, VF_CAN_ID_EXEC_HEARTBEAT};
    const canid_t exec_ids[] = {VF_CAN_ID_ARM_STATUS, VF_CAN_ID_ARM_HEARTBEAT};
    int arm = vf_can_sock_open(iface, arm_ids, 2);
    int exec = vf_can_sock_open(iface, exec_ids, 2);
    if (arm < 0 || exec < 0) {
        fprintf(stderr, "can_selftest: open %s: %s (%s)\n", iface, vf_can_strerror(arm < 0 ? arm : exec),
                strerror(errno));
        return 1;
    }
    struct can_frame f;
    check(vf_can_sock_recv(arm, &f, NULL) == -VF_CAN_E_AGAIN, "empty socket does not block");

    vf_can_arm_cmd cmd = {.seq = 1, .action = 3, .timeout_ms = 30000, .session = 1};
    struct can_frame good, other, eff, rtr, shortf;
    check(vf_can_encode_arm_cmd(&cmd, &good) == 0, "encode ARM_CMD");
    other = good;
    other.can_id = 0x123;
    eff = good;
    eff.can_id = VF_CAN_ID_ARM_CMD | CAN_EFF_FLAG;
    rtr = good;
    rtr.can_id = VF_CAN_ID_ARM_CMD | CAN_RTR_FLAG;
    shortf = good;
    shortf.can_dlc = 7;
    const struct can_frame* burst[] = {&other, &eff, &rtr, &shortf, &good};
    for (size_t i = 0; i < sizeof burst / sizeof burst[0]; i++)  // 5 frames
        check(vf_can_sock_send(exec, burst[i]) == 0, "send frame");

    vf_can_arm_cmd got;
    check(recv_wait(arm, &f) == 0 && f.can_id == VF_CAN_ID_ARM_CMD && f.can_dlc == 7 &&
              vf_can_decode_arm_cmd(&f, &got) == -VF_CAN_E_LEN,
          "kernel filter passes ID 0x110 DLC 7; decoder refuses it (wrong length)");
    check(recv_wait(arm, &f) == 0 && vf_can_decode_arm_cmd(&f, &got) == 0 && got.seq == 1 && got.action == 3 &&
              got.timeout_ms == 30000,
          "valid ARM_CMD received and decoded");
    check(vf_can_sock_recv(arm, &f, NULL) == -VF_CAN_E_AGAIN,
          "0x123, extended-ID and remote frames filtered out by the kernel");
    check(vf_can_sock_recv(exec, &f, NULL) == -VF_CAN_E_AGAIN, "own frames not looped back");

    vf_can_arm_status st = {.seq = 1, .state = VF_CAN_ARM_DONE, .error = 0, .session = 1}, st2;
    check(vf_can_encode_arm_status(&st, &f) == 0 && vf_can_sock_send(arm, &f) == 0, "send ARM_STATUS");
    check(recv_wait(exec, &f) == 0 && vf_can_decode_arm_status(&f, &st2) == 0 && st2.seq == 1 &&
              st2.state == VF_CAN_ARM_DONE,
          "ARM_STATUS received and decoded");

    check(vf_can_sock_close(arm) == 0 && vf_can_sock_close(exec) == 0, "close");
    printf("selftest: %s\n", failures ? "FAIL" : "PASS");
    return failures ? 1 : 0;
}
