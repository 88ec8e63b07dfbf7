// vf-sim: the modes (the command line is args.c, the JSON writer json.c, the scenes behind vfScene).
//   run      the robot stand-in: LCM commands in, status, camera frames and truth out, paced
//   script   commands from the command line through the same firmware, truth as JSON lines
//   dataset  N labelled frames (PNG + labels.jsonl) with the visual variation, fast
//   info     the scene's props, schema hash, actions and cameras as JSON
//   bench    frames/s and physics steps/s of the start state
// Exit status: 0 ok, 1 runtime failure, 2 bad usage, 70 MuJoCo error.
// This file is the dispatcher: signals, the MuJoCo version check, the scene, then one mode
// (mode_run.c, mode_script.c, mode_dataset.c, mode_bench.c, mode_info.c; frames.c is shared).

#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "args.h"
#include "modes.h"
#include "vfsim.h"

volatile sig_atomic_t vf_stop = 0;  // set by SIGINT/SIGTERM: end the loop cleanly

static void onSignal(int sig) {
    (void)sig;
    vf_stop = 1;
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
    if (!scene) {
        scene = vf_declScene(a.opt.scene);  // --scene-file (scene_decl.c)
    }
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
        rc = vf_infoMode(&s, &a);
    } else if (!strcmp(a.mode, "script")) {
        rc = vf_scriptMode(&s, &a);
    } else if (!strcmp(a.mode, "dataset")) {
        rc = vf_datasetMode(&s, &a);
    } else if (!strcmp(a.mode, "states")) {
        rc = vf_statesMode(&s, &a);
    } else if (!strcmp(a.mode, "bench")) {
        rc = vf_benchMode(&s, &a);
    } else {
        rc = vf_runMode(&s, &a);
    }
    vf_simFree(&s);
    if (fflush(stdout) != 0) {
        return 1;
    }
    return rc;
}
