// LCM transport (see lcm_io.h).

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>

#include <lcm/lcm.h>

#include "../can/vf_key.h"
#include "lcm_io.h"
#include "vf_arm_cmd_t.h"
#include "vf_arm_status_t.h"
#include "vf_image_t.h"
#include "vf_sim_truth_t.h"

struct vfLcm_ {
    lcm_t* lcm;                        // LCM instance
    vf_arm_cmd_t_subscription_t* sub;  // VF_ARM_CMD subscription
    vfFirmware* fw;                    // where commands go
    int64_t published;                 // messages published
    int64_t errors;                    // publish failures
    int64_t status_seq;                // (unused by arm_status_t; kept for logs)
    vfkKey key;                        // vf_lcmAuth: the deployment key (key.loaded 0: none)
    int32_t sender;                    // our id in VF_ARM_STATUS
    vfkRule rule;                      // the receive rule on VF_ARM_CMD (can/vf_key.h)
    vfkFollow mark;                    // its replay mark: the last command admitted
    vfLcmRejects rej;                  // commands dropped by the authentication
};

// With a key: 0 when the command raw[0..n) passes the receive rule (can/vf_key.h vfk_admit:
// authentic, fresh, after the last command admitted), else 1 (counted, logged, never run). The
// mark moves when the command is admitted, whatever the firmware then makes of it: a command the
// firmware refused (busy, seq) is refused for good, never run when replayed later.
static int cmdRefused(vfLcm* l, const char* channel, const void* raw, int n, const vf_arm_cmd_t* msg) {
    if (!l->key.loaded) {
        return 0;
    }
    int64_t mono = (int64_t)(vf_monoS() * 1e6);
    int why = vfk_admit(&l->rule, &l->mark, channel, raw, n, msg->sender, msg->utime, msg->seq, vf_wallUs(), mono);
    int64_t* counter = why == VFK_ADMIT_AUTH ? &l->rej.auth : why == VFK_ADMIT_MAC ? &l->rej.mac : &l->rej.replay;
    if (why == VFK_ADMIT_OK) {
        vfk_follow(&l->mark, raw, n, msg->sender, msg->utime, msg->seq, mono);
        return 0;
    }
    (*counter)++;
    int64_t total = l->rej.auth + l->rej.mac + l->rej.replay;
    if (total <= 10 || total % 1000 == 0) {  // a flood does not flood the log
        fprintf(stderr, "vf-sim: cmd %lld (sender %d) refused: %s; not run (%lld refused so far)\n",
                (long long)msg->seq, (int)msg->sender, vfk_admitName(why), (long long)total);
    }
    return 1;
}

int vf_lcmAuth(vfLcm* l, const char* key_path, int32_t sender, int64_t fresh_us, char* err, int err_sz) {
    l->sender = sender > 0 ? sender : 2;
    // ordered, as props: a new executor session restarts seq at 1 with newer send times. No
    // publisher following (-1): the arm obeys whoever holds the key (docs/runtime.md).
    l->rule = (vfkRule){&l->key, fresh_us, -1, 1};
    if (!key_path) {
        return 0;
    }
    return vfk_open(&l->key, key_path, err, (size_t)err_sz);
}

vfLcmRejects vf_lcmRejects(const vfLcm* l) { return l->rej; }

static void onStatus(const vfFwStatus* st, void* arg);

// VF_ARM_CMD handler: decode into the transport-neutral command.
static void onCmd(const lcm_recv_buf_t* rbuf, const char* channel, const vf_arm_cmd_t* msg, void* arg) {
    vfLcm* l = arg;
    if (cmdRefused(l, channel, rbuf->data, (int)rbuf->data_size, msg)) {
        return;
    }
    vfFwCmd cmd;
    memset(&cmd, 0, sizeof(cmd));
    cmd.seq = msg->seq;
    cmd.action = msg->action;
    snprintf(cmd.name, sizeof(cmd.name), "%s", msg->name ? msg->name : "");
    cmd.timeout_ms = msg->timeout_ms;
    cmd.session = msg->session;
    // A copy of the last command (firmware.h): answered with the latest status for its seq.
    if (vf_fwRepeat(l->fw, &cmd)) {
        if (l->fw->last.seq == cmd.seq && l->fw->last.session == cmd.session) {
            onStatus(&l->fw->last, l);
        }
        return;
    }
    vf_fwCommand(l->fw, &cmd);
}

// Status sink: encode and publish on VF_ARM_STATUS.
static void onStatus(const vfFwStatus* st, void* arg) {
    vfLcm* l = arg;
    vf_arm_status_t msg;
    memset(&msg, 0, sizeof(msg));
    msg.utime = st->utime;
    msg.seq = st->seq;
    msg.state = st->state;
    msg.error = st->error;
    msg.session = st->session;
    _Static_assert(sizeof(msg.reason) == VF_NAMELEN, "arm_status_t.reason and VF_NAMELEN differ");
    memcpy(msg.reason, st->reason, strnlen(st->reason, sizeof(msg.reason) - 1));
    msg.sender = l->sender;
    uint8_t enc[512];  // one encode, tagged in place (the mac is the last field: vfk_lcmSeal)
    int n = vf_arm_status_t_encode(enc, 0, sizeof(enc), &msg);
    if (n < 0 || (l->key.loaded && vfk_lcmSeal(&l->key, "VF_ARM_STATUS", enc, n) != 0)) {
        l->errors++;
        fprintf(stderr, "vf-sim: encoding or tagging VF_ARM_STATUS failed\n");
    } else if (lcm_publish(l->lcm, "VF_ARM_STATUS", enc, (unsigned)n) != 0) {
        l->errors++;
        fprintf(stderr, "vf-sim: publish VF_ARM_STATUS failed\n");
    } else {
        l->published++;
    }
}

void vf_lcmStatusRepeat(vfLcm* l, int64_t utime) {
    vfFwStatus st = l->fw->last;  // while a command runs: BUSY for it, whatever was refused since
    if (l->fw->busy) {
        memset(&st, 0, sizeof(st));
        st.time = l->fw->sim->d->time;
        st.session = l->fw->cur_session;  // the (session, seq) it answers, never another's
        st.seq = l->fw->cur_seq;
        st.state = VF_FW_BUSY;
    }
    st.utime = utime;
    onStatus(&st, l);
}

vfLcm* vf_lcmMake(const char* url, vfFirmware* fw, char* err, int err_sz) {
    vfLcm* l = calloc(1, sizeof(vfLcm));
    if (!l) {
        snprintf(err, err_sz, "out of memory");
        return NULL;
    }
    l->fw = fw;
    l->sender = 2;
    l->lcm = lcm_create(url);
    if (!l->lcm) {
        snprintf(err, err_sz, "lcm_create(%s) failed", url);
        free(l);
        return NULL;
    }
    l->sub = vf_arm_cmd_t_subscribe(l->lcm, "VF_ARM_CMD", onCmd, l);
    if (!l->sub) {
        snprintf(err, err_sz, "subscribe VF_ARM_CMD failed");
        vf_lcmFree(l);
        return NULL;
    }
    if (vf_fwAddSink(fw, onStatus, l) != 0) {
        snprintf(err, err_sz, "firmware has no room for another status sink");
        vf_lcmFree(l);
        return NULL;
    }
    return l;
}

void vf_lcmFree(vfLcm* l) {
    if (!l) {
        return;
    }
    if (l->sub && vf_arm_cmd_t_unsubscribe(l->lcm, l->sub) != 0) {
        fprintf(stderr, "vf-sim: unsubscribe VF_ARM_CMD failed\n");
    }
    if (l->lcm) {
        lcm_destroy(l->lcm);
    }
    vfk_wipe(&l->key);
    free(l);
}

int vf_lcmHandle(vfLcm* l, double timeout) {
    int fd = lcm_get_fileno(l->lcm);
    if (fd < 0) {
        return VF_ELCM;
    }
    int handled = 0;
    double until = vf_monoS() + (timeout > 0 ? timeout : 0);
    for (int k = 0; k < 10000; k++) {  // bounded: messages handled per call
        double left = until - vf_monoS();
        if (left < 0) {
            left = 0;
        }
        fd_set fds;
        FD_ZERO(&fds);
        FD_SET(fd, &fds);
        struct timeval tv = {(time_t)left, (suseconds_t)((left - (time_t)left) * 1e6)};
        int r = select(fd + 1, &fds, NULL, NULL, &tv);
        if (r < 0) {
            if (errno == EINTR) {
                return handled;  // a signal: let the caller look at it
            }
            return VF_ELCM;
        }
        if (r == 0) {
            return handled;
        }
        if (lcm_handle(l->lcm) != 0) {
            return VF_ELCM;
        }
        handled++;
    }
    return handled;
}

int vf_lcmImage(vfLcm* l, const char* camera, int64_t utime, int64_t seq, int width, int height, unsigned char* rgb) {
    char channel[64] = "VF_CAM_";
    size_t n = strlen(channel);
    for (const char* c = camera; *c && n < sizeof(channel) - 1; c++) {
        channel[n++] = (char)toupper((unsigned char)*c);
    }
    channel[n] = 0;
    vf_image_t msg;
    msg.utime = utime;
    msg.seq = seq;
    msg.width = width;
    msg.height = height;
    msg.format = VF_IMAGE_T_RGB8;
    msg.size = width * height * 3;
    msg.data = rgb;
    if (vf_image_t_publish(l->lcm, channel, &msg) != 0) {
        l->errors++;
        return VF_ELCM;
    }
    l->published++;
    return VF_OK;
}

int vf_lcmTruth(vfLcm* l, const vfSim* s, const vfTruth* t, int64_t seq) {
    vf_sim_truth_t msg;
    memset(&msg, 0, sizeof(msg));
    msg.utime = vf_simUtime(s);
    msg.seq = seq;
    msg.schema = (int64_t)vf_schemaHash(s->scene);
    msg.nprops = t->nprops;
    _Static_assert(sizeof(msg.value) == sizeof(t->value), "sim_truth_t.value and vfTruth.value differ");
    memcpy(msg.value, t->value, sizeof(msg.value));
    int32_t counter[VF_MAXCOUNTER];  // the scene's counters, by name
    char* counter_name[VF_MAXCOUNTER];
    msg.ncounters = t->ncounters;
    for (int i = 0; i < t->ncounters; i++) {  // bound: ncounters <= VF_MAXCOUNTER
        counter[i] = t->counter[i];
        counter_name[i] = (char*)s->scene->counter[i];  // lcm-gen's type; encoding only reads it
    }
    msg.counter_name = counter_name;
    msg.counter = counter;
    msg.nevents = t->nevents;
    char event[VF_EVENTLEN];
    snprintf(event, sizeof(event), "%s", t->event);
    msg.event = event;
    msg.sim_time = t->time;
    msg.unsafe = t->unsafe;
    if (vf_sim_truth_t_publish(l->lcm, "VF_SIM_TRUTH", &msg) != 0) {
        l->errors++;
        return VF_ELCM;
    }
    l->published++;
    return VF_OK;
}

int64_t vf_lcmPublished(const vfLcm* l) { return l->published; }

int64_t vf_lcmErrors(const vfLcm* l) { return l->errors; }
