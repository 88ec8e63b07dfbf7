// Headless rendering: a GL context from OSMesa or EGL (Mesa llvmpipe, no display), MuJoCo's
// offscreen framebuffer, camera frames as top-row-first RGB8 and the segmentation pass. What is
// done to a frame after it is rendered (variation, difficulty levels) is sim/image.c.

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
