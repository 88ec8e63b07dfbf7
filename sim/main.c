// vf-sim: the modes (the command line is args.c, the JSON writer json.c, the scenes behind vfScene).
//   run      the robot stand-in: LCM commands in, status, camera frames and truth out, paced
//   script   commands from the command line through the same firmware, truth as JSON lines
//   dataset  N labelled frames (PNG + labels.jsonl) with the visual variation, fast
//   info     the scene's props, schema hash, actions and cameras as JSON
//   bench    frames/s and physics steps/s of the start state
// Exit status: 0 ok, 1 runtime failure, 2 bad usage, 70 MuJoCo error.

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "args.h"
#include "can_endpoint.h"
#include "firmware.h"
#include "json.h"
#include "lcm_io.h"
#include "vfsim.h"

static volatile sig_atomic_t g_stop = 0;  // set by SIGINT/SIGTERM: end the loop cleanly

static void onSignal(int sig) {
    (void)sig;
    g_stop = 1;
}

// Resolve the camera list into ids; the count, or -1 (message printed).
static int parseCameras(const vfSim* s, const char* list, int* cam, char names[][32]) {
    const char* src = list[0] ? list : s->scene->cameras;
    if (!strcmp(src, "none")) {
        return 0;
    }
    char buf[128];
    snprintf(buf, sizeof(buf), "%s", src);
    int n = 0;
    for (char* tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        if (n == VF_MAXCAM) {
            fprintf(stderr, "vf-sim: at most %d cameras\n", VF_MAXCAM);
            return -1;
        }
        cam[n] = mj_name2id(s->m, mjOBJ_CAMERA, tok);
        if (cam[n] < 0) {
            fprintf(stderr, "vf-sim: scene %s has no camera '%s' (has: %s)\n", s->scene->name, tok, s->scene->cameras);
            return -1;
        }
        snprintf(names[n], 32, "%s", tok);
        n++;
    }
    return n;
}

// mkdir -p: make dir and its missing parents; 0, or -1 with errno set.
static int makeDirs(const char* dir) {
    char buf[VF_PATHLEN];
    if (vf_copyStr(buf, sizeof(buf), dir) != 0) {
        errno = ENAMETOOLONG;
        return -1;
    }
    for (char* p = buf + 1;; p++) {
        if (*p == '/' || *p == 0) {
            char c = *p;
            *p = 0;
            if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
                return -1;
            }
            *p = c;
            if (!c) {
                return 0;
            }
        }
    }
}

//---------------------------------- frames --------------------------------------------------------

typedef struct {
    int ncam;                       // cameras
    int cam[VF_MAXCAM];             // their ids
    char name[VF_MAXCAM][32];       // their names
    vfRender* render;               // renderer, NULL without cameras
    unsigned char* rgb;             // frame buffer (VF_MAXW x VF_MAXH x 3)
    int* seg;                       // segmentation buffer (VF_MAXW x VF_MAXH)
    vfRng vrng;                     // variation stream
    vfRng lrng;                     // difficulty level stream (jitter, image effects)
    double shot_pos[VF_MAXCAM][3];  // camera pose of each camera's last frame (jitter included)
    double shot_mat[VF_MAXCAM][9];
} vfFrames;

static int framesMake(vfFrames* fr, vfSim* s, int need_seg) {
    memset(fr, 0, sizeof(*fr));
    fr->ncam = parseCameras(s, s->opt.cameras, fr->cam, fr->name);
    if (fr->ncam < 0) {
        return VF_EARG;
    }
    vf_rngSeed(&fr->vrng, s->opt.seed, 2);
    vf_rngSeed(&fr->lrng, s->opt.seed, 4);
    if (fr->ncam == 0) {
        return VF_OK;
    }
    for (int i = 0; i < s->m->nlight; i++) {
        s->m->light_castshadow[i] = (mjtByte)s->opt.shadows;
    }
    char err[256];
    fr->render = vf_renderMake(s->m, s->opt.gl, s->opt.shadows, err, sizeof(err));
    if (!fr->render) {
        fprintf(stderr, "vf-sim: rendering (%s): %s\n", s->opt.gl == VF_GL_EGL ? "egl" : "osmesa", err);
        return VF_EGL;
    }
    fr->rgb = malloc((size_t)VF_MAXW * VF_MAXH * 3);
    fr->seg = need_seg ? malloc((size_t)VF_MAXW * VF_MAXH * sizeof(int)) : NULL;
    if (!fr->rgb || (need_seg && !fr->seg)) {
        fprintf(stderr, "vf-sim: out of memory\n");
        return VF_EGL;
    }
    return VF_OK;
}

static void framesFree(vfFrames* fr) {
    vf_renderFree(fr->render);
    free(fr->rgb);
    free(fr->seg);
    memset(fr, 0, sizeof(*fr));
}

// Render camera k with labels into fr->rgb and obj; the number of objects, or VF_EGL.
static int framesShoot(vfFrames* fr, vfSim* s, int k, vfObject* obj) {
    int w = s->opt.width, h = s->opt.height, c = fr->cam[k];
    mjtNum* pos = s->d->cam_xpos + 3 * c;
    mjtNum* mat = s->d->cam_xmat + 9 * c;
    // camera jitter (levels): the frame and its labels see the jittered pose, the truth never
    double keep_pos[3], keep_mat[9];
    mju_copy(keep_pos, pos, 3);
    mju_copy(keep_mat, mat, 9);
    if (s->opt.level > 0) {
        vf_renderJitter(pos, mat, s->opt.level, &fr->lrng);
    }
    mju_copy(fr->shot_pos[k], pos, 3);
    mju_copy(fr->shot_mat[k], mat, 9);
    int rc = vf_renderCamera(fr->render, s->m, s->d, c, w, h, fr->rgb, fr->seg);
    int n = rc < 0 ? 0 : s->scene->objects(s, obj, VF_MAXOBJ);
    if (rc >= 0) {
        vf_labelObjects(s, c, w, h, fr->seg, obj, n);
    }
    mju_copy(pos, keep_pos, 3);
    mju_copy(mat, keep_mat, 9);
    if (rc < 0) {
        fprintf(stderr, "vf-sim: rendering camera %s failed\n", fr->name[k]);
        return VF_EGL;
    }
    if (s->opt.variation) {
        vf_renderVary(fr->rgb, w, h, &fr->vrng, obj, n);
    }
    vf_renderLevel(fr->rgb, w, h, s->opt.level, s->scene->outdoor, &fr->lrng, obj, n);
    return n;
}

// The level's distractors (scene hook), from their own stream: (seed, 3) once per run, or
// (seed, 0x300000000 + state) per dataset state; the set-up and disturbance streams never change.
static void placeDistractors(vfSim* s, int64_t state) {
    if (s->opt.level <= 0 || !s->scene->distract) {
        return;
    }
    vfRng r;
    vf_rngSeed(&r, s->opt.seed, state < 0 ? 3 : 0x300000000ULL + (uint64_t)state);
    s->scene->distract(s, &r, s->opt.level);
}

//---------------------------------- run mode ------------------------------------------------------

static int runMode(vfSim* s, const char* can_iface, const char* key, int sender_id, double status_ms) {
    vfFirmware fw;
    vf_fwInit(&fw, s);
    char err[256];
    vfLcm* l = vf_lcmMake(s->opt.lcm_url, &fw, err, sizeof(err));
    if (!l) {
        fprintf(stderr, "vf-sim: LCM: %s\n", err);
        return 1;
    }
    if (vf_lcmAuth(l, key[0] ? key : NULL, sender_id, 30000000, err, sizeof(err)) < 0) {
        fprintf(stderr, "vf-sim: --key: %s\n", err);
        vf_lcmFree(l);
        return 2;
    }
    if (!key[0]) {
        fprintf(stderr,
                "vf-sim: WARNING: running UNAUTHENTICATED (no --key): any host on the network can "
                "command the arm\n");
    }
    vfCan* can = NULL;  // --can: commands and status also on SocketCAN (can_endpoint.h)
    if (can_iface[0]) {
        can = vf_canMake(can_iface, &fw, 1, key[0] ? key : NULL, err, sizeof(err));
        if (!can) {
            fprintf(stderr, "vf-sim: CAN: %s\n", err);
            vf_lcmFree(l);
            return 1;
        }
    }
    vfFrames fr;
    if (framesMake(&fr, s, 0) < 0) {
        vf_canFree(can);
        vf_lcmFree(l);
        return 1;
    }
    if (s->opt.variation) {
        s->scene->vary(s, &fr.vrng);
    }
    placeDistractors(s, -1);
    int rc = 0;
    int64_t frame_seq[VF_MAXCAM] = {0}, truth_seq = 0, nframes = 0;
    vfObject obj[VF_MAXOBJ];
    double period = 1.0 / s->opt.fps, next_frame = 0;
    s->epoch_us = vf_wallUs();
    s->wall_stamps = s->opt.realtime > 0;  // paced: stamps are the wall clock (vfsim.h)
    s->tick_us = s->epoch_us;
    double mono0 = vf_monoS();
    double next_status = mono0;  // --status-ms: the next repeat of the arm's latest status
    fprintf(stderr, "vf-sim: %s seed %llu on %s, %d camera(s) %dx%d at %.0f fps, realtime %.2f\n", s->scene->name,
            (unsigned long long)s->opt.seed, s->opt.lcm_url, fr.ncam, s->opt.width, s->opt.height, s->opt.fps,
            s->opt.realtime);
    while (!g_stop) {
        if (s->opt.duration > 0 && s->d->time >= s->opt.duration - 1e-9) {
            break;
        }
        double wait = s->opt.realtime > 0 ? mono0 + s->d->time / s->opt.realtime - vf_monoS() : 0;
        if (can && vf_canHandle(can, wait) < 0) {
            fprintf(stderr, "vf-sim: CAN receive failed\n");
            rc = 1;
            break;
        }
        if (vf_lcmHandle(l, can ? 0 : wait) < 0) {
            fprintf(stderr, "vf-sim: LCM receive failed\n");
            rc = 1;
            break;
        }
        if (g_stop) {
            break;
        }
        s->tick_us = vf_wallUs();  // one stamp for everything this tick sends (vfsim.h)
        if (vf_simTick(s) < 0) {
            rc = 1;
            break;
        }
        vf_fwTick(&fw);
        if (status_ms > 0 && vf_monoS() >= next_status) {
            next_status = vf_monoS() + status_ms / 1000.0;
            vf_lcmStatusRepeat(l, vf_wallUs());
        }
        int truth_now = s->dirty;
        if (s->d->time + 1e-9 >= next_frame) {
            next_frame += period;
            truth_now = 1;
            int64_t utime = vf_simUtime(s);
            for (int k = 0; k < fr.ncam; k++) {
                if (framesShoot(&fr, s, k, obj) < 0) {
                    rc = 1;
                    break;
                }
                if (vf_lcmImage(l, fr.name[k], utime, ++frame_seq[k], s->opt.width, s->opt.height, fr.rgb) < 0) {
                    fprintf(stderr, "vf-sim: publish frame failed\n");
                }
                nframes++;
            }
            if (rc) {
                break;
            }
        }
        if (truth_now) {
            vfTruth t;
            vf_simTruth(s, &t);
            if (vf_lcmTruth(l, s, &t, ++truth_seq) < 0) {
                fprintf(stderr, "vf-sim: publish truth failed\n");
            }
            s->dirty = 0;
        }
    }
    double wall = vf_monoS() - mono0;
    fprintf(stderr, "vf-sim: stopped%s\n", g_stop ? " (signal)" : "");
    // summary on stdout (JSON), for benchmarks and logs
    printf("{\"type\": \"summary\", \"sim_time\": %.3f, \"wall\": %.3f, \"realtime_factor\": %.3f, "
           "\"frames\": %lld, \"published\": %lld, \"publish_errors\": %lld, \"accepted\": %lld, "
           "\"refused\": %lld, \"done\": %lld, \"failed\": %lld, \"auth\": %d, \"rej_auth\": %lld, "
           "\"rej_mac\": %lld, \"rej_replay\": %lld}\n",
           s->d->time, wall, wall > 0 ? s->d->time / wall : 0, (long long)nframes, (long long)vf_lcmPublished(l),
           (long long)vf_lcmErrors(l), (long long)fw.accepted, (long long)fw.refused, (long long)fw.done,
           (long long)fw.failed, key[0] ? 1 : 0, (long long)vf_lcmRejects(l).auth, (long long)vf_lcmRejects(l).mac,
           (long long)vf_lcmRejects(l).replay);
    fflush(stdout);
    framesFree(&fr);
    vf_canFree(can);
    vf_lcmFree(l);
    return rc;
}

//---------------------------------- script mode ---------------------------------------------------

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
        int n = framesShoot(fr, s, k, obj);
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
    while (!g_stop && s->d->time < end - 1e-9) {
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
    for (int k = 0; k < n && !g_stop; k++) {                   // bounded: n cycles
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

static int scriptMode(vfSim* s, const vfArgs* a) {
    vfFirmware fw;
    vf_fwInit(&fw, s);
    if (vf_fwAddSink(&fw, printStatus, NULL) != 0) {
        return 1;
    }
    s->on_event = printEvent;
    vfFrames fr;
    memset(&fr, 0, sizeof(fr));
    if (a->frames[0]) {
        if (makeDirs(a->frames) != 0) {
            fprintf(stderr, "vf-sim: cannot make %s\n", a->frames);
            return 1;
        }
        if (framesMake(&fr, s, 1) < 0) {
            return 1;
        }
        if (s->opt.variation) {
            s->scene->vary(s, &fr.vrng);
        }
        placeDistractors(s, -1);
    }
    s->epoch_us = 0;
    double next_truth = a->truth_every;
    int64_t seq = 0;
    int rc = 0, step = 0;
    vf_printTruth(s);
    if (a->frames[0] && dumpFrames(&fr, s, a->frames, step) < 0) {
        framesFree(&fr);
        return 1;
    }
    char buf[sizeof(a->cmds)];
    snprintf(buf, sizeof(buf), "%s", a->cmds);
    char* save = NULL;
    for (char* tok = strtok_r(buf, ",", &save); tok && !g_stop; tok = strtok_r(NULL, ",", &save)) {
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
    framesFree(&fr);
    return rc;
}

//---------------------------------- dataset mode --------------------------------------------------

static int datasetMode(vfSim* s, const vfArgs* a) {
    if (!a->out[0]) {
        fprintf(stderr, "vf-sim: dataset needs --out DIR\n");
        return 2;
    }
    if (makeDirs(a->out) != 0) {
        fprintf(stderr, "vf-sim: cannot make %s: %s\n", a->out, strerror(errno));
        return 1;
    }
    vfFrames fr;
    if (framesMake(&fr, s, 1) < 0) {
        return 1;
    }
    if (fr.ncam == 0) {
        fprintf(stderr, "vf-sim: dataset needs a camera\n");
        return 2;
    }
    char path[VF_PATHLEN + 64];
    snprintf(path, sizeof(path), "%s/meta.json", a->out);
    FILE* meta = fopen(path, "w");
    if (!meta) {
        fprintf(stderr, "vf-sim: cannot write %s\n", path);
        framesFree(&fr);
        return 1;
    }
    fprintf(meta,
            "{\"format\": \"verifsa.simdata/1\", \"scene\": \"%s\", \"n\": %d, \"seed\": %llu, "
            "\"variation\": %s, \"level\": %d, \"poses\": \"%s\", \"width\": %d, \"height\": %d, "
            "\"schema\": \"0x%016llx\", \"props\": [",
            s->scene->name, a->n, (unsigned long long)s->opt.seed, s->opt.variation ? "true" : "false", s->opt.level,
            a->rest ? "rest" : "random", s->opt.width, s->opt.height, (unsigned long long)vf_schemaHash(s->scene));
    for (int i = 0; i < s->scene->nprops; i++) {
        fprintf(meta, "%s\"%s\"", i ? ", " : "", s->scene->props[i]);
    }
    fprintf(meta, "], \"cameras\": [");
    for (int k = 0; k < fr.ncam; k++) {
        fprintf(meta, "%s\"%s\"", k ? ", " : "", fr.name[k]);
    }
    fprintf(meta, "], \"mujoco\": \"%s\"}\n", mj_versionString());
    if (fclose(meta) != 0) {
        fprintf(stderr, "vf-sim: cannot write %s\n", path);
        framesFree(&fr);
        return 1;
    }
    snprintf(path, sizeof(path), "%s/labels.jsonl", a->out);
    FILE* lab = fopen(path, "w");
    if (!lab) {
        fprintf(stderr, "vf-sim: cannot write %s\n", path);
        framesFree(&fr);
        return 1;
    }
    int rc = 0;
    double t0 = vf_monoS();
    vfObject obj[VF_MAXOBJ];
    for (int i = 0; i < a->n && !g_stop; i++) {
        // frame i depends on (seed, i) only; with --poses rest, the cameras see state i / ncam in turn
        int state = a->rest ? i / fr.ncam : i;
        vf_rngSeed(&fr.vrng, s->opt.seed, 0x100000000ULL + (uint64_t)i);
        vf_rngSeed(&fr.lrng, s->opt.seed, 0x200000000ULL + (uint64_t)i);
        if (!a->rest || i % fr.ncam == 0) {
            vfRng r;
            vf_rngSeed(&r, s->opt.seed, (a->rest ? 0x400000000ULL : 1000) + (uint64_t)state);
            if (s->opt.variation) {
                s->scene->vary(s, &r);
            }
            if ((a->rest ? s->scene->rest(s, &r) : s->scene->randomize(s, &r)) < 0) {
                fprintf(stderr, "vf-sim: scene state %d failed\n", state);
                rc = 1;
                break;
            }
            placeDistractors(s, state);
        }
        int k = i % fr.ncam;
        int n = framesShoot(&fr, s, k, obj);
        if (n < 0) {
            rc = 1;
            break;
        }
        char file[64];
        snprintf(file, sizeof(file), "%06d_%s.png", i, fr.name[k]);
        snprintf(path, sizeof(path), "%s/%s", a->out, file);
        if (vf_writePNG(path, fr.rgb, s->opt.width, s->opt.height) < 0) {
            fprintf(stderr, "vf-sim: cannot write %s\n", path);
            rc = 1;
            break;
        }
        vfTruth t;
        vf_simTruth(s, &t);
        fprintf(lab,
                "{\"file\": \"%s\", \"frame\": %d, \"state\": %d, \"camera\": \"%s\", "
                "\"variation\": %s, \"level\": %d, ",
                file, i, state, fr.name[k], s->opt.variation ? "true" : "false", s->opt.level);
        vf_jsonProps(lab, s->scene, &t);
        fprintf(lab, ", \"targeted\": %d, ", t.targeted);
        vf_jsonObjects(lab, obj, n, 1);
        fprintf(lab, ", ");
        vf_jsonCamera(lab, s, fr.cam[k], fr.shot_pos[k], fr.shot_mat[k], s->opt.width, s->opt.height);
        fprintf(lab, "}\n");
    }
    if (fclose(lab) != 0) {
        fprintf(stderr, "vf-sim: cannot write labels\n");
        rc = 1;
    }
    double dt = vf_monoS() - t0;
    printf("{\"type\": \"dataset\", \"frames\": %d, \"seconds\": %.3f, \"fps\": %.1f, \"out\": ", a->n, dt,
           dt > 0 ? a->n / dt : 0);
    vf_jsonStr(stdout, a->out);
    printf("}\n");
    framesFree(&fr);
    return rc;
}

//---------------------------------- bench ---------------------------------------------------------

static int benchMode(vfSim* s, const vfArgs* a) {
    vfFrames fr;
    if (framesMake(&fr, s, 0) < 0) {
        return 1;
    }
    double fps = 0;
    if (fr.ncam > 0) {
        vfObject obj[VF_MAXOBJ];
        if (framesShoot(&fr, s, 0, obj) < 0) {  // warm-up: shaders, textures
            framesFree(&fr);
            return 1;
        }
        double t0 = vf_monoS();
        for (int i = 0; i < a->n && !g_stop; i++) {
            if (framesShoot(&fr, s, i % fr.ncam, obj) < 0) {
                framesFree(&fr);
                return 1;
            }
        }
        double dt = vf_monoS() - t0;
        fps = dt > 0 ? a->n / dt : 0;
    }
    int ncam = fr.ncam;
    framesFree(&fr);
    double steps = 0;
    if (s->opt.duration > 0) {
        double t0 = vf_monoS(), sim0 = s->d->time;
        while (!g_stop && s->d->time - sim0 < s->opt.duration) {
            if (vf_simTick(s) < 0) {
                return 1;
            }
        }
        double dt = vf_monoS() - t0;
        steps = dt > 0 ? (s->d->time - sim0) / s->m->opt.timestep / dt : 0;
    }
    printf("{\"type\": \"bench\", \"frames\": %d, \"fps\": %.1f, \"steps_per_s\": %.0f, "
           "\"width\": %d, \"height\": %d, \"shadows\": %s, \"cameras\": %d}\n",
           ncam > 0 ? a->n : 0, fps, steps, s->opt.width, s->opt.height, s->opt.shadows ? "true" : "false", ncam);
    return 0;
}

//---------------------------------- info ----------------------------------------------------------

static int infoMode(const vfSim* s) {
    const vfScene* sc = s->scene;
    uint64_t h = vf_schemaHash(sc);
    printf("{\"scene\": \"%s\", \"model\": \"%s\", \"mujoco\": \"%s\", \"props\": [", sc->name, sc->model,
           mj_versionString());
    for (int i = 0; i < sc->nprops; i++) {
        printf("%s\"%s\"", i ? ", " : "", sc->props[i]);
    }
    printf("], \"schema\": \"0x%016llx\", \"schema_signed\": %lld, \"actions\": [", (unsigned long long)h,
           (long long)(int64_t)h);
    for (int i = 0; i < sc->naction; i++) {
        printf("%s{\"name\": \"%s\", \"id\": %d}", i ? ", " : "", sc->action[i], sc->action_id[i]);
    }
    printf("], \"cameras\": \"%s\", \"timestep\": %g}\n", sc->cameras, s->m->opt.timestep);
    return 0;
}

//---------------------------------- main ----------------------------------------------------------

int main(int argc, char** argv) {
    vf_installHandlers();
    vfArgs a;
    int pr = vf_parseArgs(argc, argv, &a);
    if (pr != 0) {
        return pr > 0 ? 0 : 2;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = onSignal;
    if (sigemptyset(&sa.sa_mask) != 0 || sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        perror("vf-sim: sigaction");
        return 1;
    }
    if (mj_version() != mjVERSION_HEADER) {
        fprintf(stderr, "vf-sim: MuJoCo library %d does not match headers %d\n", mj_version(), mjVERSION_HEADER);
        return 1;
    }
    const vfScene* scene = vf_findScene(a.opt.scene);
    vfSim s;
    char err[512];
    int r = vf_simMake(&s, scene, &a.opt, err, sizeof(err));
    if (r < 0) {
        fprintf(stderr, "vf-sim: %s\n", err);
        vf_simFree(&s);
        return r == VF_EARG || r == VF_ESCENE ? 2 : 1;
    }
    int rc;
    if (!strcmp(a.mode, "info")) {
        rc = infoMode(&s);
    } else if (!strcmp(a.mode, "script")) {
        rc = scriptMode(&s, &a);
    } else if (!strcmp(a.mode, "dataset")) {
        rc = datasetMode(&s, &a);
    } else if (!strcmp(a.mode, "bench")) {
        rc = benchMode(&s, &a);
    } else {
        rc = runMode(&s, a.can, a.key, a.sender_id, a.status_ms);
    }
    vf_simFree(&s);
    if (fflush(stdout) != 0) {
        return 1;
    }
    return rc;
}
