// vf-sim's command line (see args.h).

#include "args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char usage[] =
    "usage: vf-sim [run|script|dataset|info] [options]\n"
    "\n"
    "modes:\n"
    "  run       (default) the simulated robot on LCM: VF_ARM_CMD in; VF_ARM_STATUS,\n"
    "            VF_CAM_<CAMERA> (image_t) and VF_SIM_TRUTH (sim_truth_t) out\n"
    "  script    run --cmds through the firmware without LCM; JSON lines on stdout\n"
    "  dataset   render --n labelled frames into --out (PNG + labels.jsonl + meta.json)\n"
    "  info      print the scene's props, schema hash, actions, truth counters and cameras as JSON\n"
    "  states    --n random states of a declarative scene (--scene-file) with the props and\n"
    "            counters it computes, as JSON lines (the check against core/scene.py)\n"
    "  bench     render --n frames of the start state (cameras in turn, no files) and step\n"
    "            the physics for --duration s; print frames/s and steps/s as JSON\n"
    "\n"
    "options:\n"
    "  --scene red_blocks|cross_road   scene (default red_blocks)\n"
    "  --scene-file FILE     a declarative scene: gen/<task>/scene.vfs, written from the task's\n"
    "                        scene.yaml by python -m verifsa.core.scene compile (docs/sim.md);\n"
    "                        its model scene.xml is read from FILE's folder\n"
    "  --seed N              seed of set-up, disturbance and variation (default 1)\n"
    "  --red N --yellow N    blocks at the start (red_blocks; default 3 and 2)\n"
    "  --add-rate PER_MIN    disturbance: blocks added per minute of sim time (default 0)\n"
    "  --variation on|off    visual variation: lights, colours, noise, blur, glare, occluders (off)\n"
    "  --level K             difficulty 0..3 on top of the variation (default 0 = none; K >= 1\n"
    "                        turns the variation on): white balance, glare, blur, noise, camera\n"
    "                        jitter, distractor blocks (red_blocks), low sun and rain (cross_road)\n"
    "  --cameras LIST        comma-separated: overhead,wrist (red_blocks), street (cross_road);\n"
    "                        'none' for no frames (default: all of the scene's cameras)\n"
    "  --width W --height H  frame size (default 320x240, at most 1280x960)\n"
    "  --fps F               frames per second of sim time, per camera (default 15)\n"
    "  --realtime FACTOR     sim seconds per wall second; 0 = as fast as possible (default 1)\n"
    "  --status-ms MS        run: repeat the arm's latest status on VF_ARM_STATUS every MS of wall\n"
    "                        time, stamped now (a restarted executor learns whether the arm is\n"
    "                        busy: docs/run.md); 0 = only on events (default)\n"
    "  --duration S          stop after S seconds of sim time (default 0 = until a signal)\n"
    "  --lcm-url URL         LCM provider (default udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304)\n"
    "  --can IFACE           run: arm commands and status also on SocketCAN IFACE (docs/can.md)\n"
    "  --key FILE            run: authenticate VF_ARM_CMD and tag VF_ARM_STATUS with the deployment\n"
    "                        key in FILE (core/authkey.py; docs/runtime.md), and the CAN frames with\n"
    "                        their SecOC authenticator (docs/can.md); without: UNAUTHENTICATED\n"
    "  --sender-id N         run: the firmware's id in VF_ARM_STATUS (default 2)\n"
    "  --gl osmesa|egl       headless GL backend (default osmesa)\n"
    "  --shadows on|off      render shadows (default off: 5-15x faster on llvmpipe)\n"
    "  --models DIR          folder with the MJCF scenes (default: the source tree's sim/models)\n"
    "script mode:\n"
    "  --cmds LIST           comma-separated steps: NAME (send, wait for DONE/FAILED),\n"
    "                        +NAME (send without waiting), NAME@SEQ (explicit seq),\n"
    "                        NAME#ID (explicit action id), NAME~MS (timeout, default 60000),\n"
    "                        wait:S (run S seconds),\n"
    "                        oracle:N (red_blocks: the paper's controller on the true props,\n"
    "                        at most N cycles or until no red block is left)\n"
    "  --truth-every S       also print truth every S seconds of sim time\n"
    "  --frames DIR          after each step, write each camera's frame there (PNG) and a\n"
    "                        'frame' JSON line with the camera pose and projected objects\n"
    "dataset mode:\n"
    "  --n N --out DIR       N frames (one scene state each, cameras in turn) into DIR\n"
    "  --poses random|rest   random: states anywhere (default); rest: as an action leaves them\n"
    "                        at its DONE, every camera of a state in turn (calibration)\n";


static int parseOnOff(const char* v, int* out) {
    if (!strcmp(v, "on") || !strcmp(v, "1") || !strcmp(v, "true")) {
        *out = 1;
        return 0;
    }
    if (!strcmp(v, "off") || !strcmp(v, "0") || !strcmp(v, "false")) {
        *out = 0;
        return 0;
    }
    return -1;
}

int vf_parseNum(const char* v, double lo, double hi, double* out) {
    char* end;
    errno = 0;
    double x = strtod(v, &end);
    if (errno || end == v || *end || !(x >= lo && x <= hi)) {
        return -1;
    }
    *out = x;
    return 0;
}

int vf_copyStr(char* dst, size_t n, const char* v) {
    int r = snprintf(dst, n, "%s", v);
    return r < 0 || (size_t)r >= n ? -1 : 0;
}

// Parse argv into a; 0, 1 (help printed), or -1 (message printed).
int vf_parseArgs(int argc, char** argv, vfArgs* a) {
    memset(a, 0, sizeof(*a));
    vf_defaultOptions(&a->opt);
    char decl_dir[VF_PATHLEN] = "";  // --scene-file: its folder holds its model
    int models_given = 0;
    snprintf(a->mode, sizeof(a->mode), "run");
    a->n = 100;
    int i = 1;
    if (argc > 1 && argv[1][0] != '-') {
        if (vf_copyStr(a->mode, sizeof(a->mode), argv[1]) ||
            (strcmp(a->mode, "run") && strcmp(a->mode, "script") && strcmp(a->mode, "dataset") &&
             strcmp(a->mode, "info") && strcmp(a->mode, "bench") && strcmp(a->mode, "states"))) {
            fprintf(stderr, "vf-sim: unknown mode '%s'\n%s", argv[1], usage);
            return -1;
        }
        i = 2;
    }
    for (; i < argc; i++) {
        const char* k = argv[i];
        if (!strcmp(k, "--help") || !strcmp(k, "-h")) {
            fputs(usage, stdout);
            return 1;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "vf-sim: %s needs a value (or is unknown)\n", k);
            return -1;
        }
        const char* v = argv[++i];
        double x = 0;
        int bad = 0;
        vfOptions* o = &a->opt;
        if (!strcmp(k, "--scene")) {
            bad = vf_copyStr(o->scene, sizeof(o->scene), v) || (!vf_findScene(v) && !vf_declScene(v));
        } else if (!strcmp(k, "--scene-file")) {
            char err[512];
            if (vf_declLoad(v, decl_dir, sizeof(decl_dir), err, sizeof(err)) != VF_OK) {
                fprintf(stderr, "vf-sim: %s\n", err);
                return -1;
            }
            bad = vf_copyStr(o->scene, sizeof(o->scene), vf_sceneDecl.name);
        } else if (!strcmp(k, "--seed")) {
            bad = vf_parseNum(v, 0, 9007199254740992.0, &x);
            o->seed = (uint64_t)x;
        } else if (!strcmp(k, "--red")) {
            bad = vf_parseNum(v, 0, VF_MAXBLOCK, &x);
            o->red = (int)x;
        } else if (!strcmp(k, "--yellow")) {
            bad = vf_parseNum(v, 0, VF_MAXBLOCK, &x);
            o->yellow = (int)x;
        } else if (!strcmp(k, "--add-rate")) {
            bad = vf_parseNum(v, 0, 600, &o->add_rate);
        } else if (!strcmp(k, "--variation")) {
            bad = parseOnOff(v, &o->variation);
            a->variation_given = 1;
        } else if (!strcmp(k, "--level")) {
            bad = vf_parseNum(v, 0, VF_MAXLEVEL, &x) || x != (int)x;
            o->level = (int)x;
        } else if (!strcmp(k, "--poses")) {
            bad = strcmp(v, "random") && strcmp(v, "rest");
            a->rest = !strcmp(v, "rest");
        } else if (!strcmp(k, "--shadows")) {
            bad = parseOnOff(v, &o->shadows);
        } else if (!strcmp(k, "--cameras")) {
            bad = vf_copyStr(o->cameras, sizeof(o->cameras), v);
        } else if (!strcmp(k, "--width")) {
            bad = vf_parseNum(v, 16, VF_MAXW, &x);
            o->width = (int)x;
        } else if (!strcmp(k, "--height")) {
            bad = vf_parseNum(v, 16, VF_MAXH, &x);
            o->height = (int)x;
        } else if (!strcmp(k, "--fps")) {
            bad = vf_parseNum(v, 0.1, 200, &o->fps);
        } else if (!strcmp(k, "--realtime")) {
            bad = vf_parseNum(v, 0, 1000, &o->realtime);
        } else if (!strcmp(k, "--status-ms")) {
            bad = vf_parseNum(v, 0, 60000, &a->status_ms);
        } else if (!strcmp(k, "--duration")) {
            bad = vf_parseNum(v, 0, 1e7, &o->duration);
        } else if (!strcmp(k, "--lcm-url")) {
            bad = vf_copyStr(o->lcm_url, sizeof(o->lcm_url), v);
        } else if (!strcmp(k, "--gl")) {
            bad = strcmp(v, "osmesa") && strcmp(v, "egl");
            o->gl = !strcmp(v, "egl") ? VF_GL_EGL : VF_GL_OSMESA;
        } else if (!strcmp(k, "--models")) {
            bad = vf_copyStr(o->models, sizeof(o->models), v);
            models_given = 1;
        } else if (!strcmp(k, "--cmds")) {
            bad = vf_copyStr(a->cmds, sizeof(a->cmds), v);
        } else if (!strcmp(k, "--truth-every")) {
            bad = vf_parseNum(v, 0, 1e6, &a->truth_every);
        } else if (!strcmp(k, "--frames")) {
            bad = vf_copyStr(a->frames, sizeof(a->frames), v);
        } else if (!strcmp(k, "--n")) {
            bad = vf_parseNum(v, 1, 1e7, &x);
            a->n = (int)x;
        } else if (!strcmp(k, "--out")) {
            bad = vf_copyStr(a->out, sizeof(a->out), v);
        } else if (!strcmp(k, "--can")) {
            bad = vf_copyStr(a->can, sizeof(a->can), v);
        } else if (!strcmp(k, "--key")) {
            bad = vf_copyStr(a->key, sizeof(a->key), v) || !v[0];
        } else if (!strcmp(k, "--sender-id")) {
            bad = vf_parseNum(v, 1, 2147483647.0, &x);
            a->sender_id = (int)x;
        } else {
            fprintf(stderr, "vf-sim: unknown option %s\n%s", k, usage);
            return -1;
        }
        if (bad) {
            fprintf(stderr, "vf-sim: bad value for %s: '%.200s'\n", k, v);
            return -1;
        }
    }
    // the levels build on the variation: --level K >= 1 turns it on; with it off explicitly, refuse
    if (a->opt.level > 0) {
        if (a->variation_given && !a->opt.variation) {
            fprintf(stderr, "vf-sim: --level %d adds to the visual variation; drop --variation off\n", a->opt.level);
            return -1;
        }
        a->opt.variation = 1;
    }
    if (decl_dir[0] && !models_given && vf_copyStr(a->opt.models, sizeof(a->opt.models), decl_dir)) {
        fprintf(stderr, "vf-sim: --scene-file folder too long\n");
        return -1;
    }
    return 0;
}
