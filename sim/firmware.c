// The arm's firmware protocol (see firmware.h).

#include <stdio.h>
#include <string.h>

#include "firmware.h"

void vf_fwInit(vfFirmware* fw, vfSim* sim) {
    memset(fw, 0, sizeof(*fw));
    fw->sim = sim;
    fw->cur_action = -1;
}

int vf_fwAddSink(vfFirmware* fw, vfFwSink sink, void* arg) {
    if (fw->nsink >= VF_FW_MAXSINK) {
        return -1;
    }
    fw->sink[fw->nsink] = sink;
    fw->sink_arg[fw->nsink] = arg;
    fw->nsink++;
    return 0;
}

const char* vf_fwStateName(int state) {
    switch (state) {
        case VF_FW_IDLE: return "IDLE";
        case VF_FW_BUSY: return "BUSY";
        case VF_FW_DONE: return "DONE";
        case VF_FW_FAILED: return "FAILED";
        default: return "?";
    }
}

// Send a status to every sink.
static void report(vfFirmware* fw, int64_t session, int64_t seq, int state, int error, const char* reason) {
    vfFwStatus st;
    memset(&st, 0, sizeof(st));
    st.utime = vf_simUtime(fw->sim);
    st.time = fw->sim->d->time;
    st.session = session;
    st.seq = seq;
    st.state = (int8_t)state;
    st.error = error;
    snprintf(st.reason, sizeof(st.reason), "%s", reason ? reason : "");
    fw->last = st;
    if (state == VF_FW_DONE) {
        fw->done++;
    }
    if (state == VF_FW_FAILED) {
        fw->failed++;
    }
    for (int i = 0; i < fw->nsink; i++) {
        fw->sink[i](&st, fw->sink_arg[i]);
    }
}

int vf_fwRepeat(vfFirmware* fw, const vfFwCmd* cmd) {
    const vfFwCmd* l = &fw->last_cmd;
    if (!fw->have_cmd || cmd->session != l->session || cmd->seq != l->seq || cmd->action != l->action ||
        cmd->timeout_ms != l->timeout_ms || strncmp(cmd->name, l->name, VF_NAMELEN) != 0) {
        return 0;
    }
    fw->repeats++;
    if (fw->repeats <= 10 || fw->repeats % 1000 == 0) {  // a flood of copies does not flood the log
        fprintf(stderr, "vf-sim: cmd %lld repeated (copy %lld): not run again\n", (long long)cmd->seq,
                (long long)fw->repeats);
    }
    return 1;
}

void vf_fwCommand(vfFirmware* fw, const vfFwCmd* cmd) {
    const vfScene* sc = fw->sim->scene;
    char reason[VF_NAMELEN];

    fw->last_cmd = *cmd;
    fw->have_cmd = 1;

    // A command arrives between ticks: its answers (BUSY, a refusal, an instant DONE) are stamped
    // now, not with the last tick's start, which can be before the command was sent (the executor
    // rejects a report stamped before its command: docs/runtime.md). The next tick stamps afresh.
    if (fw->sim->wall_stamps) {
        fw->sim->tick_us = vf_wallUs();
    }

    // sessions: a newer one starts afresh, an older one is refused (firmware.h)
    if (cmd->session != 0 && cmd->session < fw->session) {
        snprintf(reason, sizeof(reason), "session %lld older than %lld", (long long)cmd->session,
                 (long long)fw->session);
        fw->refused++;
        fw->refused_session++;
        report(fw, cmd->session, cmd->seq, VF_FW_FAILED, -VF_E_BADSEQ, reason);
        return;
    }
    if (cmd->session > fw->session) {
        fprintf(stderr, "vf-sim: new session %lld (was %lld, last seq %lld)%s\n", (long long)cmd->session,
                (long long)fw->session, (long long)fw->last_seq, fw->busy ? ": the running command goes on" : "");
        fw->session = cmd->session;
        fw->last_seq = 0;
        fw->sessions++;
    }

    // refusals: never executed, the accepted seq stays
    if (cmd->seq <= fw->last_seq) {
        snprintf(reason, sizeof(reason), "seq %lld not after %lld", (long long)cmd->seq, (long long)fw->last_seq);
        fw->refused++;
        report(fw, cmd->session, cmd->seq, VF_FW_FAILED, -VF_E_BADSEQ, reason);
        return;
    }
    if (fw->busy) {
        snprintf(reason, sizeof(reason), "busy with seq %lld", (long long)fw->cur_seq);
        fw->refused++;
        report(fw, cmd->session, cmd->seq, VF_FW_FAILED, -VF_E_BUSY, reason);
        return;
    }
    int a = -1;
    for (int i = 0; i < sc->naction; i++) {
        if (!strncmp(cmd->name, sc->action[i], VF_NAMELEN)) {
            a = i;
        }
    }
    if (a < 0 || cmd->action != sc->action_id[a]) {
        if (a < 0) {
            snprintf(reason, sizeof(reason), "unknown action '%.40s'", cmd->name);
        } else {
            snprintf(reason, sizeof(reason), "id %d is not %s (%d)", cmd->action, sc->action[a], sc->action_id[a]);
        }
        fw->refused++;
        report(fw, cmd->session, cmd->seq, VF_FW_FAILED, -VF_E_UNKNOWN, reason);
        return;
    }

    // accepted
    fw->accepted++;
    fw->last_seq = cmd->seq;
    fw->busy = 1;
    fw->cur_seq = cmd->seq;
    fw->cur_session = cmd->session;
    fw->cur_action = a;
    fw->t_start = fw->sim->d->time;
    fw->timeout_ms = cmd->timeout_ms;
    report(fw, cmd->session, cmd->seq, VF_FW_BUSY, 0, NULL);
    reason[0] = 0;
    int r = sc->start(fw->sim, a, reason, sizeof(reason));
    if (r < 0) {
        fw->busy = 0;
        report(fw, cmd->session, cmd->seq, VF_FW_FAILED, -r, reason);
    } else if (r == VF_DONE) {
        fw->busy = 0;
        report(fw, cmd->session, cmd->seq, VF_FW_DONE, 0, NULL);
    }
}

int vf_fwCancel(vfFirmware* fw, int64_t seq) {
    if (!fw->busy || fw->cur_seq != seq) {
        return 0;
    }
    if (fw->sim->wall_stamps) {
        fw->sim->tick_us = vf_wallUs();  // stamped now, as a command's answers (vf_fwCommand)
    }
    fw->sim->scene->abort(fw->sim);
    fw->busy = 0;
    fw->cancelled++;
    report(fw, fw->cur_session, seq, VF_FW_FAILED, -VF_E_MOTION, "cancelled");
    return 1;
}

void vf_fwTick(vfFirmware* fw) {
    if (!fw->busy) {
        return;
    }
    char reason[VF_NAMELEN] = "";
    int r = fw->sim->scene->step(fw->sim, reason, sizeof(reason));
    if (r == VF_RUNNING && fw->timeout_ms > 0 && (fw->sim->d->time - fw->t_start) * 1000 > fw->timeout_ms) {
        snprintf(reason, sizeof(reason), "timeout after %d ms", fw->timeout_ms);
        fw->sim->scene->abort(fw->sim);
        r = VF_E_MOTION;
    }
    if (r == VF_RUNNING) {
        return;
    }
    fw->busy = 0;
    if (r == VF_DONE) {
        report(fw, fw->cur_session, fw->cur_seq, VF_FW_DONE, 0, NULL);
    } else {
        report(fw, fw->cur_session, fw->cur_seq, VF_FW_FAILED, -r, reason);
    }
}
