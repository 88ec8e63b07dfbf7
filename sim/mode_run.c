// vf-sim run mode: the robot stand-in; LCM (and with --can SocketCAN) commands in, status, camera
// frames and truth out, paced by --realtime, a JSON summary on stdout at the end (modes.h).

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../can/vf_key.h"
#include "can_endpoint.h"
#include "firmware.h"
#include "lcm_io.h"
#include "modes.h"

int vf_runMode(vfSim* s, const vfArgs* a) {
    const char* can_iface = a->can;
    const char* key = a->key;
    int sender_id = a->sender_id;
    double status_ms = a->status_ms;
    vfFirmware fw;
    vf_fwInit(&fw, s);
    char err[256];
    vfLcm* l = vf_lcmMake(s->opt.lcm_url, &fw, err, sizeof(err));
    if (!l) {
        fprintf(stderr, "vf-sim: LCM: %s\n", err);
        return 1;
    }
    if (vf_lcmAuth(l, key[0] ? key : NULL, sender_id, VFK_FRESH_US_DEFAULT, err, sizeof(err)) < 0) {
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
    if (vf_framesMake(&fr, s, 0) < 0) {
        vf_canFree(can);
        vf_lcmFree(l);
        return 1;
    }
    if (s->opt.variation) {
        s->scene->vary(s, &fr.vrng);
    }
    vf_placeDistractors(s, -1);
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
    while (!vf_stop) {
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
        if (vf_stop) {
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
                if (vf_framesShoot(&fr, s, k, obj) < 0) {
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
    fprintf(stderr, "vf-sim: stopped%s\n", vf_stop ? " (signal)" : "");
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
    vf_framesFree(&fr);
    vf_canFree(can);
    vf_lcmFree(l);
    return rc;
}
