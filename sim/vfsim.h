// vf-sim: the MuJoCo 2.2 simulator that stands in for the robot (issue 5, docs/design.md sections 1, 9, 10).
// Shared declarations of the core (vf_ prefix), the scenes and the modes.
//
// Layers: vf_sim* (model, physics, truth, events: world.c), vf_arm* (IK, trajectories: arm.c),
// vf_render* (GL context, cameras, visual variation: render.c), vf_fw* (firmware protocol:
// firmware.c), vf_lcm* (LCM transport: lcm_io.c), scenes (scene_blocks.c, scene_road.c).
// Non-negative return = success; failures return one of the negated VF_E* codes below.

#ifndef VF_SIM_VFSIM_H_
#define VF_SIM_VFSIM_H_

#include <stdint.h>
#include <mujoco/mujoco.h>

#include "vf_wire.h"  // the wire's constants, from lcmtypes/*.lcm (gen/lcmtypes/c, made by make lcmgen)

#if mjVERSION_HEADER != 222
#error "vf-sim is written for MuJoCo 2.2.2 (Debian libmujoco-dev); check eq_data and eq_active"
#endif

//---------------------------------- limits --------------------------------------------------------

#define VF_MAXPROPS   VF_PROPS_T_MAX_PROPS  // props in a task (props_t.value[MAX_PROPS])
#define VF_MAXACTION  8                     // firmware actions of one scene
#define VF_MAXCAM     4                     // cameras published at once
#define VF_MAXBLOCK   16                    // block pool in red_blocks.xml (block0..block15)
#define VF_NAMELEN    64                    // names, arm_status_t.reason[64] (static assert in lcm_io.c)
#define VF_EVENTLEN   128                   // sim_truth_t.event
#define VF_PATHLEN    512                   // file names
#define VF_MAXW       1280                  // offscreen buffer (<global offwidth> in the models)
#define VF_MAXH       960
#define VF_MAXLEVEL   3  // difficulty levels 0..3 (--level)
#define VF_MAXCOUNTER 8  // scene counters in a truth (vfScene.counter, sim_truth_t.counter)

//---------------------------------- error codes ---------------------------------------------------

#define VF_OK      0
#define VF_EARG    -1  // bad command-line argument
#define VF_EMODEL  -2  // MJCF model missing, invalid, or not what the scene expects
#define VF_EGL     -3  // GL context or MuJoCo rendering failed
#define VF_ELCM    -4  // LCM create, subscribe, publish or encode failed
#define VF_EIO     -5  // file could not be written
#define VF_ESCENE  -6  // scene set-up impossible (e.g. too many blocks for the table)
#define VF_EMUJOCO -7  // MuJoCo reported an error (mju_user_error)

// Firmware action result codes (arm_status_t E_* are their negation).
#define VF_RUNNING   0                                    // the action goes on
#define VF_DONE      1                                    // the action finished
#define VF_E_UNKNOWN (-VF_ARM_STATUS_T_E_UNKNOWN_ACTION)  // arm_status_t.E_UNKNOWN_ACTION, negated
#define VF_E_BADSEQ  (-VF_ARM_STATUS_T_E_BAD_SEQ)
#define VF_E_BUSY    (-VF_ARM_STATUS_T_E_BUSY)
#define VF_E_PRECOND (-VF_ARM_STATUS_T_E_PRECONDITION)
#define VF_E_MOTION  (-VF_ARM_STATUS_T_E_MOTION)

//---------------------------------- random numbers ------------------------------------------------

// splitmix64 stream: deterministic across machines, one stream per purpose
typedef struct {
    uint64_t s;  // state
} vfRng;

// Seed a stream; streams with the same seed and different tags are independent.
void vf_rngSeed(vfRng* r, uint64_t seed, uint64_t tag);

// Next 64 random bits.
uint64_t vf_rngNext(vfRng* r);

// Uniform in [0, 1).
double vf_rngUniform(vfRng* r);

// Uniform in [lo, hi).
double vf_rngRange(vfRng* r, double lo, double hi);

// Uniform integer in [0, n); 0 when n <= 0.
int vf_rngInt(vfRng* r, int n);

// Standard normal (Box-Muller).
double vf_rngNormal(vfRng* r);

// Exponential with the given mean.
double vf_rngExp(vfRng* r, double mean);

//---------------------------------- options -------------------------------------------------------

typedef enum {
    VF_GL_OSMESA = 0,  // Mesa off-screen (llvmpipe)
    VF_GL_EGL = 1      // EGL surfaceless platform (llvmpipe)
} vfGL;

typedef struct {
    char scene[32];           // red_blocks | cross_road
    uint64_t seed;            // scene set-up, disturbance and variation seed
    int red;                  // red blocks at the start (-1: the scene's default)
    int yellow;               // yellow blocks at the start (-1: default)
    double add_rate;          // disturbance: blocks added per minute of sim time (-1: default)
    int variation;            // visual variation on (1) or off (0)
    int level;                // difficulty level 0..VF_MAXLEVEL on top of the variation (docs/sim.md)
    char cameras[128];        // comma-separated camera names ("" = the scene's default)
    int width, height;        // frame size [px]
    double fps;               // camera frame rate [Hz of sim time]
    double realtime;          // sim seconds per wall second (0 = as fast as possible)
    double duration;          // stop after this much sim time [s] (0 = never)
    char lcm_url[256];        // LCM provider URL
    vfGL gl;                  // GL backend
    int shadows;              // render shadows (1) or not (0)
    char models[VF_PATHLEN];  // folder with the MJCF scenes
} vfOptions;

// Defaults of every option.
void vf_defaultOptions(vfOptions* o);

//---------------------------------- truth ---------------------------------------------------------

typedef struct {
    double time;                 // sim time [s]
    int nprops;                  // valid entries in value[]
    int8_t value[VF_MAXPROPS];   // true value of each prop, task order (0 F, 1 T)
    int ncounters;               // the scene's counters (vfScene.counter), filled by the core
    int counter[VF_MAXCOUNTER];  // their values, in vfScene.counter order (filled by the scene)
    int nevents;                 // events since the start
    int unsafe;                  // events the task's safety spec forbids
    char event[VF_EVENTLEN];     // latest event
} vfTruth;

//---------------------------------- scenes --------------------------------------------------------

typedef struct vfSim_ vfSim;

// One projected object for dataset labels and tests.
typedef struct {
    int id;          // block index (or 0 for the pedestrian)
    char kind[16];   // "red", "yellow", "pedestrian", "light"
    double pos[3];   // world position of the centre [m]
    double mat[9];   // orientation (row-major, as mjData.xmat)
    double half[3];  // half extents of its bounding box [m]
    int geom;        // its geom (for the segmentation pass), -1 if none
    double box[4];   // x0 y0 x1 y1 in pixels (top-left origin); all -1 if not in view
    int occluded;    // partly hidden (by the arm, the frame edge or a drawn occluder)
    int glare;       // under a glare spot
    int pixels;      // pixels showing the object (segmentation pass), -1 unknown
} vfObject;

#define VF_MAXOBJ 24

typedef struct {
    const char* name;   // scene name (tasks/<name>/task.yaml sim.scene)
    const char* model;  // MJCF file in the models folder
    int nprops;         // props, in tasks/<task>/task.yaml order
    const char* props[VF_MAXPROPS];
    int naction;                       // firmware actions (task actions plus "home")
    const char* action[VF_MAXACTION];  // action names
    int action_id[VF_MAXACTION];       // action ids (task.yaml ids; home is 99)
    const char* cameras;               // default camera list
    int default_red, default_yellow;   // default set-up
    double default_add_rate;           // [1/min]
    // The scene's own truth counters (sim_truth_t.counter_name), e.g. red_blocks' "red_on_table";
    // none is named like a generic truth field (t, nevents, unsafe, event, props, value, ...).
    int ncounters;
    const char* counter[VF_MAXCOUNTER];

    // Allocate scene state (s->sc) and set the initial state from s->opt and s->rng.
    int (*init)(vfSim* s);
    // Free scene state.
    void (*free)(vfSim* s);
    // Before each physics step: kinematic bodies, disturbance, light cycle.
    void (*control)(vfSim* s);
    // Fill the props and counter[] of t (time, events and ncounters are filled by the core).
    void (*truth)(vfSim* s, vfTruth* t);
    // Start action index a (into action[]); VF_RUNNING, VF_DONE or VF_E_*; reason on failure.
    int (*start)(vfSim* s, int a, char* reason, int reason_sz);
    // Advance the running action by one control tick; VF_RUNNING, VF_DONE or VF_E_*.
    int (*step)(vfSim* s, char* reason, int reason_sz);
    // Dataset mode: put the scene in a random labelled state (kinematic, no dynamics).
    int (*randomize)(vfSim* s, vfRng* r);
    // Objects to label in frames (positions; boxes are projected by the core).
    int (*objects)(vfSim* s, vfObject* obj, int maxobj);
    // Visual variation: jitter lights and colours from r (called before a frame when enabled).
    void (*vary)(vfSim* s, vfRng* r);
    // Stop the running action now (the firmware gave up on it: timeout); the arm holds still.
    void (*abort)(vfSim* s);
    // Dataset mode with --poses rest: a random state as one firmware action leaves it at its DONE
    // (the arm or pedestrian at rest where the executor next decides).
    int (*rest)(vfSim* s, vfRng* r);
    // Difficulty level above 0: put the level's distractors (seen by cameras only: no contacts,
    // not in the truth, not targetable) from r. Nullable: the scene has none.
    void (*distract)(vfSim* s, vfRng* r, int level);
    // Script mode's oracle:N: the scene's controller on the true props (vf_simTruth), one call per
    // action of a cycle, phase 0 first: the next action's name; "" ends the cycle (at phase 0: there
    // is nothing left to do); NULL: the truth allows no action. Nullable: the scene has no oracle.
    const char* (*oracle)(vfSim* s, int phase);
    int outdoor;  // image-space level effects of the outdoors (low sun, rain)
} vfScene;

extern const vfScene vf_sceneBlocks;  // scene_blocks.c
extern const vfScene vf_sceneRoad;    // scene_road.c
extern vfScene vf_sceneDecl;          // scene_decl.c: the declarative scene read by vf_declLoad

// Read a declarative scene file (gen/<task>/scene.vfs, issue 26) into vf_sceneDecl; its folder
// (where its model is) into dir. VF_OK, or VF_EARG with file:line in err.
int vf_declLoad(const char* path, char* dir, int dir_sz, char* err, int err_sz);

// The declarative scene if one was loaded under this name; NULL otherwise.
const vfScene* vf_declScene(const char* name);

// Scene by name; NULL if unknown.
const vfScene* vf_findScene(const char* name);

//---------------------------------- the simulator core --------------------------------------------

struct vfSim_ {
    const vfScene* scene;                                   // the scene
    vfOptions opt;                                          // options it was made with
    mjModel* m;                                             // model (owned)
    mjData* d;                                              // data (owned)
    vfRng rng;                                              // scene set-up and disturbance stream
    int nevents;                                            // events since the start
    int unsafe;                                             // forbidden events seen
    int dirty;                                              // an event happened since the last truth report
    char event[VF_EVENTLEN];                                // latest event
    void (*on_event)(vfSim* s, const char* ev, void* arg);  // nullable event hook
    void* event_arg;
    double ctrl_dt;       // control tick [s] (several physics steps)
    int64_t epoch_us;     // wall time of sim time 0 [us, UNIX epoch]
    int wall_stamps;      // 1: stamp messages with the wall clock (paced run mode)
    int64_t tick_us;      // wall clock at the start of the current tick (wall_stamps)
    void* sc;             // scene state (owned by the scene)
    int occluder_root;    // root body whose geoms count as occluders in frames, -1 none
    int narm;             // gravity-compensated dofs (arm joints)
    int arm_dof[8];       // their dof addresses
    double arm_extra[8];  // extra compensation on them, e.g. a held load [N m]
};

// Install MuJoCo's error and warning handlers (never the default one, which waits for Enter).
void vf_installHandlers(void);

// Nonzero once mju_user_error fired; message in vf_mujocoError().
int vf_mujocoFailed(void);
const char* vf_mujocoError(void);

// Load the scene's model and set the scene up. Returns VF_OK or a negated error; message in err.
int vf_simMake(vfSim* s, const vfScene* scene, const vfOptions* opt, char* err, int err_sz);

// Free the model, data and scene state. Nullable: s's members.
void vf_simFree(vfSim* s);

// Advance one control tick: scene control, then physics steps (mj_step1, gravity compensation,
// mj_step2). Returns VF_OK, or VF_EMUJOCO after a MuJoCo error or a warning that breaks the run
// (bad qpos/qvel/qacc/ctrl, contact or constraint buffer full; printed).
int vf_simTick(vfSim* s);

// Record an event (printf format): counts it, keeps it as the latest, calls the hook.
void vf_simEvent(vfSim* s, const char* fmt, ...) __attribute__((format(printf, 2, 3)));

// Current truth.
void vf_simTruth(vfSim* s, vfTruth* t);

// The time stamped on messages [us, UNIX epoch]: with wall_stamps, the wall clock read once
// at the start of the tick (tick_us), so frames, truth and status of one tick carry one stamp
// (a paced run: a camera stamps its capture time, and a sim that falls behind real time does
// not send frames that look old); else sim time mapped to wall time, epoch_us + time (script
// and unpaced modes: reproducible traces).
int64_t vf_simUtime(const vfSim* s);

// Project the objects' bounding boxes into camera cam (width x height) and flag the ones cut by
// the frame edge or covered by the occluder (s->occluder_root) in seg. Nullable: seg.
void vf_labelObjects(const vfSim* s, int cam, int width, int height, const int* seg, vfObject* obj, int nobj);

// Schema hash of the scene's props: 64-bit FNV-1a over the names joined by '\n'.
uint64_t vf_schemaHash(const vfScene* scene);

// Ids by name, with an error message when missing (model mismatch is VF_EMODEL).
int vf_bodyId(const mjModel* m, const char* name, char* err, int err_sz);
int vf_geomId(const mjModel* m, const char* name, char* err, int err_sz);
int vf_camId(const mjModel* m, const char* name, char* err, int err_sz);

// Project a world point into camera cam (fixed or body-attached) of width x height pixels.
// Writes pixel x (right) and y (down, top-left origin); returns 0 if in front of the camera.
int vf_project(const mjModel* m, const mjData* d, int cam, int width, int height, const double p[3], double* px,
               double* py);

//---------------------------------- rendering -----------------------------------------------------

typedef struct vfRender_ vfRender;

// Make a GL context (backend gl) and MuJoCo's rendering context for model m. Returns NULL and a
// message in err on failure.
vfRender* vf_renderMake(const mjModel* m, vfGL gl, int shadows, char* err, int err_sz);

// Free the renderer. Nullable: r.
void vf_renderFree(vfRender* r);

// Render camera cam into rgb (width*height*3, top row first). Returns VF_OK or VF_EGL.
// Nullable: seg (width*height ints: geom id + 1 per pixel, 0 = background; an extra pass).
int vf_renderCamera(vfRender* r, const mjModel* m, mjData* d, int cam, int width, int height, unsigned char* rgb,
                    int* seg);

// Post-process a frame with the visual variation (noise, blur, glare, occluders) drawn from vr.
// Marks the objects that an occluder or glare covers. Nullable: obj (then nobj is 0).
void vf_renderVary(unsigned char* rgb, int width, int height, vfRng* vr, vfObject* obj, int nobj);

// Post-process a frame with difficulty level (1..VF_MAXLEVEL) effects drawn from lr, after
// vf_renderVary: white balance and exposure, specular glare, blur, extra sensor noise, and
// outdoors a low sun and rain streaks. Marks the objects a glare spot covers. Level 0: nothing.
void vf_renderLevel(unsigned char* rgb, int width, int height, int level, int outdoor, vfRng* lr, vfObject* obj,
                    int nobj);

// Camera jitter of a difficulty level: a small random rotation (about a random axis) and shift
// of a camera pose (pos[3], mat[9] as mjData.cam_xpos/cam_xmat), in place. Level 0: nothing.
void vf_renderJitter(double pos[3], double mat[9], int level, vfRng* lr);

//---------------------------------- files ---------------------------------------------------------

// Write an RGB8 image as PNG (zlib). Returns VF_OK or VF_EIO.
int vf_writePNG(const char* path, const unsigned char* rgb, int width, int height);

//---------------------------------- time ----------------------------------------------------------

// Wall clock [us, UNIX epoch].
int64_t vf_wallUs(void);

// Monotonic clock [s].
double vf_monoS(void);

#endif  // VF_SIM_VFSIM_H_
