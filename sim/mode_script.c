// vf-sim script mode: commands from the command line (--cmds) through the same firmware as run
// mode, status, events, frames and truth as JSON lines on stdout; oracle:N runs the scene's
// controller on the true props (vfScene.oracle) (modes.h).

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "firmware.h"
#include "json.h"
#include "modes.h"

static void printStatus(const vfFwStatus* st, void* arg) {
    (void)arg;
    printf("{\"type\": \"status\", \"t\": %.3f, \"seq\": %lld, \"state\": \"%s\", \"error\": %d, "
           "\"reason\": ",
           st->time, (long long)st->seq, vf_fwStateName(st->state), st->error);
    vf_jsonStr(stdout, st->reason);
    printf("}\n");
}

static void printEvent(vfSim* s, const char* ev, void* arg) {
    (void)arg;
    printf("{\"type\": \"event\", \"t\": %.3f, \"n\": %d, \"event\": ", s->d->time, s->nevents);
    vf_jsonStr(stdout, ev);
    printf("}\n");
}

// Write every camera's frame into dir and print a frame line for each.
static int dumpFrames(vfFrames* fr, vfSim* s, const char* dir, int step) {
    vfObject obj[VF_MAXOBJ];
    for (int k = 0; k < fr->ncam; k++) {
        int n = vf_framesShoot(fr, s, k, obj);
        if (n < 0) {
            return n;
        }
        char path[VF_PATHLEN + 64];
        snprintf(path, sizeof(path), "%s/step%03d_%s.png", dir, step, fr->name[k]);
        if (vf_writePNG(path, fr->rgb, s->opt.width, s->opt.height) < 0) {
            fprintf(stderr, "vf-sim: cannot write %s\n", path);
            return VF_EIO;
        }
        printf("{\"type\": \"frame\", \"t\": %.3f, \"step\": %d, \"camera\": \"%s\", \"file\": ", s->d->time, step,
               fr->name[k]);
        vf_jsonStr(stdout, path);
        printf(", ");
        vf_jsonCamera(stdout, s, fr->cam[k], fr->shot_pos[k], fr->shot_mat[k], s->opt.width, s->opt.height);
        printf(", ");
        vf_jsonObjects(stdout, obj, n, 1);
        printf("}\n");
    }
    return VF_OK;
}

// Run sim ticks for S seconds, printing truth every truth_every; 0 or -1.
static int runFor(vfSim* s, vfFirmware* fw, double S, double truth_every, double* next_truth, int until_idle) {
    double end = s->d->time + S;
    while (!vf_stop && s->d->time < end - 1e-9) {
        if (until_idle && !fw->busy) {
            return 0;
        }
        if (vf_simTick(s) < 0) {
            return -1;
        }
        vf_fwTick(fw);
        if (truth_every > 0 && s->d->time >= *next_truth - 1e-9) {
            vf_printTruth(s);
            *next_truth += truth_every;
        }
    }
    return until_idle && fw->busy ? -1 : 0;
}

// Send action name with the next seq and run until it ends; its final state, or -1.
static int sendAndWait(vfSim* s, vfFirmware* fw, const char* name, int64_t* seq, double truth_every,
                       double* next_truth) {
    vfFwCmd cmd;
    memset(&cmd, 0, sizeof(cmd));
    cmd.seq = ++*seq;
    snprintf(cmd.name, sizeof(cmd.name), "%s", name);
    for (int i = 0; i < s->scene->naction; i++) {
        if (!strcmp(name, s->scene->action[i])) {
            cmd.action = s->scene->action_id[i];
        }
    }
    cmd.timeout_ms = 60000;
    vf_fwCommand(fw, &cmd);
    if (runFor(s, fw, 120, truth_every, next_truth, 1) < 0) {
        return -1;
    }
    vf_printTruth(s);
    return fw->last.state;
}

// The scene's controller driven by the truth (an oracle perception, vfScene.oracle), at most n
// cycles or until the scene says there is nothing left to do. -1 when an action did not end DONE
// or the truth allowed no action.
static int runOracle(vfSim* s, vfFirmware* fw, int n, int64_t* seq, double truth_every, double* next_truth) {
    for (int k = 0; k < n && !vf_stop; k++) {                  // bounded: n cycles
        for (int phase = 0; phase <= VF_MAXACTION; phase++) {  // bounded: one cycle's actions
            const char* next = s->scene->oracle(s, phase);
            if (next == NULL) {
                return -1;
            }
            if (next[0] == '\0') {
                if (phase == 0) {
                    return 0;  // done
                }
                break;  // the cycle is over
            }
            if (sendAndWait(s, fw, next, seq, truth_every, next_truth) != VF_FW_DONE) {
                return -1;
            }
        }
    }
    return 0;
}

int vf_scriptMode(vfSim* s, const vfArgs* a) {
    vfFirmware fw;
    vf_fwInit(&fw, s);
    if (vf_fwAddSink(&fw, printStatus, NULL) != 0) {
        return 1;
    }
    s->on_event = printEvent;
    vfFrames fr;
    memset(&fr, 0, sizeof(fr));
    if (a->frames[0]) {
        if (vf_makeDirs(a->frames) != 0) {
            fprintf(stderr, "vf-sim: cannot make %s\n", a->frames);
            return 1;
        }
        if (vf_framesMake(&fr, s, 1) < 0) {
            return 1;
        }
        if (s->opt.variation) {
            s->scene->vary(s, &fr.vrng);
        }
        vf_placeDistractors(s, -1);
    }
    s->epoch_us = 0;
    double next_truth = a->truth_every;
    int64_t seq = 0;
    int rc = 0, step = 0;
    vf_printTruth(s);
    if (a->frames[0] && dumpFrames(&fr, s, a->frames, step) < 0) {
        vf_framesFree(&fr);
        return 1;
    }
    char buf[sizeof(a->cmds)];
    snprintf(buf, sizeof(buf), "%s", a->cmds);
    char* save = NULL;
    for (char* tok = strtok_r(buf, ",", &save); tok && !vf_stop; tok = strtok_r(NULL, ",", &save)) {
        step++;
        if (!strncmp(tok, "wait:", 5)) {
            double S;
            if (vf_parseNum(tok + 5, 0, 1e5, &S) != 0) {
                fprintf(stderr, "vf-sim: bad step '%s'\n", tok);
                rc = 2;
                break;
            }
            if (runFor(s, &fw, S, a->truth_every, &next_truth, 0) < 0) {
                rc = 1;
                break;
            }
        } else if (!strncmp(tok, "oracle:", 7)) {
            double N;
            if (vf_parseNum(tok + 7, 1, 1e5, &N) != 0 || !s->scene->oracle) {
                fprintf(stderr, "vf-sim: bad step '%s' (oracle:N is for red_blocks)\n", tok);
                rc = 2;
                break;
            }
            if (runOracle(s, &fw, (int)N, &seq, a->truth_every, &next_truth) < 0) {
                rc = 1;
                break;
            }
        } else {
            int nowait = tok[0] == '+';
            vfFwCmd cmd;
            memset(&cmd, 0, sizeof(cmd));
            char* name = tok + nowait;
            char* at = strchr(name, '@');
            char* hash = strchr(name, '#');
            char* tilde = strchr(name, '~');
            cmd.seq = seq + 1;
            cmd.timeout_ms = 60000;
            if (tilde) {
                *tilde = 0;
                cmd.timeout_ms = atoi(tilde + 1);
            }
            if (at) {
                *at = 0;
                cmd.seq = atoll(at + 1);
            }
            if (hash) {
                *hash = 0;
                cmd.action = atoi(hash + 1);
            }
            snprintf(cmd.name, sizeof(cmd.name), "%s", name);
            if (!hash) {
                for (int i = 0; i < s->scene->naction; i++) {
                    if (!strcmp(cmd.name, s->scene->action[i])) {
                        cmd.action = s->scene->action_id[i];
                    }
                }
            }
            if (cmd.seq > seq) {
                seq = cmd.seq;
            }
            vf_fwCommand(&fw, &cmd);
            if (!nowait && runFor(s, &fw, 120, a->truth_every, &next_truth, 1) < 0) {
                fprintf(stderr, "vf-sim: step '%s' did not finish\n", tok);
                rc = 1;
                break;
            }
            if (!nowait) {
                vf_printTruth(s);
            }
        }
        if (a->frames[0] && dumpFrames(&fr, s, a->frames, step) < 0) {
            rc = 1;
            break;
        }
    }
    vf_printTruth(s);
    vf_framesFree(&fr);
    return rc;
}
