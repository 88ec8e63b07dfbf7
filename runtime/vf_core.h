// vf_core.h: the executor core. The generated transition table's types, its start-up check,
// and the step of docs/design.md section 5. Prefix vf_ (core layer). No allocation, no I/O.
//
// A table is written by synth/codegen.py into gen/<task>/vf_table.c; its header checks
// VF_TABLE_FORMAT and refuses to compile against another format ("#error Regenerate").
#ifndef VF_CORE_H
#define VF_CORE_H

#include <stdint.h>

#include "vf_wire.h"  // the wire's constants, from lcmtypes/*.lcm (gen/lcmtypes/c, made by make lcmgen)

#define VF_TABLE_FORMAT 4  // layout of vfTable; bump on any change, codegen must match

// Build-time limits (codegen refuses a controller beyond them; vf_checkTable re-checks).
#define VF_MAX_PROPS   VF_PROPS_T_MAX_PROPS  // bits of a proposition mask (props_t.MAX_PROPS)
#define VF_MAX_STATES  4096                  // states of a table
#define VF_MAX_EDGES   256                   // outgoing edges of one state
#define VF_MAX_CUBES   4096                  // cubes of one guard (DNF terms)
#define VF_MAX_ACTIONS 256                   // actions of a table, noop included (ids 0..255)
// An action's timeout_ms: what every transport carries (arm_cmd_t.TIMEOUT_MIN_MS..TIMEOUT_MAX_MS,
// CAN's 16 bits).
#define VF_TIMEOUT_MIN_MS VF_ARM_CMD_T_TIMEOUT_MIN_MS
#define VF_TIMEOUT_MAX_MS VF_ARM_CMD_T_TIMEOUT_MAX_MS

#if VF_MAX_PROPS != 32
#error "VF_MAX_PROPS must equal props_t.MAX_PROPS (32): masks are uint32_t"
#endif

// The clocks the proof covers (Frama-C EVA, runtime/target/eva_driver.c): wall and monotonic
// times handed to the core lie in [0, VF_CLOCK_MAX_US] us (146 000 years); vf-exec refuses a
// --clock-offset-us that puts its clock outside, and stops if a clock leaves it (vf_main.c).
#define VF_CLOCK_MAX_US (INT64_C(1) << 62)

// Proposition values as perception reports them (props_t.F/T/U).
#define VF_F VF_PROPS_T_F
#define VF_T VF_PROPS_T_T
#define VF_U VF_PROPS_T_U

// Decision kinds (action_t.TAKE/UNC/BLOCKED).
#define VF_TAKE    VF_ACTION_T_TAKE
#define VF_UNC     VF_ACTION_T_UNC
#define VF_BLOCKED VF_ACTION_T_BLOCKED

// Error codes of vf_checkTable (negated).
#define VF_EFORMAT 1  // table format differs from VF_TABLE_FORMAT
#define VF_ELIMIT  2  // a count exceeds a VF_MAX_* limit or is zero where it may not be
#define VF_EINDEX  3  // an index (state, edge, cube, action) is out of range
#define VF_ESCHEMA 4  // the schema hash does not match the prop names
#define VF_EMASK   5  // a mask names a bit >= nprops, a cube's value exceeds its care, critical exceeds relevant
#define VF_ECALIB  6  // the calibration digest does not match the thresholds and file sha256
#define VF_EDUP    7  // two actions share a wire id or a name
#define VF_EBUDGET 8  // budget < 1 or on_budget not VF_ON_BUDGET_HALT/WARN
#define VF_EDRIFT  9  // drift monitor parameters not finite, threshold <= 0, on_drift unknown, effect beyond nprops

// What the executor does when a decision would take N_crit beyond the table's budget (task.yaml
// guarantee.on_budget; index into core/task.py ON_BUDGET).
#define VF_ON_BUDGET_HALT 0  // mode BUDGET: the decision is not taken, nothing acts any more
#define VF_ON_BUDGET_WARN 1  // go on, with beyond_guarantee set in every status from then on

// Largest magnitude of a drift increment and threshold the table check accepts (finite and sane).
#define VF_DRIFT_MAX 1000.0

// What the executor does when the drift monitor fires (task.yaml guarantee.on_drift; index into
// core/task.py ON_DRIFT).
#define VF_ON_DRIFT_HALT 0  // mode DRIFT: the message is not acted on, nothing acts until restart
#define VF_ON_DRIFT_WARN 1  // go on, with drift set in every status from then on

// One conjunction of literals: a guard cube holds iff (bits & care) == value.
typedef struct vfCube_ {
    uint32_t care;   // props the cube constrains (bit i = prop i)
    uint32_t value;  // their required values (subset of care)
} vfCube;

// One outgoing edge of a state, in priority order within the state.
typedef struct vfEdge_ {
    int32_t dst;        // target state (index into states)
    int32_t action;     // index into actions (0 = noop)
    int32_t cube0;      // first cube in cubes (ncubes of them; 0 cubes: guard false)
    int32_t ncubes;     // number of cubes of the guard
    const char* guard;  // guard text, for logs
    const char* rule;   // grammar rule that made the edge (Table 1), for logs
} vfEdge;

// One controller state.
typedef struct vfState_ {
    const char* name;   // "q1"
    int32_t step;       // step number it came from, 0 for the end state
    const char* text;   // the step's text, for logs
    uint32_t relevant;  // R(q): props in the guards of its edges
    uint32_t critical;  // props of R(q) the proof needs A1 for (subset of relevant); the budget counts them
    int32_t edge0;      // first edge in edges (nedges of them)
    int32_t nedges;     // number of outgoing edges
} vfState;

// One action.
typedef struct vfAction_ {
    int32_t id;          // wire id (arm_cmd_t.action, action_t.action); noop = 0
    int32_t timeout_ms;  // FAULT deadline after the command [ms]; 0 for noop
    const char* name;    // action name
} vfAction;

// Drift monitor parameters of one prop (runtime/vf_drift.h; synth/guarantee.py drift_params): the
// increments of two Bernoulli CUSUMs, ln(r1/r0) on a hit and ln((1-r1)/(1-r0)) otherwise, for
// in-control rate r0 (the calibration's upper bound) against r1. Both 0: that signal is off.
typedef struct vfDriftProp_ {
    double u_hit, u_miss;  // uncertain-rate signal: the prop's value U in a decided-on message
    double e_hit, e_miss;  // effect-check signal: a certain value contradicting an action's effect
} vfDriftProp;

// The environment model's effect of one action on the props (the same value after the action
// from every model state it can be taken in, and changed from some): checked on the fresh look
// after its DONE.
typedef struct vfEffect_ {
    uint32_t care;   // props the effect determines (bit i = prop i)
    uint32_t value;  // their values after the action (subset of care)
} vfEffect;

// A generated table (static const, gen/<task>/vf_table.c).
typedef struct vfTable_ {
    int32_t format;            // VF_TABLE_FORMAT it was generated for
    const char* task;          // task name
    const char* generator;     // "verifsa codegen <version>"
    const char* ir_hash;       // SHA-256 of the controller IR (Controller.digest())
    int32_t verified;          // 1: from a passed verification; 0: written on request
    uint64_t schema;           // FNV-1a 64 of the prop names joined by '\n'
    int32_t nprops;            // props (1..VF_MAX_PROPS)
    const char* const* props;  // prop names (nprops x 1)
    int32_t nstates;           // states
    int32_t initial;           // initial state
    const vfState* states;     // (nstates x 1)
    int32_t nedges;            // edges, all states
    const vfEdge* edges;       // grouped by source state, priority order (nedges x 1)
    int32_t ncubes;            // cubes, all guards
    const vfCube* cubes;       // (ncubes x 1)
    int32_t nactions;          // actions, noop first
    const vfAction* actions;   // (nactions x 1)
    int32_t has_calibration;   // 1: p_t, p_f come from calibration.json
    double t, f;               // thresholds perception runs with: the calibration's (else task.yaml's)
    double p_t, p_f;           // accuracies (Theorem 1); 0 when uncalibrated
    const char* calib_file;    // calibration file, relative to the task folder ("": none)
    const char* calib_sha256;  // SHA-256 of its bytes, 64 lowercase hex ("": none)
    uint64_t calib_digest;     // vf_calibDigest(t, f, calib_sha256): props_t.calib_digest must equal it
    int32_t budget;            // N_crit the printed guarantee was computed for (task.yaml n_max, >= 1)
    int32_t on_budget;         // VF_ON_BUDGET_HALT or VF_ON_BUDGET_WARN (task.yaml guarantee.on_budget)
    double p_eval;             // per-evaluation rate of the bound: the worst prop's min(p_t, p_f), the
                               // report's; 0 when uncalibrated
    const vfDriftProp* drift;  // drift monitor parameters (nprops x 1); NULL: no monitor (uncalibrated)
    const vfEffect* effects;   // effect of each action (nactions x 1); NULL: none known
    double drift_h;            // CUSUM threshold ln(K * horizon / alpha) (> 0 with drift)
    double drift_alpha;        // stated false-alarm probability over drift_horizon observations per signal
    int32_t drift_horizon;     // observations per signal the false-alarm statement covers
    int32_t on_drift;          // VF_ON_DRIFT_HALT or VF_ON_DRIFT_WARN (task.yaml guarantee.on_drift)
} vfTable;

// One decision of vf_step.
typedef struct vfDecision_ {
    int32_t state_from;  // state before
    int32_t state_to;    // state after
    int32_t edge;        // index within state_from's edges, -1 if none taken
    int32_t action;      // index into actions (0 = noop)
    int8_t kind;         // VF_TAKE, VF_UNC or VF_BLOCKED
} vfDecision;

// 64-bit FNV-1a of data[0..n).  Nullable: data when n == 0.
uint64_t vf_fnv1a64(const void* data, int n);

// Schema hash of names[0..n): FNV-1a 64 over the names joined by '\n' (= core/schema.py).
uint64_t vf_schemaHash(const char* const* names, int n);

// Calibration digest (= core/schema.py calib_digest): FNV-1a 64 over t and f, each as its 8
// IEEE-754 binary64 bytes big-endian, then the bytes of sha256 (64 hex characters, or none).
// Nullable: sha256 (= ""). Reads at most 64 bytes of it.
uint64_t vf_calibDigest(double t, double f, const char* sha256);

// Check a table once at start-up: format, limits, indices, masks (critical within relevant within
// nprops, cubes within R(q)), schema hash, calibration digest;
// action ids 1..255 and timeouts VF_TIMEOUT_MIN_MS..VF_TIMEOUT_MAX_MS, ids and names unique;
// thresholds and accuracies numbers in [0, 1] (never NaN); every critical mask within relevant;
// budget >= 1 and on_budget HALT or WARN. O(nactions^2 + states + edges + cubes).
// Returns 0 or a negated VF_E* code, with a message in err[errsz]. Nullable: err.
int vf_checkTable(const vfTable* t, char* err, int errsz);

// Pack values[0..nprops) (VF_F/VF_T/VF_U) into a true-mask and an uncertain-mask.
// A value outside {F,T,U} counts as uncertain (callers reject such messages before).
void vf_pack(const int8_t* values, int nprops, uint32_t* bits, uint32_t* unc);

// One step from state q (docs/design.md section 5): UNC if a prop of R(q) is uncertain; else the
// first edge whose guard holds; else BLOCKED. q must be a valid state of a checked table.
// O(edges + cubes of q), no allocation.
void vf_step(const vfTable* t, int32_t q, uint32_t bits, uint32_t unc, vfDecision* out);

#endif  // VF_CORE_H
