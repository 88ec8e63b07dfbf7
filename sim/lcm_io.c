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
    vfFwCmd last_cmd;                  // the last command handed to the firmware
    int have_cmd;                      // last_cmd is valid
    int64_t repeats;                   // copies of last_cmd answered without running them
    vfkKey key;                        // vf_lcmAuth: the deployment key (key.loaded 0: none)
    int32_t sender;                    // our id in VF_ARM_STATUS
    int64_t fresh_us;                  // with a key: older commands are replays
    int have_auth;                     // a command was accepted under the key (auth_* valid)
    int64_t auth_utime;                // its utime and seq: the replay high-water mark
    int64_t auth_seq;
    vfLcmRejects rej;  // commands dropped by the authentication
};

// With a key: 0 when the command is authentic and fresh, else 1 (counted, logged, never run).
static int cmdRefused(vfLcm* l, const char* channel, const vf_arm_cmd_t* msg) {
    if (!l->key.loaded) {
        return 0;
    }
    vf_arm_cmd_t z = *msg;
    memset(z.mac, 0, sizeof(z.mac));
    uint8_t enc[1024];
    int n = vf_arm_cmd_t_encoded_size(&z) <= (int)sizeof(enc) ? vf_arm_cmd_t_encode(enc, 0, sizeof(enc), &z) : -1;
    int tag = vfk_lcmCheck(&l->key, channel, enc, n, msg->sender, msg->mac);
    const char* why = NULL;
    int64_t* counter = NULL;
    if (tag == VFK_UNTAGGED) {
        why = "no tag (unauthenticated)";
        counter = &l->rej.auth;
    } else if (tag != VFK_TAG_OK) {
        why = "wrong tag";
        counter = &l->rej.mac;
    } else if ((l->fresh_us > 0 && msg->utime < vf_wallUs() - l->fresh_us) ||
               (l->have_auth &&
                (msg->utime < l->auth_utime || (msg->utime == l->auth_utime && msg->seq <= l->auth_seq)))) {
        why = "replayed (not newer than the last command accepted, or too old)";
        counter = &l->rej.replay;
    }
    if (!counter) {
        l->have_auth = 1;
        l->auth_utime = msg->utime;
        l->auth_seq = msg->seq;
        return 0;
    }
    (*counter)++;
    int64_t total = l->rej.auth + l->rej.mac + l->rej.replay;
    if (total <= 10 || total % 1000 == 0) {  // a flood does not flood the log
        fprintf(stderr, "vf-sim: cmd %lld (sender %d) refused: %s; not run (%lld refused so far)\n",
                (long long)msg->seq, (int)msg->sender, why, (long long)total);
    }
    return 1;
}

int vf_lcmAuth(vfLcm* l, const char* key_path, int32_t sender, int64_t fresh_us, char* err, int err_sz) {
    l->sender = sender > 0 ? sender : 2;
    l->fresh_us = fresh_us;
    if (!key_path) {
        return 0;
    }
    if (vfk_init() < 0) {
        snprintf(err, err_sz, "libsodium cannot start");
        return -1;
    }
    return vfk_load(&l->key, key_path, err, (size_t)err_sz);
}

vfLcmRejects vf_lcmRejects(const vfLcm* l) { return l->rej; }

static void onStatus(const vfFwStatus* st, void* arg);

// VF_ARM_CMD handler: decode into the transport-neutral command.
static void onCmd(const lcm_recv_buf_t* rbuf, const char* channel, const vf_arm_cmd_t* msg, void* arg) {
    (void)rbuf;
    vfLcm* l = arg;
    if (cmdRefused(l, channel, msg)) {
        return;
    }
    vfFwCmd cmd;
    memset(&cmd, 0, sizeof(cmd));
    cmd.seq = msg->seq;
    cmd.action = msg->action;
    snprintf(cmd.name, sizeof(cmd.name), "%s", msg->name ? msg->name : "");
    cmd.timeout_ms = msg->timeout_ms;
    cmd.session = msg->session;
    // A copy of the last command (the network duplicated the datagram, or a sender repeated it):
    // answered with the latest status for its seq, never run twice and never refused (a refusal
    // under that seq would read as the command itself failing). As the CAN endpoint does.
    if (l->have_cmd && cmd.session == l->last_cmd.session && cmd.seq == l->last_cmd.seq &&
        cmd.action == l->last_cmd.action && cmd.timeout_ms == l->last_cmd.timeout_ms &&
        !strcmp(cmd.name, l->last_cmd.name)) {
        l->repeats++;
        if (l->repeats <= 10 || l->repeats % 1000 == 0) {  // a flood of copies does not flood the log
            fprintf(stderr, "vf-sim: cmd %lld repeated (copy %lld): not run again\n", (long long)cmd.seq,
                    (long long)l->repeats);
        }
        if (l->fw->last.seq == cmd.seq && l->fw->last.session == cmd.session) {
            onStatus(&l->fw->last, l);
        }
        return;
    }
    l->last_cmd = cmd;
    l->have_cmd = 1;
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
    memcpy(msg.reason, st->reason, strnlen(st->reason, sizeof(msg.reason) - 1));
    msg.sender = l->sender;
    if (l->key.loaded) {
        uint8_t enc[512];
        int n = vf_arm_status_t_encode(enc, 0, sizeof(enc), &msg);
        if (n < 0 || vfk_lcmTag(&l->key, "VF_ARM_STATUS", enc, (size_t)n, msg.mac) != 0) {
            fprintf(stderr, "vf-sim: tagging VF_ARM_STATUS failed\n");
        }
    }
    if (vf_arm_status_t_publish(l->lcm, "VF_ARM_STATUS", &msg) != 0) {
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
