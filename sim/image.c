// Image space: what is done to a rendered frame before it is published. The visual variation
// (occluders, glare, blur, sensor noise: --variation) and the difficulty levels on top of it
// (white balance, exposure, low sun, specular glare, rain, stronger blur and noise, camera jitter:
// --level), all drawn from the caller's seeded streams so a seed gives the same bytes.

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "vfsim.h"

#define VF_NOISE_N 65536  // noise table size (a power of 2)
#define VF_HAZE_N  2048   // low-sun haze: distances tabulated [px] (> the frame diagonal)

//---------------------------------- visual variation (image space) --------------------------------

static unsigned char clampByte(double v) { return v < 0 ? 0 : v > 255 ? 255 : (unsigned char)lround(v); }

static int boxInView(const vfObject* o) { return o->box[2] > o->box[0] && o->box[3] > o->box[1]; }

// Box filter of (2r+1)^2 pixels, edges clamped, rounded; separable, with running sums: row
// sums, then column sums of those (integer, so any order of the additions gives the same bytes).
static void boxBlur(unsigned char* rgb, int width, int height, int r) {
    size_t n = (size_t)width * height * 3;
    int w3 = width * 3, area = (2 * r + 1) * (2 * r + 1);
    uint16_t* rows = malloc(n * sizeof(uint16_t));
    int* col = malloc((size_t)w3 * sizeof(int));
    unsigned char* mean = malloc((size_t)area * 255 + 1);  // rounded sum / area (a division per byte
    if (!rows || !col || !mean) {                          // cost more than the whole filter)
        free(rows);
        free(col);
        free(mean);
        return;
    }
    for (int v = 0; v <= area * 255; v++) {
        mean[v] = (unsigned char)((v + area / 2) / area);
    }
    for (int y = 0; y < height; y++) {
        const unsigned char* src = rgb + (size_t)y * w3;
        uint16_t* dst = rows + (size_t)y * w3;
        for (int c = 0; c < 3; c++) {
            int sum = 0;
            for (int k = -r; k <= r; k++) {
                sum += src[3 * (k < 0 ? 0 : k >= width ? width - 1 : k) + c];
            }
            for (int x = 0; x < width; x++) {
                dst[3 * x + c] = (uint16_t)sum;
                int in = x + r + 1, out = x - r;
                sum += src[3 * (in >= width ? width - 1 : in) + c] - src[3 * (out < 0 ? 0 : out) + c];
            }
        }
    }
    for (int i = 0; i < w3; i++) {
        col[i] = 0;
    }
    for (int k = -r; k <= r; k++) {
        const uint16_t* row = rows + (size_t)(k < 0 ? 0 : k >= height ? height - 1 : k) * w3;
        for (int i = 0; i < w3; i++) {
            col[i] += row[i];
        }
    }
    for (int y = 0; y < height; y++) {
        unsigned char* dst = rgb + (size_t)y * w3;
        int in = y + r + 1, out = y - r;
        const uint16_t* rin = rows + (size_t)(in >= height ? height - 1 : in) * w3;
        const uint16_t* rout = rows + (size_t)(out < 0 ? 0 : out) * w3;
        for (int i = 0; i < w3; i++) {
            dst[i] = mean[col[i]];
            col[i] += rin[i] - rout[i];
        }
    }
    free(rows);
    free(col);
    free(mean);
}

// Gaussian sensor noise of sigma [grey levels] on n bytes: samples from a fixed table of N(0,1)
// in 1/256 steps, indexed by a xorshift stream from seed (a normal per byte cost 20 ms a frame).
static void addNoise(unsigned char* rgb, size_t n, double sigma, uint64_t seed) {
    static int16_t table[VF_NOISE_N];
    static int table_made = 0;
    if (!table_made) {
        vfRng tr;
        vf_rngSeed(&tr, 0x6E6F697365ULL, 0);
        for (int i = 0; i < VF_NOISE_N; i++) {
            double g = vf_rngNormal(&tr);
            g = g > 4 ? 4 : g < -4 ? -4 : g;
            table[i] = (int16_t)lround(256 * g);
        }
        table_made = 1;
    }
    int sig = (int)lround(256 * sigma);  // sigma in 1/256
    uint64_t x = seed | 1;
    for (size_t i = 0; i < n; i++) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        int v = rgb[i] + ((table[x & (VF_NOISE_N - 1)] * sig) >> 16);
        rgb[i] = (unsigned char)(v < 0 ? 0 : v > 255 ? 255 : v);
    }
}

// A bright spot with a Gaussian fall-off at (cx, cy), radius rad [px], peak amp; tint scales
// the added light per channel. Marks the objects whose box it reaches (within 1.5 rad).
static void glareSpot(unsigned char* rgb, int width, int height, double cx, double cy, double rad, double amp,
                      const double tint[3], vfObject* obj, int nobj) {
    int x0 = (int)fmax(0, cx - 3 * rad), x1 = (int)fmin(width, cx + 3 * rad);
    int y0 = (int)fmax(0, cy - 3 * rad), y1 = (int)fmin(height, cy + 3 * rad);
    for (int y = y0; y < y1; y++) {
        for (int x = x0; x < x1; x++) {
            double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (rad * rad);
            double add = amp * exp(-0.5 * r2);
            unsigned char* p = rgb + 3 * ((size_t)y * width + x);
            for (int k = 0; k < 3; k++) {
                p[k] = clampByte(p[k] + add * tint[k]);
            }
        }
    }
    for (int i = 0; i < nobj; i++) {
        vfObject* q = obj + i;
        if (!boxInView(q)) {
            continue;
        }
        double qx = fmin(fmax(cx, q->box[0]), q->box[2]), qy = fmin(fmax(cy, q->box[1]), q->box[3]);
        if ((qx - cx) * (qx - cx) + (qy - cy) * (qy - cy) < 1.5 * 1.5 * rad * rad) {
            q->glare = 1;
        }
    }
}

void vf_renderVary(unsigned char* rgb, int width, int height, vfRng* vr, vfObject* obj, int nobj) {
    // occluder: a flat rectangle (a hand, a tool) over part of one object, now and then
    if (nobj > 0 && vf_rngUniform(vr) < 0.12) {
        vfObject* o = obj + vf_rngInt(vr, nobj);
        if (boxInView(o)) {
            double bw = o->box[2] - o->box[0], bh = o->box[3] - o->box[1];
            double frac = vf_rngRange(vr, 0.3, 0.6);
            int side = vf_rngInt(vr, 4);
            double x0 = o->box[0] - 0.5 * bw, x1 = o->box[2] + 0.5 * bw;
            double y0 = o->box[1] - 0.5 * bh, y1 = o->box[3] + 0.5 * bh;
            if (side == 0) x1 = o->box[0] + frac * bw;
            if (side == 1) x0 = o->box[2] - frac * bw;
            if (side == 2) y1 = o->box[1] + frac * bh;
            if (side == 3) y0 = o->box[3] - frac * bh;
            double shade = vf_rngRange(vr, 0.3, 0.9);
            unsigned char c[3] = {clampByte(255 * shade), clampByte(230 * shade), clampByte(200 * shade)};
            for (int y = (int)fmax(0, y0); y < (int)fmin(height, y1); y++) {
                for (int x = (int)fmax(0, x0); x < (int)fmin(width, x1); x++) {
                    memcpy(rgb + 3 * ((size_t)y * width + x), c, 3);
                }
            }
            for (int i = 0; i < nobj; i++) {
                vfObject* q = obj + i;
                if (boxInView(q) && q->box[0] < x1 && q->box[2] > x0 && q->box[1] < y1 && q->box[3] > y0) {
                    q->occluded = 1;
                }
            }
        }
    }

    // glare: a bright spot with a Gaussian fall-off, often on an object
    if (vf_rngUniform(vr) < 0.12) {
        double cx = vf_rngRange(vr, 0, width), cy = vf_rngRange(vr, 0, height);
        if (nobj > 0 && vf_rngUniform(vr) < 0.6) {
            vfObject* o = obj + vf_rngInt(vr, nobj);
            if (boxInView(o)) {
                cx = 0.5 * (o->box[0] + o->box[2]);
                cy = 0.5 * (o->box[1] + o->box[3]);
            }
        }
        double rad = vf_rngRange(vr, 0.05, 0.2) * height, amp = vf_rngRange(vr, 120, 230);
        static const double white[3] = {1, 1, 1};
        glareSpot(rgb, width, height, cx, cy, rad, amp, white, obj, nobj);
    }

    // blur: 3x3 box filter, now and then (motion, focus)
    if (vf_rngUniform(vr) < 0.3) {
        boxBlur(rgb, width, height, 1);
    }

    // sensor noise: Gaussian, sigma drawn per frame
    double sigma = vf_rngRange(vr, 1.0, 6.0);
    addNoise(rgb, (size_t)width * height * 3, sigma, vf_rngNext(vr));
}

//---------------------------------- difficulty levels (image space) -------------------------------

// What each level adds on top of the variation (docs/sim.md, "Difficulty levels").
typedef struct {
    double wb;                    // white balance: each channel's gain within 1 +- wb
    double expo_lo, expo_hi;      // exposure: a gain on all channels
    double glare_p;               // a specular glare spot (saturated core), mostly on an object
    double blur_p;                // a stronger box blur ...
    int blur_r;                   // ... of (2 blur_r + 1)^2 pixels
    double noise_lo, noise_hi;    // extra sensor noise, sigma [grey levels]
    double jitter_deg, jitter_m;  // camera jitter: rotation [deg] and shift [m] at most
    double sun_p;                 // outdoors: a low sun in the frame (flare and haze) ...
    double haze;                  // ... its haze blends up to this much of warm light in
    double rain_p;                // outdoors: rain streaks under an overcast sky
    int rain_n;                   // streaks at 320x240
} vfLevel;

static const vfLevel levels[VF_MAXLEVEL + 1] = {
    {0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0},
    {0.06, 0.85, 1.15, 0.12, 0.25, 1, 2, 5, 0.4, 0.003, 0.12, 0.40, 0.12, 120},
    {0.12, 0.70, 1.30, 0.30, 0.45, 2, 4, 9, 1.2, 0.008, 0.30, 0.60, 0.30, 220},
    {0.20, 0.55, 1.45, 0.50, 0.65, 3, 8, 16, 2.5, 0.015, 0.50, 0.75, 0.50, 350},
};

static const vfLevel* levelOf(int level) { return &levels[level < 0 ? 0 : level > VF_MAXLEVEL ? VF_MAXLEVEL : level]; }

void vf_renderJitter(double pos[3], double mat[9], int level, vfRng* lr) {
    const vfLevel* L = levelOf(level);
    if (L->jitter_deg <= 0) {
        return;
    }
    double axis[3] = {vf_rngNormal(lr), vf_rngNormal(lr), vf_rngNormal(lr)};
    double ang = vf_rngRange(lr, -L->jitter_deg, L->jitter_deg) * M_PI / 180.0;
    double quat[4], rot[9], out[9];
    if (mju_normalize3(axis) < 1e-9) {
        axis[2] = 1;
    }
    mju_axisAngle2Quat(quat, axis, ang);
    mju_quat2Mat(rot, quat);
    mju_mulMatMat(out, rot, mat, 3, 3, 3);  // rotate the camera axes in the world frame
    mju_copy(mat, out, 9);
    for (int k = 0; k < 3; k++) {
        pos[k] += vf_rngRange(lr, -L->jitter_m, L->jitter_m);
    }
}

// A short bright streak from (x, y) of length len [px] along (dx, dy) (unit), adding add.
static void streak(unsigned char* rgb, int width, int height, double x, double y, double dx, double dy, double len,
                   double add) {
    for (int k = 0; k < (int)len; k++) {
        int px = (int)lround(x + k * dx), py = (int)lround(y + k * dy);
        if (px < 0 || py < 0 || px >= width || py >= height) {
            continue;
        }
        unsigned char* p = rgb + 3 * ((size_t)py * width + px);
        for (int c = 0; c < 3; c++) {
            p[c] = clampByte(p[c] + add);
        }
    }
}

// White balance and exposure: one gain per channel.
static void levelExposure(unsigned char* rgb, size_t npx, const vfLevel* L, vfRng* lr) {
    double expo = vf_rngRange(lr, L->expo_lo, L->expo_hi);
    unsigned char lut[3][256];
    for (int c = 0; c < 3; c++) {
        double g = expo * (1 + vf_rngRange(lr, -L->wb, L->wb));
        for (int v = 0; v < 256; v++) {
            lut[c][v] = clampByte(v * g);
        }
    }
    for (size_t i = 0; i < npx; i++) {
        for (int c = 0; c < 3; c++) {
            rgb[3 * i + c] = lut[c][rgb[3 * i + c]];
        }
    }
}

// Outdoors, a low sun in the frame: warm haze falling off from it, and its flare.
static void levelSun(unsigned char* rgb, int width, int height, const vfLevel* L, vfRng* lr, vfObject* obj, int nobj) {
    double cx = vf_rngRange(lr, 0, width), cy = vf_rngRange(lr, -0.2, 0.3) * height;
    double a = vf_rngRange(lr, 0.4, 1.0) * L->haze, fall = vf_rngRange(lr, 0.4, 0.9) * height;
    static const double warm[3] = {255, 205, 150};
    static double fade[VF_HAZE_N];  // a exp(-d / fall) by whole pixels of distance d
    for (int d = 0; d < VF_HAZE_N; d++) {
        fade[d] = a * exp(-d / fall);
    }
    for (int y = 0; y < height; y++) {
        double dy2 = (y - cy) * (y - cy);
        for (int x = 0; x < width; x++) {
            int d = (int)sqrt((x - cx) * (x - cx) + dy2);
            double w = fade[d < VF_HAZE_N ? d : VF_HAZE_N - 1];
            unsigned char* p = rgb + 3 * ((size_t)y * width + x);
            for (int c = 0; c < 3; c++) {
                p[c] = clampByte(p[c] + w * (warm[c] - p[c]));
            }
        }
    }
    static const double flare[3] = {1.0, 0.85, 0.6};
    glareSpot(rgb, width, height, cx, cy, vf_rngRange(lr, 0.08, 0.2) * height, vf_rngRange(lr, 200, 255), flare, obj,
              nobj);
}

// Specular glare: a small saturated spot, mostly on an object.
static void levelGlare(unsigned char* rgb, int width, int height, vfRng* lr, vfObject* obj, int nobj) {
    double cx = vf_rngRange(lr, 0, width), cy = vf_rngRange(lr, 0, height);
    if (nobj > 0 && vf_rngUniform(lr) < 0.7) {
        vfObject* o = obj + vf_rngInt(lr, nobj);
        if (boxInView(o)) {
            cx = vf_rngRange(lr, o->box[0], o->box[2]);
            cy = vf_rngRange(lr, o->box[1], o->box[3]);
        }
    }
    static const double white[3] = {1, 1, 1};
    glareSpot(rgb, width, height, cx, cy, vf_rngRange(lr, 0.03, 0.12) * height, vf_rngRange(lr, 200, 255), white, obj,
              nobj);
}

// Outdoors, rain: an overcast (darker) frame and slanted bright streaks.
static void levelRain(unsigned char* rgb, int width, int height, const vfLevel* L, vfRng* lr) {
    size_t npx = (size_t)width * height;
    double dark = vf_rngRange(lr, 0.75, 0.95);
    for (size_t i = 0; i < 3 * npx; i++) {
        rgb[i] = clampByte(rgb[i] * dark);
    }
    double slant = vf_rngRange(lr, -0.35, 0.35), norm = hypot(slant, 1);
    int n = (int)(L->rain_n * vf_rngRange(lr, 0.5, 1.0) * (double)npx / (320.0 * 240.0));
    for (int k = 0; k < n; k++) {
        streak(rgb, width, height, vf_rngRange(lr, 0, width), vf_rngRange(lr, -20, height), slant / norm, 1 / norm,
               vf_rngRange(lr, 6, 22) * height / 240.0, vf_rngRange(lr, 35, 90));
    }
}

// The level's effects in their fixed order (the order is part of what a seed renders).
void vf_renderLevel(unsigned char* rgb, int width, int height, int level, int outdoor, vfRng* lr, vfObject* obj,
                    int nobj) {
    const vfLevel* L = levelOf(level);
    if (level <= 0) {
        return;
    }
    size_t npx = (size_t)width * height;
    levelExposure(rgb, npx, L, lr);
    if (outdoor && vf_rngUniform(lr) < L->sun_p) {
        levelSun(rgb, width, height, L, lr, obj, nobj);
    }
    if (vf_rngUniform(lr) < L->glare_p) {
        levelGlare(rgb, width, height, lr, obj, nobj);
    }
    if (outdoor && vf_rngUniform(lr) < L->rain_p) {
        levelRain(rgb, width, height, L, lr);
    }
    if (vf_rngUniform(lr) < L->blur_p) {  // a larger box filter (focus, motion)
        boxBlur(rgb, width, height, 1 + vf_rngInt(lr, L->blur_r));
    }
    addNoise(rgb, 3 * npx, vf_rngRange(lr, L->noise_lo, L->noise_hi), vf_rngNext(lr));  // extra sensor noise
}
