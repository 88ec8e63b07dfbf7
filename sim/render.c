// Headless rendering: a GL context from OSMesa or EGL (Mesa llvmpipe, no display), MuJoCo's
// offscreen framebuffer, camera frames as top-row-first RGB8, and the image-space part of the
// visual variation (noise, blur, glare, occluders).

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dlfcn.h>

#include <GL/osmesa.h>
#include <EGL/egl.h>
#include <EGL/eglext.h>

#include "vfsim.h"

// The backend library is opened at start (dlopen), never linked: MuJoCo's GL loader takes the
// first GL provider it finds loaded (EGL before OSMesa), so only the chosen one may be present.
static struct {
    void* lib;  // dlopen handle
    OSMesaContext (*createContextExt)(GLenum, GLint, GLint, GLint, OSMesaContext);
    GLboolean (*makeCurrent)(OSMesaContext, void*, GLenum, GLsizei, GLsizei);
    void (*destroyContext)(OSMesaContext);
    void* (*osmesaGetProcAddress)(const char*);
    void* (*eglGetProcAddress)(const char*);
    EGLDisplay (*getDisplay)(EGLNativeDisplayType);
    EGLBoolean (*initialize)(EGLDisplay, EGLint*, EGLint*);
    EGLBoolean (*chooseConfig)(EGLDisplay, const EGLint*, EGLConfig*, EGLint, EGLint*);
    EGLBoolean (*bindAPI)(EGLenum);
    EGLContext (*createContext)(EGLDisplay, EGLConfig, EGLContext, const EGLint*);
    EGLBoolean (*eglMakeCurrent)(EGLDisplay, EGLSurface, EGLSurface, EGLContext);
    EGLBoolean (*eglDestroyContext)(EGLDisplay, EGLContext);
    EGLBoolean (*terminate)(EGLDisplay);
    EGLint (*getError)(void);
    GLenum (*glGetError)(void);
} gl;

// Open the backend library and resolve its entry points; 0 or VF_EGL with a message.
static int loadBackend(vfGL backend, char* err, int err_sz) {
    if (gl.lib) {
        return VF_OK;
    }
    const char* name = backend == VF_GL_EGL ? "libEGL.so.1" : "libOSMesa.so.8";
    gl.lib = dlopen(name, RTLD_NOW | RTLD_GLOBAL);
    if (!gl.lib && backend == VF_GL_OSMESA) {
        gl.lib = dlopen("libOSMesa.so.6", RTLD_NOW | RTLD_GLOBAL);
    }
    if (!gl.lib) {
        snprintf(err, err_sz, "cannot open %s: %s", name, dlerror());
        return VF_EGL;
    }
    int missing = 0;
#define VF_SYM(field, sym)                                                                                             \
    do {                                                                                                               \
        *(void**)(&gl.field) = dlsym(gl.lib, sym);                                                                     \
        missing |= gl.field == NULL;                                                                                   \
    } while (0)
    if (backend == VF_GL_EGL) {
        VF_SYM(eglGetProcAddress, "eglGetProcAddress");
        VF_SYM(getDisplay, "eglGetDisplay");
        VF_SYM(initialize, "eglInitialize");
        VF_SYM(chooseConfig, "eglChooseConfig");
        VF_SYM(bindAPI, "eglBindAPI");
        VF_SYM(createContext, "eglCreateContext");
        VF_SYM(eglMakeCurrent, "eglMakeCurrent");
        VF_SYM(eglDestroyContext, "eglDestroyContext");
        VF_SYM(terminate, "eglTerminate");
        VF_SYM(getError, "eglGetError");
    } else {
        VF_SYM(createContextExt, "OSMesaCreateContextExt");
        VF_SYM(makeCurrent, "OSMesaMakeCurrent");
        VF_SYM(destroyContext, "OSMesaDestroyContext");
        VF_SYM(osmesaGetProcAddress, "OSMesaGetProcAddress");
    }
#undef VF_SYM
    if (missing) {
        snprintf(err, err_sz, "%s lacks an entry point", name);
        return VF_EGL;
    }
    return VF_OK;
}

// glGetError of the current context (resolved after the context exists); GL_NO_ERROR if unknown.
static GLenum glError(void) { return gl.glGetError ? gl.glGetError() : GL_NO_ERROR; }

#define VF_OSMESA_W 64  // OSMesa's own buffer; MuJoCo renders into its offscreen FBO
#define VF_OSMESA_H 64
#define VF_NOISE_N  65536  // noise table size (a power of 2)
#define VF_HAZE_N   2048   // low-sun haze: distances tabulated [px] (> the frame diagonal)

struct vfRender_ {
    vfGL gl;                    // backend
    OSMesaContext osmesa;       // OSMesa context (VF_GL_OSMESA)
    unsigned char* osmesa_buf;  // its colour buffer (VF_OSMESA_W x VF_OSMESA_H x 4)
    EGLDisplay dpy;             // EGL display (VF_GL_EGL)
    EGLContext ctx;             // EGL context
    int egl_init;               // eglInitialize succeeded
    mjvScene scn;               // abstract scene
    mjvOption vopt;             // visualisation options
    mjvCamera cam;              // fixed camera
    mjrContext con;             // MuJoCo rendering context
    int made;                   // scn and con allocated
    unsigned char* tmp;         // row-flip buffer (VF_MAXW x VF_MAXH x 3)
};

//---------------------------------- GL contexts ---------------------------------------------------

static int makeOSMesa(vfRender* r, char* err, int err_sz) {
    r->osmesa = gl.createContextExt(OSMESA_RGBA, 24, 8, 0, NULL);
    if (!r->osmesa) {
        snprintf(err, err_sz, "OSMesaCreateContextExt failed");
        return VF_EGL;
    }
    r->osmesa_buf = malloc(VF_OSMESA_W * VF_OSMESA_H * 4);
    if (!r->osmesa_buf) {
        snprintf(err, err_sz, "out of memory");
        return VF_EGL;
    }
    if (!gl.makeCurrent(r->osmesa, r->osmesa_buf, GL_UNSIGNED_BYTE, VF_OSMESA_W, VF_OSMESA_H)) {
        snprintf(err, err_sz, "OSMesaMakeCurrent failed");
        return VF_EGL;
    }
    *(void**)(&gl.glGetError) = gl.osmesaGetProcAddress("glGetError");
    return VF_OK;
}

static int makeEGL(vfRender* r, char* err, int err_sz) {
    PFNEGLGETPLATFORMDISPLAYEXTPROC getPlatformDisplay =
        (PFNEGLGETPLATFORMDISPLAYEXTPROC)gl.eglGetProcAddress("eglGetPlatformDisplayEXT");
    r->dpy = EGL_NO_DISPLAY;
    if (getPlatformDisplay) {
        r->dpy = getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
    }
    if (r->dpy == EGL_NO_DISPLAY) {
        r->dpy = gl.getDisplay(EGL_DEFAULT_DISPLAY);
    }
    if (r->dpy == EGL_NO_DISPLAY) {
        snprintf(err, err_sz, "no EGL display (error 0x%x)", gl.getError());
        return VF_EGL;
    }
    EGLint major, minor;
    if (!gl.initialize(r->dpy, &major, &minor)) {
        snprintf(err, err_sz, "eglInitialize failed (error 0x%x)", gl.getError());
        return VF_EGL;
    }
    r->egl_init = 1;
    static const EGLint attrib[] = {EGL_RED_SIZE,
                                    8,
                                    EGL_GREEN_SIZE,
                                    8,
                                    EGL_BLUE_SIZE,
                                    8,
                                    EGL_ALPHA_SIZE,
                                    8,
                                    EGL_DEPTH_SIZE,
                                    24,
                                    EGL_STENCIL_SIZE,
                                    8,
                                    EGL_COLOR_BUFFER_TYPE,
                                    EGL_RGB_BUFFER,
                                    EGL_SURFACE_TYPE,
                                    EGL_PBUFFER_BIT,
                                    EGL_RENDERABLE_TYPE,
                                    EGL_OPENGL_BIT,
                                    EGL_NONE};
    EGLConfig cfg;
    EGLint ncfg = 0;
    if (!gl.chooseConfig(r->dpy, attrib, &cfg, 1, &ncfg) || ncfg < 1) {
        snprintf(err, err_sz, "eglChooseConfig found no config (error 0x%x)", gl.getError());
        return VF_EGL;
    }
    if (!gl.bindAPI(EGL_OPENGL_API)) {
        snprintf(err, err_sz, "eglBindAPI(OpenGL) failed (error 0x%x)", gl.getError());
        return VF_EGL;
    }
    r->ctx = gl.createContext(r->dpy, cfg, EGL_NO_CONTEXT, NULL);
    if (r->ctx == EGL_NO_CONTEXT) {
        snprintf(err, err_sz, "eglCreateContext failed (error 0x%x)", gl.getError());
        return VF_EGL;
    }
    if (!gl.eglMakeCurrent(r->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, r->ctx)) {
        snprintf(err, err_sz, "eglMakeCurrent (surfaceless) failed (error 0x%x)", gl.getError());
        return VF_EGL;
    }
    *(void**)(&gl.glGetError) = gl.eglGetProcAddress("glGetError");
    return VF_OK;
}

//---------------------------------- life cycle ----------------------------------------------------

vfRender* vf_renderMake(const mjModel* m, vfGL backend, int shadows, char* err, int err_sz) {
    vfRender* r = calloc(1, sizeof(vfRender));
    if (!r) {
        snprintf(err, err_sz, "out of memory");
        return NULL;
    }
    r->gl = backend;
    r->tmp = malloc(VF_MAXW * VF_MAXH * 4);
    int rc = r->tmp ? loadBackend(backend, err, err_sz) : VF_EGL;
    if (rc == VF_OK) {
        rc = backend == VF_GL_EGL ? makeEGL(r, err, err_sz) : makeOSMesa(r, err, err_sz);
    }
    if (rc < 0) {
        if (!r->tmp) {
            snprintf(err, err_sz, "out of memory");
        }
        vf_renderFree(r);
        return NULL;
    }
    mjv_defaultScene(&r->scn);
    mjv_defaultOption(&r->vopt);
    mjv_defaultCamera(&r->cam);
    mjr_defaultContext(&r->con);
    for (int i = 0; i < mjNGROUP; i++) {
        r->vopt.sitegroup[i] = 0;  // sites are markers for the code, not for cameras
    }
    mjv_makeScene(m, &r->scn, 2000);
    mjr_makeContext(m, &r->con, mjFONTSCALE_100);
    r->made = 1;
    if (!r->con.offFBO) {
        snprintf(err, err_sz, "MuJoCo could not make its offscreen framebuffer");
        vf_renderFree(r);
        return NULL;
    }
    mjr_setBuffer(mjFB_OFFSCREEN, &r->con);
    if (r->con.currentBuffer != mjFB_OFFSCREEN) {
        snprintf(err, err_sz, "offscreen rendering not supported by this GL context");
        vf_renderFree(r);
        return NULL;
    }
    r->scn.flags[mjRND_SHADOW] = shadows ? 1 : 0;
    r->scn.flags[mjRND_SKYBOX] = 0;
    r->cam.type = mjCAMERA_FIXED;
    return r;
}

void vf_renderFree(vfRender* r) {
    if (!r) {
        return;
    }
    if (r->made) {
        mjr_freeContext(&r->con);
        mjv_freeScene(&r->scn);
    }
    if (r->osmesa) {
        gl.destroyContext(r->osmesa);
    }
    if (r->ctx != EGL_NO_CONTEXT && r->ctx) {
        if (!gl.eglMakeCurrent(r->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT) ||
            !gl.eglDestroyContext(r->dpy, r->ctx)) {
            fprintf(stderr, "vf-sim: EGL context release failed (error 0x%x)\n", gl.getError());
        }
    }
    if (r->egl_init && !gl.terminate(r->dpy)) {
        fprintf(stderr, "vf-sim: eglTerminate failed (error 0x%x)\n", gl.getError());
    }
    free(r->osmesa_buf);
    free(r->tmp);
    free(r);
}

//---------------------------------- frames --------------------------------------------------------

// Copy bottom-up rows of w*h*c bytes into dst top row first.
static void flipRows(unsigned char* dst, const unsigned char* src, int w, int h, int c) {
    for (int y = 0; y < h; y++) {
        memcpy(dst + (size_t)y * w * c, src + (size_t)(h - 1 - y) * w * c, (size_t)w * c);
    }
}

int vf_renderCamera(vfRender* r, const mjModel* m, mjData* d, int cam, int width, int height, unsigned char* rgb,
                    int* seg) {
    if (width > r->con.offWidth || height > r->con.offHeight || width > VF_MAXW || height > VF_MAXH) {
        return VF_EGL;
    }
    mjrRect vp = {0, 0, width, height};
    r->cam.fixedcamid = cam;
    mjv_updateScene(m, d, &r->vopt, NULL, &r->cam, mjCAT_ALL, &r->scn);
    mjr_render(vp, &r->scn, &r->con);
    mjr_readPixels(r->tmp, NULL, vp, &r->con);
    flipRows(rgb, r->tmp, width, height, 3);
    if (glError() != GL_NO_ERROR) {
        return VF_EGL;
    }
    if (seg) {
        // segmentation pass: each scene geom drawn in a flat colour that encodes segid + 1
        r->scn.flags[mjRND_SEGMENT] = 1;
        r->scn.flags[mjRND_IDCOLOR] = 1;
        mjr_render(vp, &r->scn, &r->con);
        mjr_readPixels(r->tmp, NULL, vp, &r->con);
        r->scn.flags[mjRND_SEGMENT] = 0;
        r->scn.flags[mjRND_IDCOLOR] = 0;
        for (int y = 0; y < height; y++) {
            const unsigned char* row = r->tmp + (size_t)(height - 1 - y) * width * 3;
            for (int x = 0; x < width; x++) {
                int id = row[3 * x] | (row[3 * x + 1] << 8) | (row[3 * x + 2] << 16);
                int g = 0;
                if (id > 0 && id <= r->scn.ngeom && r->scn.geoms[id - 1].objtype == mjOBJ_GEOM) {
                    g = r->scn.geoms[id - 1].objid + 1;
                }
                seg[y * width + x] = g;
            }
        }
        if (glError() != GL_NO_ERROR) {
            return VF_EGL;
        }
    }
    return VF_OK;
}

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

void vf_renderLevel(unsigned char* rgb, int width, int height, int level, int outdoor, vfRng* lr, vfObject* obj,
                    int nobj) {
    const vfLevel* L = levelOf(level);
    if (level <= 0) {
        return;
    }
    size_t npx = (size_t)width * height;

    // white balance and exposure: one gain per channel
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

    // outdoors, a low sun in the frame: warm haze falling off from it, and its flare
    if (outdoor && vf_rngUniform(lr) < L->sun_p) {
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
        glareSpot(rgb, width, height, cx, cy, vf_rngRange(lr, 0.08, 0.2) * height, vf_rngRange(lr, 200, 255), flare,
                  obj, nobj);
    }

    // specular glare: a small saturated spot, mostly on an object
    if (vf_rngUniform(lr) < L->glare_p) {
        double cx = vf_rngRange(lr, 0, width), cy = vf_rngRange(lr, 0, height);
        if (nobj > 0 && vf_rngUniform(lr) < 0.7) {
            vfObject* o = obj + vf_rngInt(lr, nobj);
            if (boxInView(o)) {
                cx = vf_rngRange(lr, o->box[0], o->box[2]);
                cy = vf_rngRange(lr, o->box[1], o->box[3]);
            }
        }
        static const double white[3] = {1, 1, 1};
        glareSpot(rgb, width, height, cx, cy, vf_rngRange(lr, 0.03, 0.12) * height, vf_rngRange(lr, 200, 255), white,
                  obj, nobj);
    }

    // outdoors, rain: an overcast (darker) frame and slanted bright streaks
    if (outdoor && vf_rngUniform(lr) < L->rain_p) {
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

    // blur: a larger box filter (focus, motion)
    if (vf_rngUniform(lr) < L->blur_p) {
        boxBlur(rgb, width, height, 1 + vf_rngInt(lr, L->blur_r));
    }

    // extra sensor noise
    addNoise(rgb, 3 * npx, vf_rngRange(lr, L->noise_lo, L->noise_hi), vf_rngNext(lr));
}
