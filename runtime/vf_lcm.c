// vf_lcm.c: LCM I/O of the executor and the vft_lcm actuator backend (see vf_lcm.h, transport.h).
// Messages are encoded into and decoded from static buffers: lcm-gen's *_publish() allocates,
// so it is not used; decoding fixed-size messages (props_t, arm_status_t) never allocates.
#define _POSIX_C_SOURCE 200809L
#include "vf_lcm.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include <lcm/lcm.h>

#include "vf_action_t.h"
#include "vf_arm_cmd_t.h"
#include "vf_arm_status_t.h"
#include "vf_exec_status_t.h"
#include "vf_props_t.h"

#define VFL_BUF 1024  // bytes of each encode buffer (the largest message is < 400)

// LCM's core caches, per channel name, the subscriptions that match it; the first message seen on
// a name fills that cache in LCM's receive thread, and filling it allocates (GRegex matching). It
// is liblcm's internal lcm_has_handlers() (hidden, but linked statically from liblcm.a) that fills
// it: calling it at start-up for every channel of the vf bus moves those allocations into start-up.
// Channels not named here (cameras' VF_CAM_*) still cost one cache fill each, once, in LCM's
// thread; their fragmented (> 64 KB) messages are reassembled in buffers LCM allocates: give the
// executor an LCM URL (port) without camera traffic where that matters (docs/runtime.md).
int lcm_has_handlers(lcm_t* lcm, const char* channel);

static void warm(lcm_t* lcm, const char* channel) { (void)lcm_has_handlers(lcm, channel); }

// --- authentication and publisher following (vf_lcm.h vflAuth, docs/runtime.md) -------------

// Per channel: the shared receive rule's follower and mark (can/vf_key.h vfkFollow), and the
// seq-gap count's own view of what passed the transport.
typedef struct vflFollow_ {
    vfkFollow f;        // the publisher followed and the replay mark (vfk_admit, vfk_follow)
    int rx_seen;        // 1 after the first message that passed the transport
    int32_t rx_sender;  // its sender
    int64_t rx_seq;     // the highest seq that passed it (the executor's verdict aside)
} vflFollow;

static struct {
    vflAuth a;
    vflCounters n;
    vflFollow props, arm;
    vfkRule props_rule, arm_rule;  // the receive rule as applied to each channel
    int64_t real_us, mono_us;      // the clocks when the message being handled arrived
} K;

static void sys_now(int64_t* real_us, int64_t* mono_us) {
    struct timespec a, b;
    clock_gettime(CLOCK_REALTIME, &a);
    clock_gettime(CLOCK_MONOTONIC, &b);
    *real_us = (int64_t)a.tv_sec * 1000000 + a.tv_nsec / 1000;
    *mono_us = (int64_t)b.tv_sec * 1000000 + b.tv_nsec / 1000;
}

void vfl_setAuth(const vflAuth* a) {
    memset(&K, 0, sizeof K);
    K.a = *a;
    if (!K.a.now) K.a.now = sys_now;
    if (K.a.sender <= 0) K.a.sender = 1;
    // props: ordered; arm status: not ordered (the executor judges an older report on its own:
    // its (session, seq) binds it to one command; an arm's clock may step back, docs/runtime.md)
    K.props_rule = (vfkRule){K.a.key, K.a.fresh_us, K.a.follow_us, 1};
    K.arm_rule = (vfkRule){K.a.key, K.a.fresh_us, K.a.follow_us, 0};
}

const vflCounters* vfl_counters(void) { return &K.n; }

int64_t vfl_propsDropped(void) { return K.n.rej_auth + K.n.rej_mac + K.n.rej_replay + K.n.rej_sender; }

int64_t vfl_armDropped(void) { return K.n.arm_rej_auth + K.n.arm_rej_mac + K.n.arm_rej_replay + K.n.arm_rej_sender; }

// Whether a received message (raw[0..n), its tag last) may go on to the executor: VFK_ADMIT_OK,
// or why it is dropped (the caller counts it under its channel). The rule is can/vf_key.c's
// vfk_admit, the one every LCM receiver applies (docs/runtime.md "Receive rules").
static int admit(const vfkRule* r, const vflFollow* f, const char* channel, const void* raw, int n, int32_t sender,
                 int64_t utime, int64_t seq) {
    K.a.now(&K.real_us, &K.mono_us);
    return vfk_admit(r, &f->f, channel, raw, n, sender, utime, seq, K.real_us, K.mono_us);
}

static int count_drop(int why, int64_t* auth, int64_t* mac, int64_t* sender, int64_t* replay) {
    int64_t* c = why == VFK_ADMIT_AUTH ? auth : why == VFK_ADMIT_MAC ? mac : why == VFK_ADMIT_SENDER ? sender : replay;
    (*c)++;
    return why;
}

// An authentic message from the publisher followed (it passed the tag and the sender check),
// whatever was then made of it (accepted: 1 when the executor accepted it): count the seq numbers
// that never reached the handler (lost on the network or in liblcm's full queue: props_gap). A
// message dropped as a replay or refused by the executor (rej_old, rej_calib, ...) arrived, so it
// is no gap; an accepted seq that went back (a publisher restart) restarts the count. Forged
// messages (rej_auth, rej_mac, rej_sender) never move it: their seq says nothing.
static void count_gap(vflFollow* f, int32_t sender, int64_t seq, int accepted, int64_t* gap) {
    if (f->rx_seen && sender == f->rx_sender && f->rx_seq >= 0 && seq > f->rx_seq + 1) {
        int64_t d = seq - f->rx_seq - 1;                             // no overflow: 0 <= rx_seq < seq
        *gap = d > INT64_MAX / 2 - *gap ? INT64_MAX / 2 : *gap + d;  // saturates, never wraps
    }
    if (!f->rx_seen || sender != f->rx_sender || seq > f->rx_seq || accepted) {
        f->rx_seq = seq;
        f->rx_sender = sender;
    }
    f->rx_seen = 1;
}

static struct {
    lcm_t* lcm;
    lcm_subscription_t* props_sub;
    vflPropsFn props_fn;
    void* props_user;
    vflChannels ch;
    char names[5][VFL_CHANNEL_MAX];
    int props_size;        // encoded size of a props_t (fixed)
    uint8_t buf[VFL_BUF];  // encode buffer (one publisher thread: the main loop)
} L;

int vfl_channelOk(const char* name) {
    if (!name || !name[0]) return 0;
    int n = 0;
    for (; name[n]; n++) {  // bound: VFL_CHANNEL_MAX
        char c = name[n];
        if (n >= VFL_CHANNEL_MAX - 1) return 0;
        if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-'))
            return 0;
    }
    return 1;
}

static int64_t rd64(const uint8_t* p) {
    uint64_t v = 0;
    for (int i = 0; i < 8; i++) v = (v << 8) | p[i];  // bound: 8 bytes, big-endian
    return (int64_t)v;
}

static void on_props(const lcm_recv_buf_t* rb, const char* channel, void* user) {
    (void)channel;
    (void)user;
    vf_props_t m;
    if (rb->data_size < 8 || (int)rb->data_size != L.props_size ||
        rd64((const uint8_t*)rb->data) != __vf_props_t_get_hash()) {
        L.props_fn(L.props_user, NULL, -VFE_RDECODE);  // truncated, padded, or another type
        return;
    }
    if (vf_props_t_decode(rb->data, 0, (int)rb->data_size, &m) != L.props_size) {
        L.props_fn(L.props_user, NULL, -VFE_RDECODE);
        return;
    }
    int why = admit(&K.props_rule, &K.props, L.ch.props, rb->data, (int)rb->data_size, m.sender, m.utime, m.seq);
    if (why) {
        count_drop(why, &K.n.rej_auth, &K.n.rej_mac, &K.n.rej_sender, &K.n.rej_replay);
        if (why == VFK_ADMIT_REPLAY) count_gap(&K.props, m.sender, m.seq, 0, &K.n.props_gap);  // authentic: it arrived
        return;
    }
    vfeProps p;
    p.utime = m.utime;
    p.seq = m.seq;
    p.schema = m.schema;
    p.calib = m.calib_digest;
    p.nprops = m.nprops;
    memcpy(p.value, m.value, sizeof p.value);
    memcpy(p.score, m.score, sizeof p.score);
    int accepted = L.props_fn(L.props_user, &p, 0) == 1;
    count_gap(&K.props, m.sender, m.seq, accepted, &K.n.props_gap);
    if (accepted) {
        vfk_follow(&K.props.f, rb->data, (int)rb->data_size, m.sender, m.utime, m.seq, K.mono_us);
        K.n.props_sender = m.sender;
    }
}

// 1 when the last VFK_MAC_BYTES of enc[0..n) are the 0xa5 pattern put into a message's mac field.
static int mac_last(const uint8_t* enc, int n) {
    if (n < VFK_MAC_BYTES) return 0;
    for (int i = n - VFK_MAC_BYTES; i < n; i++)  // bound: VFK_MAC_BYTES
        if (enc[i] != 0xa5) return 0;
    return 1;
}

static const char* keep(int i, const char* name) {
    vft_copyString(L.names[i], VFL_CHANNEL_MAX, name);
    return L.names[i];
}

int vfl_open(const char* url, const vflChannels* ch, vflPropsFn fn, void* user) {
    memset(&L, 0, sizeof L);
    L.ch.props = keep(0, ch->props);
    L.ch.action = keep(1, ch->action);
    L.ch.status = keep(2, ch->status);
    L.ch.arm_cmd = keep(3, ch->arm_cmd);
    L.ch.arm_status = keep(4, ch->arm_status);
    L.props_fn = fn;
    L.props_user = user;
    vf_props_t z;
    memset(&z, 0, sizeof z);
    L.props_size = vf_props_t_encoded_size(&z);
    memset(z.mac, 0xa5, sizeof z.mac);  // the tag is read in place: it must be the last field
    if (vf_props_t_encode(L.buf, 0, VFL_BUF, &z) != L.props_size || !mac_last(L.buf, L.props_size)) {
        fprintf(stderr, "vf-exec: props_t's mac is not its last field (lcmtypes/props_t.lcm): rebuild\n");
        return -VFT_EIO;
    }
    L.lcm = lcm_create(url ? url : VFL_URL_DEFAULT);
    if (!L.lcm) {
        fprintf(stderr, "vf-exec: lcm_create(\"%s\") failed\n", url ? url : VFL_URL_DEFAULT);
        return -VFT_EIO;
    }
    L.props_sub = lcm_subscribe(L.lcm, L.ch.props, on_props, NULL);
    if (!L.props_sub) {
        fprintf(stderr, "vf-exec: lcm_subscribe(\"%s\") failed\n", L.ch.props);
        return -VFT_EIO;
    }
    (void)lcm_subscription_set_queue_capacity(L.props_sub, VFL_QUEUE_PROPS);
    for (int i = 0; i < 5; i++) warm(L.lcm, L.names[i]);  // bound: the five channels above
    warm(L.lcm, "VF_SIM_TRUTH");
    return 0;
}

void* vfl_lcm(void) { return L.lcm; }

int vfl_fd(void) { return L.lcm ? lcm_get_fileno(L.lcm) : -1; }

int vfl_handle(void) {
    int rc = lcm_handle_timeout(L.lcm, 0);
    if (rc < 0) {
        fprintf(stderr, "vf-exec: lcm_handle_timeout failed (%d)\n", rc);
        return -VFT_EIO;
    }
    return rc > 0 ? 1 : 0;
}

// Publish L.buf[0..n) (encoded with a zero tag) on channel, tagged in place with the key (one
// encode, one MAC: the tag is the message's last field, can/vf_key.h vfk_lcmSeal).
static int publish(const char* channel, int n) {
    if (n < 0 || n > VFL_BUF || (K.a.key && vfk_lcmSeal(K.a.key, channel, L.buf, n) != 0)) {
        fprintf(stderr, "vf-exec: encoding a message for %s failed (%d)\n", channel, n);
        return -VFT_EIO;
    }
    if (lcm_publish(L.lcm, channel, L.buf, (unsigned)n) != 0) {
        fprintf(stderr, "vf-exec: lcm_publish(%s, %d bytes) failed: %s\n", channel, n, strerror(errno));
        return -VFT_EIO;
    }
    return 0;
}

int vfl_publishAction(int64_t utime, const vfeOut* out) {
    vf_action_t m;
    m.utime = utime;
    m.seq = out->dec_seq;
    m.props_seq = out->props_seq;
    m.state_from = out->decision.state_from;
    m.state_to = out->decision.state_to;
    m.edge = out->decision.edge;
    m.kind = out->decision.kind;
    m.action = out->command ? out->cmd.action : 0;  // wire id: a non-noop TAKE always commands
    m.sender = K.a.sender;
    memset(m.mac, 0, sizeof m.mac);
    return publish(L.ch.action, vf_action_t_encode(L.buf, 0, VFL_BUF, &m));
}

int vfl_publishStatus(int64_t utime, const vfeExec* e) {
    vf_exec_status_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime;
    m.state = e->state;
    m.mode = e->mode;
    m.received = e->n.received + vfl_propsDropped();
    m.rejected = vfe_rejected(e) + vfl_propsDropped() + vfl_armDropped();
    m.auth = (int8_t)(K.a.key ? 1 : 0);
    m.rej_auth = K.n.rej_auth;
    m.rej_mac = K.n.rej_mac;
    m.rej_replay = K.n.rej_replay;
    m.rej_sender = K.n.rej_sender;
    m.props_gap = K.n.props_gap;
    m.props_sender = K.n.props_sender;
    m.arm_sender = K.n.arm_sender;
    m.sender = K.a.sender;
    m.rej_schema = e->n.rej_schema;
    m.rej_decode = e->n.rej_decode;
    m.rej_value = e->n.rej_value;
    m.rej_seq = e->n.rej_seq;
    m.rej_old = e->n.rej_old;
    m.rej_arm = e->n.rej_arm;
    m.arm_received = e->n.arm_received + vfl_armDropped();
    m.arm_accepted = e->n.arm_accepted;
    m.arm_rej_auth = K.n.arm_rej_auth;
    m.arm_rej_mac = K.n.arm_rej_mac;
    m.arm_rej_replay = K.n.arm_rej_replay;
    m.arm_rej_sender = K.n.arm_rej_sender;
    m.ignored = e->n.ignored;
    m.decisions = e->n.decisions;
    m.unc_steps = e->n.unc_steps;
    m.blocked = e->n.blocked;
    m.stale = e->n.stale;
    m.actions = e->n.actions;
    m.cmd_seq = e->cmd_seq;
    m.restarts = e->n.restarts;
    m.calib_digest = (int64_t)e->calib;
    m.rej_calib = e->n.rej_calib;
    m.n_certain = e->n.n_certain;
    m.p_min = e->cfg.p_min;
    m.bound = e->bound;
    m.verified = (int8_t)(e->table->verified ? 1 : 0);
    _Static_assert(sizeof m.fault == VFE_FAULT_MAX, "exec_status_t.fault and VFE_FAULT_MAX differ");
    vfe_why(e, (char*)m.fault, (int)sizeof m.fault);
    m.n_crit = e->n.n_crit;
    m.budget = e->table->budget;
    m.beyond_guarantee = e->beyond;
    m.drift = e->drift.fired;  // the drift monitor (vf_drift.h; issue 24 item 2)
    m.drift_signal = e->drift.signal;
    m.drift_prop = e->drift.prop;
    m.drift_stat = e->drift.stat;
    m.drift_h = e->table->drift ? e->table->drift_h : 0.0;
    m.drift_at = e->drift_decisions;
    m.effect_checks = e->drift.effect_checks;
    m.contradictions = e->drift.contradictions;
    m.contra_action = e->drift.last_action;
    m.contra_prop = e->drift.last_prop;
    return publish(L.ch.status, vf_exec_status_t_encode(L.buf, 0, VFL_BUF, &m));
}

void vfl_close(void) {
    if (L.lcm) {
        if (L.props_sub) lcm_unsubscribe(L.lcm, L.props_sub);
        lcm_destroy(L.lcm);
    }
    L.lcm = NULL;
}

// --- the vft_lcm actuator backend ------------------------------------------------------------

static struct {
    lcm_t* lcm;
    int own;  // 1: lcm created here (no shared instance given)
    lcm_subscription_t* sub;
    vftStatusFn fn;
    void* user;
    char cmd_channel[VFL_CHANNEL_MAX];
    char status_channel[VFL_CHANNEL_MAX];
    int status_size;  // encoded size of an arm_status_t (fixed)
    uint8_t buf[VFL_BUF];
    int verbose;
} A;

// A DONE or FAILED the transport dropped: said, with why (the timeout's FAULT that may follow
// would hide it); the first 10, then every 1000th (a flood does not flood the log).
static void log_dropped(const vf_arm_status_t* m, int why) {
    if (m->state != VFT_DONE && m->state != VFT_FAILED) return;
    int64_t n = ++K.n.arm_dropped_final;
    if (A.verbose >= 1 && (n <= 10 || n % 1000 == 0))
        fprintf(stderr, "vf-exec: arm %s seq %lld (session %lld, sender %d, utime %lld) dropped: %s (%lld so far)\n",
                m->state == VFT_DONE ? "DONE" : "FAILED", (long long)m->seq, (long long)m->session, (int)m->sender,
                (long long)m->utime, vfk_admitName(why), (long long)n);
}

// Decode, authenticate (tag, sender, freshness), then let the executor judge it (time window,
// session and seq): only a report the executor accepted moves the followed sender and the
// replay mark, so a report it refuses (stamped +10 s ahead) cannot hide the genuine ones after it.
// Range (state, seq) is the executor's check, after the tag: a forged report is rej_auth/rej_mac.
static void on_arm_status(const lcm_recv_buf_t* rb, const char* channel, void* user) {
    (void)channel;
    (void)user;
    if ((int)rb->data_size != A.status_size) {
        (void)A.fn(A.user, NULL, -VFT_ESIZE);
        return;
    }
    vf_arm_status_t m;
    if (rd64((const uint8_t*)rb->data) != __vf_arm_status_t_get_hash() ||
        vf_arm_status_t_decode(rb->data, 0, (int)rb->data_size, &m) != A.status_size) {
        (void)A.fn(A.user, NULL, -VFT_EDECODE);
        return;
    }
    int why = admit(&K.arm_rule, &K.arm, A.status_channel, rb->data, (int)rb->data_size, m.sender, m.utime, m.seq);
    if (why) {
        count_drop(why, &K.n.arm_rej_auth, &K.n.arm_rej_mac, &K.n.arm_rej_sender, &K.n.arm_rej_replay);
        log_dropped(&m, why);
        return;
    }
    if (m.state < VFT_IDLE || m.state > VFT_FAILED || m.seq < 0) {
        (void)A.fn(A.user, NULL, -VFT_ERANGE);
        return;
    }
    vftStatus st;
    st.utime = m.utime;
    st.seq = m.seq;
    st.state = m.state;
    st.error = m.error;
    st.session = m.session;
    _Static_assert(sizeof m.reason == VFT_REASON_MAX, "arm_status_t.reason and VFT_REASON_MAX differ");
    memcpy(st.reason, m.reason, VFT_REASON_MAX - 1);
    st.reason[VFT_REASON_MAX - 1] = 0;
    if (A.fn(A.user, &st, 0) == 1) {  // judged and accepted: now it is the sender followed
        vfk_follow(&K.arm.f, rb->data, (int)rb->data_size, m.sender, m.utime, m.seq, K.mono_us);
        K.n.arm_sender = m.sender;
    }
}

static int bk_open(vftLink* link, const vftOptions* opt) {
    memset(&A, 0, sizeof A);
    if (!opt->on_status) return -VFT_EARG;
    const char* cmd = opt->cmd_channel ? opt->cmd_channel : "VF_ARM_CMD";
    const char* st = opt->status_channel ? opt->status_channel : "VF_ARM_STATUS";
    if (!vfl_channelOk(cmd) || !vfl_channelOk(st)) return -VFT_EARG;
    vft_copyString(A.cmd_channel, VFL_CHANNEL_MAX, cmd);
    vft_copyString(A.status_channel, VFL_CHANNEL_MAX, st);
    A.fn = opt->on_status;
    A.user = opt->user;
    A.verbose = opt->verbose;
    vf_arm_status_t z;
    memset(&z, 0, sizeof z);
    A.status_size = vf_arm_status_t_encoded_size(&z);
    memset(z.mac, 0xa5, sizeof z.mac);  // the tag is read in place: it must be the last field
    if (vf_arm_status_t_encode(A.buf, 0, VFL_BUF, &z) != A.status_size || !mac_last(A.buf, A.status_size))
        return -VFT_EARG;
    if (opt->lcm) {
        A.lcm = (lcm_t*)opt->lcm;
    } else {
        A.lcm = lcm_create(opt->arg ? opt->arg : VFL_URL_DEFAULT);
        if (!A.lcm) return -VFT_EIO;
        A.own = 1;
    }
    A.sub = lcm_subscribe(A.lcm, A.status_channel, on_arm_status, NULL);
    if (!A.sub) return -VFT_EIO;
    (void)lcm_subscription_set_queue_capacity(A.sub, VFL_QUEUE_ARM);
    warm(A.lcm, A.status_channel);  // after subscribing: the cache must include this subscription
    warm(A.lcm, A.cmd_channel);
    if (A.own) {  // its own instance on a shared bus also sees the executor's default channels
        const char* const others[] = {"VF_PROPS", "VF_ACTION", "VF_EXEC_STATUS", "VF_SIM_TRUTH"};
        for (int i = 0; i < 4; i++) warm(A.lcm, others[i]);  // bound: the four names above
    }
    link->backend = &vft_lcm;
    link->impl = &A;
    return 0;
}

static int bk_send(vftLink* link, const vftCmd* c) {
    (void)link;
    if (!c || c->action <= 0 || c->seq <= 0) return -VFT_EARG;
    vf_arm_cmd_t m;
    m.utime = c->utime;
    m.seq = c->seq;
    m.action = c->action;
    m.name = (char*)c->name;  // encode only reads it
    m.timeout_ms = c->timeout_ms;
    m.session = c->session;
    m.sender = K.a.sender;
    memset(m.mac, 0, sizeof m.mac);
    int n = vf_arm_cmd_t_encode(A.buf, 0, VFL_BUF, &m);
    if (n < 0) return -VFT_EARG;
    if (K.a.key && vfk_lcmSeal(K.a.key, A.cmd_channel, A.buf, n) != 0) return -VFT_EARG;  // tagged in place
    if (lcm_publish(A.lcm, A.cmd_channel, A.buf, (unsigned)n) != 0) return -VFT_EIO;
    return 0;
}

static int bk_fd(const vftLink* link) {
    (void)link;
    return A.own ? lcm_get_fileno(A.lcm) : -1;
}

static int bk_handle(vftLink* link) {
    (void)link;
    if (!A.own) return 0;  // dispatched by the shared instance's lcm_handle
    int rc = lcm_handle_timeout(A.lcm, 0);
    return rc < 0 ? -VFT_EIO : rc;
}

static int bk_heartbeat(vftLink* link, const vftHeartbeat* hb) {
    (void)link;
    (void)hb;
    return 0;  // VF_EXEC_STATUS is the heartbeat on LCM
}

static void bk_close(vftLink* link) {
    if (!link || link->impl != &A) return;
    if (A.sub) lcm_unsubscribe(A.lcm, A.sub);
    if (A.own) lcm_destroy(A.lcm);
    memset(&A, 0, sizeof A);
    link->impl = NULL;
}

const vftBackend vft_lcm = {
    .name = "lcm",
    .arg_help = "LCM URL for VF_ARM_CMD/VF_ARM_STATUS (default: the executor's --lcm-url, shared)",
    .open = bk_open,
    .send = bk_send,
    .fd = bk_fd,
    .handle = bk_handle,
    .heartbeat = bk_heartbeat,
    .close = bk_close,
};
