// can_codec: a line-oriented front end to can_proto.h, for tests that compare the C encoders and
// decoders with cantools' reading of can/verifsa.dbc (tests/test_can_proto.py).
//
// stdin, one request per line (numbers decimal, ID hex, data hex without spaces):
//   E ARM_CMD <seq> <action> <timeout_ms> <session>   E ARM_STATUS <seq> <state> <error> <session>
//   E ARM_CANCEL <seq> <session>
//   E EXEC_HEARTBEAT <counter> <mode>          E ARM_HEARTBEAT <counter> <state> <session>
//   D <MESSAGE> <id-hex> <data-hex>            (decode with that message's decoder)
//   A <key-hex64> <fv> <id-hex> <data-hex>     (the authenticator frame of that PDU, can_secoc.h)
//   V <key-hex64> <last-fv> <real-us> <id-hex> <data-hex> <auth-id-hex> <auth-hex>
//                                              (check an authenticator: vf_can_auth_check)
// stdout, one answer per request line:
//   OK <id-hex> <dlc> <data-hex>   |   OK <MESSAGE> <field>=<value> ...   |   OK fv=<full FV>
//   |   ERR <code> <text>
// A number that does not fit the struct field's C type answers "ERR 1" (it never reaches the
// encoder truncated).
// Exit status: 0 when every line was understood (answers may be ERR), 2 on a malformed line.
#define _POSIX_C_SOURCE 200809L
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "can_proto.h"
#include "can_secoc.h"

#define LINE_MAX_LEN 256  // longest request line
#define HEX_MAX_LEN  (2 * CAN_MAX_DLEN)

static int print_frame(int rc, const struct can_frame* f) {
    if (rc < 0) return printf("ERR %d %s\n", -rc, vf_can_strerror(rc));
    printf("OK %03" PRIX32 " %u ", (uint32_t)f->can_id, (unsigned)f->can_dlc);
    for (int i = 0; i < f->can_dlc; i++) printf("%02X", f->data[i]);  // <= CAN_MAX_DLEN
    return printf("\n");
}

static int fits(long long v, long long max) { return v >= 0 && v <= max; }

static int encode(const char* msg, long long a, long long b, long long c, long long d, int n) {
    struct can_frame f;
    if (strcmp(msg, "ARM_CMD") == 0 && n == 4) {
        if (!fits(a, UINT32_MAX) || !fits(b, UINT8_MAX) || !fits(c, UINT16_MAX) || !fits(d, UINT8_MAX))
            return print_frame(-VF_CAN_E_ARG, &f);
        vf_can_arm_cmd m = {(uint32_t)a, (uint8_t)b, (uint16_t)c, (uint8_t)d};
        return print_frame(vf_can_encode_arm_cmd(&m, &f), &f);
    }
    if (strcmp(msg, "ARM_STATUS") == 0 && n == 4) {
        if (!fits(a, UINT32_MAX) || !fits(b, UINT8_MAX) || !fits(c, UINT8_MAX) || !fits(d, UINT8_MAX))
            return print_frame(-VF_CAN_E_ARG, &f);
        vf_can_arm_status m = {(uint32_t)a, (uint8_t)b, (uint8_t)c, (uint8_t)d};
        return print_frame(vf_can_encode_arm_status(&m, &f), &f);
    }
    if (strcmp(msg, "ARM_CANCEL") == 0 && n == 2) {
        if (!fits(a, UINT32_MAX) || !fits(b, UINT8_MAX)) return print_frame(-VF_CAN_E_ARG, &f);
        vf_can_arm_cancel m = {(uint32_t)a, (uint8_t)b};
        return print_frame(vf_can_encode_arm_cancel(&m, &f), &f);
    }
    if (strcmp(msg, "EXEC_HEARTBEAT") == 0 && n == 2) {
        if (!fits(a, UINT8_MAX) || !fits(b, UINT8_MAX)) return print_frame(-VF_CAN_E_ARG, &f);
        vf_can_heartbeat m = {(uint8_t)a, (uint8_t)b, 0};
        return print_frame(vf_can_encode_exec_heartbeat(&m, &f), &f);
    }
    if (strcmp(msg, "ARM_HEARTBEAT") == 0 && n == 3) {
        if (!fits(a, UINT8_MAX) || !fits(b, UINT8_MAX) || !fits(c, UINT8_MAX)) return print_frame(-VF_CAN_E_ARG, &f);
        vf_can_heartbeat m = {(uint8_t)a, (uint8_t)b, (uint8_t)c};
        return print_frame(vf_can_encode_arm_heartbeat(&m, &f), &f);
    }
    return -1;
}

// Parse "<id-hex>" and "<data-hex>" into f. Returns 0, or -1 when malformed.
static int parse_frame(const char* id, const char* hex, struct can_frame* f) {
    memset(f, 0, sizeof *f);
    char* end = NULL;
    unsigned long v = strtoul(id, &end, 16);
    size_t len = strlen(hex);
    if (*end != '\0' || v > UINT32_MAX || len % 2 != 0 || len > HEX_MAX_LEN) return -1;
    f->can_id = (canid_t)v;
    f->can_dlc = (uint8_t)(len / 2);
    for (size_t i = 0; i < len / 2; i++) {  // <= CAN_MAX_DLEN
        char byte[3] = {hex[2 * i], hex[2 * i + 1], '\0'};
        f->data[i] = (uint8_t)strtoul(byte, &end, 16);
        if (*end != '\0') return -1;
    }
    return 0;
}

static int parse_key(const char* hex, vfkKey* k) {
    memset(k, 0, sizeof *k);
    if (strlen(hex) != 2 * VFK_KEY_BYTES) return -1;
    for (int i = 0; i < VFK_KEY_BYTES; i++) {  // 32 bytes
        char byte[3] = {hex[2 * i], hex[2 * i + 1], '\0'}, *end = NULL;
        k->k[i] = (uint8_t)strtoul(byte, &end, 16);
        if (*end != '\0') return -1;
    }
    k->loaded = 1;
    return 0;
}

static int authenticate(const char* line) {
    char key[80], id[16], hex[24];
    unsigned long long fv = 0;
    vfkKey k;
    struct can_frame f, a;
    if (sscanf(line, "%*s %79s %llu %15s %23s", key, &fv, id, hex) != 4 || parse_key(key, &k) < 0 ||
        parse_frame(id, hex, &f) < 0)
        return -1;
    return print_frame(vf_can_auth_encode(&k, &f, (uint64_t)fv, &a), &a);
}

static int verify(const char* line) {
    char key[80], id[16], hex[24], aid[16], ahex[24];
    unsigned long long last = 0;
    long long real = 0;
    vfkKey k;
    struct can_frame f, a;
    if (sscanf(line, "%*s %79s %llu %lld %15s %23s %15s %23s", key, &last, &real, id, hex, aid, ahex) != 7 ||
        parse_key(key, &k) < 0 || parse_frame(id, hex, &f) < 0 || parse_frame(aid, ahex, &a) < 0)
        return -1;
    uint64_t fv = 0;
    int rc = vf_can_auth_check(&k, &f, &a, (uint64_t)last, (int64_t)real, &fv);
    if (rc < 0) return printf("ERR %d %s\n", -rc, vf_can_strerror(rc));
    return printf("OK fv=%" PRIu64 "\n", fv);
}

static int decode(const char* msg, const char* id, const char* hex) {
    struct can_frame f;
    if (parse_frame(id, hex, &f) < 0) return -1;
    int rc;
    if (strcmp(msg, "ARM_CMD") == 0) {
        vf_can_arm_cmd m;
        rc = vf_can_decode_arm_cmd(&f, &m);
        if (rc == 0)
            return printf("OK ARM_CMD seq=%" PRIu32 " action=%u timeout=%u session=%u\n", m.seq, (unsigned)m.action,
                          (unsigned)m.timeout_ms, (unsigned)m.session);
    } else if (strcmp(msg, "ARM_STATUS") == 0) {
        vf_can_arm_status m;
        rc = vf_can_decode_arm_status(&f, &m);
        if (rc == 0)
            return printf("OK ARM_STATUS seq=%" PRIu32 " state=%u error=%u session=%u\n", m.seq, (unsigned)m.state,
                          (unsigned)m.error, (unsigned)m.session);
    } else if (strcmp(msg, "ARM_CANCEL") == 0) {
        vf_can_arm_cancel m;
        rc = vf_can_decode_arm_cancel(&f, &m);
        if (rc == 0) return printf("OK ARM_CANCEL seq=%" PRIu32 " session=%u\n", m.seq, (unsigned)m.session);
    } else if (strcmp(msg, "EXEC_HEARTBEAT") == 0) {
        vf_can_heartbeat m;
        rc = vf_can_decode_exec_heartbeat(&f, &m);
        if (rc == 0) return printf("OK %s counter=%u mode=%u\n", msg, (unsigned)m.counter, (unsigned)m.state);
    } else if (strcmp(msg, "ARM_HEARTBEAT") == 0) {
        vf_can_heartbeat m;
        rc = vf_can_decode_arm_heartbeat(&f, &m);
        if (rc == 0)
            return printf("OK %s counter=%u state=%u session=%u\n", msg, (unsigned)m.counter, (unsigned)m.state,
                          (unsigned)m.session);
    } else {
        return -1;
    }
    return printf("ERR %d %s\n", -rc, vf_can_strerror(rc));
}

int main(void) {
    char line[LINE_MAX_LEN];
    while (fgets(line, sizeof line, stdin) != NULL) {
        char op[8], msg[32], x[32], y[32];
        long long a = 0, b = 0, c = 0, d = 0;
        int rc = -1;
        if (sscanf(line, "%7s", op) != 1) continue;
        if (strcmp(op, "E") == 0) {
            int n = sscanf(line, "%*s %31s %lld %lld %lld %lld", msg, &a, &b, &c, &d);
            if (n >= 3) rc = encode(msg, a, b, c, d, n - 1);
        } else if (strcmp(op, "A") == 0) {
            rc = authenticate(line);
        } else if (strcmp(op, "V") == 0) {
            rc = verify(line);
        } else if (strcmp(op, "D") == 0) {
            if (sscanf(line, "%*s %31s %31s %31s", msg, x, y) == 3)
                rc = decode(msg, x, y);
            else if (sscanf(line, "%*s %31s %31s", msg, x) == 2)
                rc = decode(msg, x, "");
        }
        if (rc < 0) {
            fprintf(stderr, "can_codec: malformed line: %s", line);
            return 2;
        }
        if (fflush(stdout) != 0) {
            perror("can_codec: stdout");
            return 2;
        }
    }
    return 0;
}
