// can_transport: the SocketCAN actuator backend "can" of transport.h (vft_can), chosen with
// vf-exec --can IFACE. A raw AF_CAN socket filtered to ARM_STATUS and ARM_HEARTBEAT
// (can_sock.h), the protocol rules of can_exec.h, every syscall checked, never blocking after
// open() (which waits up to CAN_OPEN_WAIT_MS for the arm's first heartbeat).
// One link per process (static state). docs/can.md describes the protocol and its rules.
#define _DEFAULT_SOURCE
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>

#include "can_exec.h"
#include "can_proto.h"
#include "can_secoc.h"
#include "can_sock.h"
#include "transport.h"
#include "vf_key.h"

#define CAN_IFACE_DEFAULT "can0"  // --can without an interface is not possible; --transport can
#define CAN_HANDLE_MAX_RX 64      // frames read per handle() call (the rest on the next one)
#define CAN_OPEN_WAIT_MS  1000    // open() waits this long for the arm's first heartbeat
#define CAN_OPEN_MAX_RX   256     // frames looked at while waiting (heartbeats, stray frames)

static struct {
    int fd;                 // the socket, -1 when closed
    vf_can_exec x;          // protocol state
    vftStatusFn on_status;  // the executor's callback
    void* user;
    int verbose;
    const char* iface;
    int64_t tx_dropped;  // heartbeats or repeats not sent: transmit queue full
    vfkKey key;          // --key: the deployment key (loaded: frames are authenticated)
    int8_t hb_said;      // the arm state last logged from its heartbeat (-1: none yet)
} S = {.fd = -1, .hb_said = -1};

static int64_t mono(void) { return vf_can_mono_us(); }

static void log_frame(const char* dir, const struct can_frame* f) {
    if (S.verbose < 2) return;
    fprintf(stderr, "can %s %03X#", dir, (unsigned)f->can_id);
    for (int i = 0; i < f->can_dlc && i < CAN_MAX_DLEN; i++) fprintf(stderr, "%02X", f->data[i]);
    fprintf(stderr, "\n");
}

// Send what the protocol says is due now; report the arm's silence (-VFT_ESILENT). Returns the
// number of reports delivered (0 or 1), or -VFT_EIO (errno set) when the socket fails.
static int service(int mode) {
    int64_t now = mono();
    if (now < 0) return -VFT_EIO;
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    int ntx = 0;
    int silent = vf_can_exec_poll(&S.x, now, mode, tx, &ntx);
    for (int i = 0; i < ntx; i++) {  // <= VF_CAN_EXEC_MAX_TX
        int rc = vf_can_sock_send(S.fd, &tx[i]);
        if (rc == -VF_CAN_E_AGAIN) {
            S.tx_dropped++;  // queue full: the next period sends a fresh heartbeat / repeat
            continue;
        }
        if (rc < 0) return -VFT_EIO;
        log_frame("tx", &tx[i]);
    }
    if (silent) {
        if (S.verbose >= 1)
            fprintf(stderr, "can: %s: arm silent (no new heartbeat for %d ms)%s\n", S.iface,
                    VF_CAN_HEARTBEAT_TIMEOUT_MS, S.x.cmd_seq ? "" : ", no command sent yet");
        S.on_status(S.user, NULL, -VFT_ESILENT);  // the executor declares FAULT
    }
    return silent;
}

// Start-up: wait up to CAN_OPEN_WAIT_MS for the arm's first heartbeat, sending ours, so that the
// executor's first decision does not meet an arm it has not heard yet (commands to it are
// refused: FAULT). Other frames are counted and dropped (no command was sent yet). Returns 1
// heard, 0 not heard (not an error: the arm may start later), -VFT_EIO.
static int wait_for_arm(void) {
    int64_t t0 = mono();
    if (t0 < 0) return -VFT_EIO;
    for (int i = 0; i < CAN_OPEN_MAX_RX && !S.x.arm_heard; i++) {  // bound: CAN_OPEN_MAX_RX
        int64_t now = mono();
        if (now < 0) return -VFT_EIO;
        int64_t left_ms = CAN_OPEN_WAIT_MS - (now - t0) / 1000;
        if (left_ms <= 0) break;
        if (service(-1) < 0) return -VFT_EIO;  // our heartbeat when due
        struct pollfd p = {.fd = S.fd, .events = POLLIN};
        int n = poll(&p, 1, (int)(left_ms < VF_CAN_HEARTBEAT_PERIOD_MS ? left_ms : VF_CAN_HEARTBEAT_PERIOD_MS));
        if (n < 0 && errno != EINTR) return -VFT_EIO;
        struct can_frame f;
        int64_t real = 0;
        int rc = vf_can_sock_recv(S.fd, &f, &real);
        if (rc == -VF_CAN_E_AGAIN || rc == -VF_CAN_E_LEN) continue;
        if (rc < 0) return -VFT_EIO;
        vftStatus st;
        int err = 0;
        (void)vf_can_exec_rx(&S.x, &f, mono(), real, &st, &err);  // before any command: dropped
    }
    if (S.verbose >= 1) {
        if (S.x.arm_heard)
            fprintf(stderr, "can: %s: arm heard\n", S.iface);
        else
            fprintf(stderr, "can: %s: arm not heard within %d ms; commands are refused until it is\n", S.iface,
                    CAN_OPEN_WAIT_MS);
    }
    return S.x.arm_heard;
}

// --key FILE: the deployment key vf-exec loaded (a bad file stopped it before this; one read, the
// same key as the LCM side's); without one say so.
static void take_key(const vfkKey* key) {
    if (key == NULL || !key->loaded) {
        fprintf(stderr, "can: %s: no --key: CAN runs UNAUTHENTICATED (anyone on the bus can command the arm)\n",
                S.iface);
        return;
    }
    S.key = *key;
    if (S.verbose >= 1)
        fprintf(stderr, "can: %s: frames authenticated (%d-bit MAC, %d-bit freshness; docs/can.md)\n", S.iface,
                8 * VF_CAN_MAC_BYTES, 8 * VF_CAN_FV_TX_BYTES);
}

static int can_open(vftLink* link, const vftOptions* opt) {
    if (link == NULL || opt == NULL || opt->on_status == NULL || S.fd >= 0) return -VFT_EARG;
    S.iface = opt->arg ? opt->arg : CAN_IFACE_DEFAULT;
    S.verbose = opt->verbose;
    take_key(opt->key);
    const canid_t ids_plain[] = {VF_CAN_ID_ARM_STATUS, VF_CAN_ID_ARM_HEARTBEAT};
    const canid_t ids_auth[] = {VF_CAN_ID_ARM_STATUS, VF_CAN_ID_ARM_STATUS_AUTH, VF_CAN_ID_ARM_HEARTBEAT,
                                VF_CAN_ID_ARM_HEARTBEAT_AUTH};
    int fd = S.key.loaded ? vf_can_sock_open(S.iface, ids_auth, sizeof ids_auth / sizeof ids_auth[0])
                          : vf_can_sock_open(S.iface, ids_plain, sizeof ids_plain / sizeof ids_plain[0]);
    if (fd < 0) {
        int saved = errno;
        vfk_wipe(&S.key);
        errno = saved;
        fprintf(stderr, "can: %s: %s%s%s\n", S.iface, vf_can_strerror(fd), fd == -VF_CAN_E_SYS ? ": " : "",
                fd == -VF_CAN_E_SYS ? strerror(errno) : "");
        return fd == -VF_CAN_E_SYS ? -VFT_EIO : -VFT_EARG;
    }
    int64_t now = mono();
    if (now < 0) {
        int saved = errno;
        (void)vf_can_sock_close(fd);
        errno = saved;
        return -VFT_EIO;
    }
    S.fd = fd;
    S.on_status = opt->on_status;
    S.user = opt->user;
    S.tx_dropped = 0;
    S.hb_said = -1;
    vf_can_exec_init(&S.x, now);
    if (S.key.loaded) {
        int64_t real = vf_can_now_us();
        if (real < 0) {
            int saved = errno;
            (void)vf_can_sock_close(S.fd);
            S.fd = -1;
            errno = saved;
            return -VFT_EIO;
        }
        vf_can_exec_key(&S.x, &S.key, now, real);
    }
    if (wait_for_arm() < 0) {
        int saved = errno;
        (void)vf_can_sock_close(S.fd);
        S.fd = -1;
        errno = saved;
        return -VFT_EIO;
    }
    link->backend = &vft_can;
    link->impl = &S;
    return 0;
}

static int can_send(vftLink* link, const vftCmd* cmd) {
    if (link == NULL || cmd == NULL || S.fd < 0) return -VFT_EARG;
    struct can_frame f[2];  // the command and, with a key, its authenticator
    int64_t now = mono();
    if (now < 0) return -VFT_EIO;
    int rc = vf_can_exec_cmd(&S.x, cmd, now, &f[0], &f[1]);
    if (rc == -VF_CAN_E_SILENT) {
        fprintf(stderr, "can: %s: refusing cmd %lld: the arm is %s\n", S.iface, (long long)cmd->seq,
                S.x.arm_heard ? "silent (no heartbeat)" : "not heard yet (no heartbeat)");
        errno = EHOSTDOWN;
        return -VFT_EIO;
    }
    if (rc < 0) return -VFT_EARG;
    for (int i = 0; i < rc; i++) {  // <= 2
        int src = vf_can_sock_send(S.fd, &f[i]);
        if (src == -VF_CAN_E_AGAIN) {
            S.tx_dropped++;  // queue full: the open command is repeated after VF_CAN_CMD_RETRY_MS
            return 0;
        }
        if (src < 0) return -VFT_EIO;
        log_frame("tx", &f[i]);
    }
    return 0;
}

// FAULT: the open command is never repeated again, and the arm gets an ARM_CANCEL for it now
// (repeated by service() until the arm reports it stopped); later commands are refused.
static int can_cancel(vftLink* link) {
    if (link == NULL || S.fd < 0) return -VFT_EARG;
    struct can_frame tx[VF_CAN_EXEC_MAX_TX];
    int ntx = 0;
    int64_t now = mono();
    if (now < 0) return -VFT_EIO;
    vf_can_exec_cancel(&S.x, now, tx, &ntx);
    if (ntx > 0 && S.verbose >= 1)
        fprintf(stderr, "can: %s: FAULT: cancelling cmd %lld\n", S.iface, (long long)S.x.cancel_seq);
    for (int i = 0; i < ntx; i++) {  // <= VF_CAN_EXEC_MAX_TX
        int rc = vf_can_sock_send(S.fd, &tx[i]);
        if (rc == -VF_CAN_E_AGAIN) {
            S.tx_dropped++;  // queue full: the cancel is repeated after VF_CAN_CMD_RETRY_MS
            continue;
        }
        if (rc < 0) return -VFT_EIO;
        log_frame("tx", &tx[i]);
    }
    return 0;
}

// Before the first command the arm's state comes from its heartbeat (can_exec.h): say so when it
// changes, and whether the heartbeat was authenticated.
static void say_heartbeat_state(const vftStatus* st) {
    if (S.verbose < 1 || st->state == S.hb_said) return;
    S.hb_said = st->state;
    fprintf(stderr, "can: %s: arm %s (no command sent yet): from its %s\n", S.iface,
            st->state == VFT_BUSY ? "BUSY" : "IDLE",
            S.key.loaded ? "authenticated heartbeat" : "heartbeat, UNAUTHENTICATED (no --key: a forger's choice)");
}

static int can_fd(const vftLink* link) { return link != NULL && S.fd >= 0 ? S.fd : -1; }

static int can_handle(vftLink* link) {
    if (link == NULL || S.fd < 0) return -VFT_EARG;
    int reports = 0;
    for (int i = 0; i < CAN_HANDLE_MAX_RX; i++) {  // bound: CAN_HANDLE_MAX_RX per call
        struct can_frame f;
        int64_t real = 0;
        int rc = vf_can_sock_recv(S.fd, &f, &real);
        if (rc == -VF_CAN_E_AGAIN) break;
        if (rc == -VF_CAN_E_LEN) {  // not a classic frame (cannot happen without CAN FD enabled)
            S.x.n.rx_frames++;
            S.x.n.rej_len++;
            continue;
        }
        if (rc < 0) return -VFT_EIO;
        int64_t now = mono();
        if (now < 0) return -VFT_EIO;
        log_frame("rx", &f);
        vftStatus st;
        int err = 0;
        int64_t from_hb = S.x.n.rx_hb_status;
        if (vf_can_exec_rx(&S.x, &f, now, real, &st, &err)) {
            if (S.x.n.rx_hb_status != from_hb) say_heartbeat_state(&st);
            S.on_status(S.user, err < 0 ? NULL : &st, err);
            reports++;
        }
    }
    int rc = service(-1);
    if (rc < 0) return rc;
    return reports + rc;
}

static int can_heartbeat(vftLink* link, const vftHeartbeat* hb) {
    if (link == NULL || hb == NULL || S.fd < 0) return -VFT_EARG;
    int rc = service(hb->mode);
    return rc < 0 ? rc : 0;
}

static void can_close(vftLink* link) {
    if (link == NULL || S.fd < 0) return;
    const vf_can_exec_counters* n = &S.x.n;
    if (S.verbose >= 1)
        fprintf(
            stderr,
            "can: %s: rx %lld (status %lld, heartbeats %lld, %lld of them reported as status; rejected id %lld len %lld range %lld; "
            "heartbeat repeats %lld, lost %lld; other session %lld), tx cmd %lld repeat %lld cancel %lld "
            "heartbeat %lld dropped %lld, silences %lld, refused %lld\n",
            S.iface, (long long)n->rx_frames, (long long)n->rx_status, (long long)n->rx_heartbeat,
            (long long)n->rx_hb_status, (long long)n->rej_id, (long long)n->rej_len, (long long)n->rej_range,
            (long long)n->hb_repeat, (long long)n->hb_lost, (long long)n->rx_other, (long long)n->tx_cmd,
            (long long)n->tx_repeat, (long long)n->tx_cancel, (long long)n->tx_heartbeat, (long long)S.tx_dropped,
            (long long)n->silences, (long long)n->refused);
    const vf_can_secoc_counters* a = &S.x.sec.n;
    const vf_can_secoc_counters* h = &S.x.sec_hb.n;
    if (S.verbose >= 1 && S.key.loaded) {
        fprintf(stderr, "can: %s: auth ok %lld, rejected unauth %lld mac %lld replay %lld fresh %lld, tx auth %lld\n",
                S.iface, (long long)a->auth_ok, (long long)a->rej_unauth, (long long)a->rej_mac,
                (long long)a->rej_replay, (long long)a->rej_fresh, (long long)a->tx_auth);
        fprintf(stderr,
                "can: %s: heartbeat auth ok %lld, rejected unauth %lld mac %lld replay %lld fresh %lld, tx auth %lld\n",
                S.iface, (long long)h->auth_ok, (long long)h->rej_unauth, (long long)h->rej_mac,
                (long long)h->rej_replay, (long long)h->rej_fresh, (long long)h->tx_auth);
    }
    vfk_wipe(&S.key);
    if (vf_can_sock_close(S.fd) < 0) perror("can: close");
    S.fd = -1;
    link->impl = NULL;
}

const vftBackend vft_can = {
    .name = "can",
    .arg_help = "SocketCAN interface, e.g. can0 or vcan0 (frames: can/verifsa.dbc)",
    .open = can_open,
    .send = can_send,
    .fd = can_fd,
    .handle = can_handle,
    .heartbeat = can_heartbeat,
    .cancel = can_cancel,
    .close = can_close,
};
