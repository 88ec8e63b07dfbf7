// fuzz_table.c: libFuzzer harness of the table checker vf_checkTable (runtime/vf_core.c) on
// mutated copies of the real generated tables (gen/<task>/vf_table.c, renamed vf_table_<task> at
// compile time, listed in FZ_TABLE_LIST). Each input picks a table, copies it into heap arrays of
// exactly the lengths its counts claim (so AddressSanitizer sees any read beyond them), mutates
// fields, counts (the arrays follow), names, schema, calibration, and checks:
//   - vf_checkTable never crashes and accepts the table iff it is well formed by the rules of
//     vf_core.h, written out independently below (well_formed, calib_ok: a calibration digest
//     that is not the one of t, f and the sha256, or a sha256 not of 64 lowercase hex
//     characters, is refused, as VF_ECALIB); a rejection has a message;
//   - on an accepted table, vf_step from every state on fuzzed valuations equals the reference
//     step (fuzz_ref.h) and stays in range: state, edge, action, kind.
// Input: table choice, then mutations until the input ends, then valuations (README.md).
#define _POSIX_C_SOURCE 200809L  // strnlen
#include <ctype.h>
#include <math.h>

#include "fuzz_input.h"
#include "fuzz_ref.h"
#include "vf_core.h"

#define X(task) extern const vfTable vf_table_##task;
FZ_TABLE_LIST
#undef X
#define X(task) &vf_table_##task,
static const vfTable* const BASES[] = {FZ_TABLE_LIST};
#undef X
#define NBASES ((int)(sizeof BASES / sizeof BASES[0]))

#define GROW_MAX 600  // longest array a mutation makes (limits beyond it are claimed, not allocated)

// The mutable table: T points into the arrays below; LEN_* is each array's real length, which a
// count equals unless a mutation made the count a claim outside its limits.
static vfTable T;
static vfState* ST;
static vfEdge* ED;
static vfCube* CU;
static vfAction* AC;
static const char** PR;
static vfDriftProp* DR;  // the drift monitor's parameters (nprops x 1), NULL when the table has none
static vfEffect* EF;     // the actions' effects (nactions x 1), NULL when the table has none
static int32_t LEN_ST, LEN_ED, LEN_CU, LEN_AC, LEN_PR, LEN_DR, LEN_EF;
static char NAMES[VF_MAX_PROPS + 8][8];  // "p0" ... for props added by mutations

static uint64_t fnv_names(const char* const* names, int n) {  // FNV-1a 64 over names joined by '\n'
    uint64_t h = 14695981039346656037ULL;
    for (int i = 0; i < n; i++) {
        if (i) h = (h ^ '\n') * 1099511628211ULL;
        for (const char* c = names[i]; *c; c++) h = (h ^ (unsigned char)*c) * 1099511628211ULL;
    }
    return h;
}

// The calibration digest (vf_core.h): FNV-1a 64 over t and f, each as the 8 bytes of its
// IEEE-754 binary64 most significant first, then the sha256 hex characters (at most 64).
static uint64_t calib_digest(double t, double f, const char* sha) {
    uint64_t h = 14695981039346656037ULL;
    const double th[2] = {t, f};
    for (int k = 0; k < 2; k++) {
        uint8_t b[8];
        memcpy(b, &th[k], 8);
        for (int i = 0; i < 8; i++) h = (h ^ b[7 - i]) * 1099511628211ULL;  // little-endian host (x86-64)
    }
    for (int i = 0; sha && i < 64 && sha[i]; i++) h = (h ^ (unsigned char)sha[i]) * 1099511628211ULL;
    return h;
}

// The calibration rules: a file name, a sha256 of 64 lowercase hex characters or none, and the
// digest of t, f and that sha256.
static int calib_ok(const vfTable* t) {
    if (!t->calib_file || !t->calib_sha256) return 0;
    size_t n = strnlen(t->calib_sha256, 65);
    if (n != 0 && n != 64) return 0;
    for (size_t i = 0; i < n; i++)
        if (!strchr("0123456789abcdef", t->calib_sha256[i])) return 0;
    return calib_digest(t->t, t->f, t->calib_sha256) == t->calib_digest;
}

// The rules of vf_core.h, one by one, but for the calibration (calib_ok).
static int well_formed(const vfTable* t) {
    if (t->format != VF_TABLE_FORMAT) return 0;
    if (t->nprops < 1 || t->nprops > VF_MAX_PROPS || t->nstates < 1 || t->nstates > VF_MAX_STATES) return 0;
    if (t->nactions < 1 || t->nactions > VF_MAX_ACTIONS) return 0;
    if (t->nedges < 0 || t->nedges > VF_MAX_STATES * VF_MAX_EDGES || t->ncubes < 0) return 0;
    if (t->initial < 0 || t->initial >= t->nstates) return 0;
    for (int i = 0; i < t->nprops; i++)
        if (!t->props[i] || !t->props[i][0]) return 0;
    if (fnv_names(t->props, t->nprops) != t->schema) return 0;
    uint64_t all = (1ULL << t->nprops) - 1;
    if (t->actions[0].id != 0 || !t->actions[0].name || strcmp(t->actions[0].name, "noop") != 0) return 0;
    for (int a = 1; a < t->nactions; a++) {
        const vfAction* ac = &t->actions[a];
        if (ac->id < 1 || ac->id > 255 || ac->timeout_ms < 1 || ac->timeout_ms > 65535 || !ac->name || !ac->name[0])
            return 0;
        for (int b = 0; b < a; b++)
            if (t->actions[b].id == ac->id || strcmp(t->actions[b].name, ac->name) == 0) return 0;
    }
    int64_t sum = 0;
    for (int q = 0; q < t->nstates; q++) {
        const vfState* s = &t->states[q];
        if (s->nedges < 0 || s->nedges > VF_MAX_EDGES || s->edge0 != sum) return 0;
        sum += s->nedges;
        if (sum > t->nedges || (s->relevant & ~all) || (s->critical & ~s->relevant)) return 0;
        for (int k = 0; k < s->nedges; k++) {
            const vfEdge* e = &t->edges[s->edge0 + k];
            if (e->dst < 0 || e->dst >= t->nstates || e->action < 0 || e->action >= t->nactions) return 0;
            if (e->ncubes < 0 || e->ncubes > VF_MAX_CUBES || e->cube0 < 0 || (int64_t)e->cube0 + e->ncubes > t->ncubes)
                return 0;
            for (int c = 0; c < e->ncubes; c++) {
                const vfCube* cb = &t->cubes[e->cube0 + c];
                if ((cb->value & ~cb->care) || (cb->care & ~s->relevant)) return 0;
            }
        }
    }
    if (sum != t->nedges) return 0;
    if (!(t->p_t >= 0 && t->p_t <= 1 && t->p_f >= 0 && t->p_f <= 1)) return 0;  // NaN too
    if (!(t->p_eval >= 0 && t->p_eval <= 1)) return 0;
    if (t->budget < 1 || (t->on_budget != VF_ON_BUDGET_HALT && t->on_budget != VF_ON_BUDGET_WARN)) return 0;
    if (!(t->t >= 0 && t->t <= 1 && t->f >= 0 && t->f <= 1)) return 0;
    if (t->drift) {  // the drift monitor: increments finite and of the right sign, a threshold > 0
        if (!(t->drift_h > 0 && t->drift_h <= VF_DRIFT_MAX) || !(t->drift_alpha > 0 && t->drift_alpha < 1)) return 0;
        if (t->drift_horizon < 1 || (t->on_drift != VF_ON_DRIFT_HALT && t->on_drift != VF_ON_DRIFT_WARN)) return 0;
        for (int i = 0; i < t->nprops; i++) {
            const vfDriftProp* d = &t->drift[i];
            if (!(d->u_hit >= 0 && d->u_hit <= VF_DRIFT_MAX && d->e_hit >= 0 && d->e_hit <= VF_DRIFT_MAX)) return 0;
            if (!(d->u_miss <= 0 && d->u_miss >= -VF_DRIFT_MAX && d->e_miss <= 0 && d->e_miss >= -VF_DRIFT_MAX))
                return 0;
        }
    }
    for (int a = 0; t->effects && a < t->nactions; a++)
        if ((t->effects[a].care & ~all) || (t->effects[a].value & ~t->effects[a].care)) return 0;
    return 1;
}

static char* SHA;  // a mutated calibration sha256, on the heap at exactly its length (+ NUL)

static void set_sha(const char* s, size_t n) {
    free(SHA);
    SHA = malloc(n + 1);
    FZ_CHECK(SHA != NULL);
    memcpy(SHA, s, n);
    SHA[n] = 0;
    T.calib_sha256 = SHA;
}

// Resize one array from *len to n elements, keeping the first ones; new ones copy the last kept.
static void* resize(void* old, int32_t* len, int32_t n, size_t elem) {
    uint8_t* p = malloc(n > 0 ? (size_t)n * elem : 1);
    FZ_CHECK(p != NULL);
    int32_t keep = *len < n ? *len : n;
    if (keep > 0) memcpy(p, old, (size_t)keep * elem);
    for (int32_t i = keep; i < n; i++) {
        if (keep > 0)
            memcpy(p + (size_t)i * elem, p + (size_t)(keep - 1) * elem, elem);
        else
            memset(p + (size_t)i * elem, 0, elem);
    }
    free(old);
    *len = n;
    return p;
}

// A new count for a field: near the old one mostly, sometimes any 32-bit value.
static int32_t new_count(fzIn* in, int32_t old, uint8_t how) {
    if (how & 0x80) return (int32_t)fz_u32(in);
    return (int32_t)((int64_t)old + (int8_t)fz_u8(in) % 8);
}

static int32_t new_index(fzIn* in, int32_t old, uint8_t how) {
    static const int32_t extremes[8] = {INT32_MAX, INT32_MAX - 1, INT32_MIN, INT32_MIN + 1, -1, 4096, 4097, 65536};
    if ((how & 0xC0) == 0xC0) return extremes[fz_u8(in) % 8];
    if (how & 0x80) return (int32_t)fz_u32(in);
    return (int32_t)((int64_t)old + (int32_t)(fz_u8(in) % 5) - 2);  // wraps at the ends: one more odd value
}

// Set a count: within its limits (and GROW_MAX) the array follows; outside its limits it is a
// claim the checker must refuse before reading the array.
static void set_count(int32_t* count, void** arr, int32_t* len, size_t elem, int32_t n, int32_t limit) {
    if (n < 0 || n > limit)
        *count = n;
    else if (n <= GROW_MAX) {
        *arr = resize(*arr, len, n, elem);
        *count = n;
    }
}

static void copy_base(const vfTable* b) {
    T = *b;
    ST = malloc((size_t)b->nstates * sizeof *ST);
    ED = malloc((size_t)(b->nedges > 0 ? b->nedges : 1) * sizeof *ED);
    CU = malloc((size_t)(b->ncubes > 0 ? b->ncubes : 1) * sizeof *CU);
    AC = malloc((size_t)b->nactions * sizeof *AC);
    PR = malloc((size_t)b->nprops * sizeof *PR);
    FZ_CHECK(ST && ED && CU && AC && PR);
    memcpy(ST, b->states, (size_t)b->nstates * sizeof *ST);
    memcpy(ED, b->edges, (size_t)b->nedges * sizeof *ED);
    memcpy(CU, b->cubes, (size_t)b->ncubes * sizeof *CU);
    memcpy(AC, b->actions, (size_t)b->nactions * sizeof *AC);
    memcpy(PR, b->props, (size_t)b->nprops * sizeof *PR);
    LEN_ST = b->nstates;
    LEN_ED = b->nedges;
    LEN_CU = b->ncubes;
    LEN_AC = b->nactions;
    LEN_PR = b->nprops;
    DR = NULL;
    EF = NULL;
    LEN_DR = LEN_EF = 0;
    if (b->drift) {
        DR = malloc((size_t)b->nprops * sizeof *DR);
        FZ_CHECK(DR != NULL);
        memcpy(DR, b->drift, (size_t)b->nprops * sizeof *DR);
        LEN_DR = b->nprops;
    }
    if (b->effects) {
        EF = malloc((size_t)b->nactions * sizeof *EF);
        FZ_CHECK(EF != NULL);
        memcpy(EF, b->effects, (size_t)b->nactions * sizeof *EF);
        LEN_EF = b->nactions;
    }
}

static void mutate(fzIn* in, int* fix_schema, int* fix_calib) {
    uint8_t op = fz_u8(in), how = fz_u8(in);
    uint16_t at = fz_u16(in);
    switch (op % 12) {
        case 0:  // a state's fields
            if (LEN_ST > 0) {
                vfState* s = &ST[at % LEN_ST];
                switch (how % 5) {
                    case 0: s->edge0 = new_index(in, s->edge0, how); break;
                    case 1: s->nedges = new_index(in, s->nedges, how); break;
                    case 2: s->relevant ^= how & 0x40 ? fz_u32(in) : 1u << (fz_u8(in) % 32); break;
                    case 3: s->critical ^= how & 0x40 ? fz_u32(in) : 1u << (fz_u8(in) % 32); break;
                    default: s->step = (int32_t)fz_u32(in); break;
                }
            }
            break;
        case 1:  // an edge's fields
            if (LEN_ED > 0) {
                vfEdge* e = &ED[at % LEN_ED];
                switch (how % 4) {
                    case 0: e->dst = new_index(in, e->dst, how); break;
                    case 1: e->action = new_index(in, e->action, how); break;
                    case 2: e->cube0 = new_index(in, e->cube0, how); break;
                    default: e->ncubes = new_index(in, e->ncubes, how); break;
                }
            }
            break;
        case 2:  // a cube
            if (LEN_CU > 0) {
                vfCube* c = &CU[at % LEN_CU];
                uint32_t bit = how & 0x40 ? fz_u32(in) : 1u << (fz_u8(in) % 32);
                if (how & 1) c->care ^= bit;
                if (how & 2) c->value ^= bit;
            }
            break;
        case 3:  // an action
            if (LEN_AC > 0) {
                vfAction* a = &AC[at % LEN_AC];
                switch (how % 4) {
                    case 0: a->id = new_index(in, a->id, how); break;
                    case 1: a->timeout_ms = new_index(in, a->timeout_ms, how); break;
                    case 2: a->name = how & 0x40 ? NULL : how & 0x20 ? "noop" : "x"; break;
                    default: a->id = (int32_t)(how >> 2) * 4; break;
                }
            }
            break;
        case 4:  // a prop name
            if (LEN_PR > 0) {
                int i = at % LEN_PR;
                PR[i] = how & 0x40 ? NULL : how & 0x20 ? "" : NAMES[how % (VF_MAX_PROPS + 8)];
            }
            break;
        case 5:
            set_count(&T.nstates, (void**)&ST, &LEN_ST, sizeof *ST, new_count(in, T.nstates, how), VF_MAX_STATES);
            break;
        case 6:
            set_count(&T.nedges, (void**)&ED, &LEN_ED, sizeof *ED, new_count(in, T.nedges, how),
                      VF_MAX_STATES * VF_MAX_EDGES);
            break;
        case 7: set_count(&T.ncubes, (void**)&CU, &LEN_CU, sizeof *CU, new_count(in, T.ncubes, how), INT32_MAX); break;
        case 8:
            set_count(&T.nactions, (void**)&AC, &LEN_AC, sizeof *AC, new_count(in, T.nactions, how), VF_MAX_ACTIONS);
            if (EF && LEN_AC != LEN_EF) EF = resize(EF, &LEN_EF, LEN_AC, sizeof *EF);  // the effects follow
            break;
        case 9: {  // props: added ones get names p<i>
            int32_t old = LEN_PR;
            set_count(&T.nprops, (void**)&PR, &LEN_PR, sizeof *PR, new_count(in, T.nprops, how), VF_MAX_PROPS);
            for (int32_t i = old; i < LEN_PR; i++) PR[i] = NAMES[i];
            if (DR && LEN_PR != LEN_DR) DR = resize(DR, &LEN_DR, LEN_PR, sizeof *DR);  // the drift parameters follow
            break;
        }
        case 10:  // header fields
            switch (how % 5) {
                case 0: T.format = new_index(in, T.format, how); break;
                case 1: T.initial = new_index(in, T.initial, how); break;
                case 2:
                    T.schema = fz_u64(in);
                    *fix_schema = 0;
                    break;
                case 3: T.verified = (int32_t)fz_u8(in); break;
                default: *fix_schema = !*fix_schema; break;
            }
            break;
        default: {  // calibration: accuracies, thresholds, digest, file and its sha256
            static const double odd[8] = {0.0, 1.0, 0.5, -0.0, 1.0000001, -1e-300, NAN, INFINITY};
            switch ((how >> 3) & 7) {
                case 3: T.t = how & 0x80 ? odd[fz_u8(in) % 8] : T.t + 1e-9 * (1 + fz_u8(in)); break;
                case 4: T.f = how & 0x80 ? odd[fz_u8(in) % 8] : T.f - 1e-9 * (1 + fz_u8(in)); break;
                case 5:  // another digest: refused (unless a later mutation makes it anew)
                    T.calib_digest ^= how & 0x80 ? fz_u64(in) | 1 : 1ULL << (fz_u8(in) % 64);
                    *fix_calib = 0;
                    break;
                case 6: {  // the sha256: one character, its length, none, NULL
                    char buf[80];
                    size_t n = T.calib_sha256 ? strnlen(T.calib_sha256, 64) : 0;
                    memcpy(buf, T.calib_sha256 ? T.calib_sha256 : "", n);
                    uint8_t k = fz_u8(in);
                    switch (how & 3) {
                        case 0:
                            if (n) buf[k % n] = (char)fz_u8(in);
                            break;  // any byte (NUL: shorter)
                        case 1:
                            if (n) buf[k % n] = (char)toupper((unsigned char)buf[k % n]);
                            break;
                        case 2:
                            n = k % 66;
                            memset(buf + 0, 'a', n);
                            break;  // 0..65 hex digits
                        default:
                            if (how & 0x80) {
                                T.calib_sha256 = NULL;
                                return;
                            }
                            n = 0;
                            break;
                    }
                    set_sha(buf, n);
                    break;
                }
                case 7:
                    if (how & 0x80)
                        T.calib_file = how & 0x40 ? NULL : "";
                    else
                        *fix_calib = !*fix_calib;
                    break;
                case 2: {  // the drift monitor: an increment, the threshold, alpha, horizon, on_drift, an effect
                    double v = how & 0x80 ? odd[fz_u8(in) % 8] * (how & 1 ? -1.0 : 1.0) : (int8_t)fz_u8(in) / 8.0;
                    uint8_t k = fz_u8(in);
                    if (DR && LEN_DR > 0 && (how & 7) < 4) {
                        vfDriftProp* d = &DR[k % LEN_DR];
                        double* f[4] = {&d->u_hit, &d->u_miss, &d->e_hit, &d->e_miss};
                        *f[how & 3] = v;
                    } else if ((how & 7) == 4) {
                        T.drift_h = v;
                    } else if ((how & 7) == 5) {
                        T.drift_alpha = v;
                    } else if ((how & 7) == 6) {
                        T.drift_horizon = (int32_t)k - 2;
                        T.on_drift = (int32_t)(k % 3) - (how & 0x40 ? 1 : 0);
                    } else if (EF && LEN_EF > 0) {
                        EF[k % LEN_EF].care ^= 1u << (fz_u8(in) % 32);
                        EF[k % LEN_EF].value ^= how & 0x40 ? 1u << (fz_u8(in) % 32) : 0;
                    }
                    break;
                }
                default:
                    T.has_calibration = how & 1;
                    if (how & 2) T.p_t = odd[fz_u8(in) % 8];
                    if (how & 4) T.p_f = odd[fz_u8(in) % 8];
                    if (how & 8) T.p_eval = odd[fz_u8(in) % 8];
                    if (how & 16) T.budget = (int32_t)fz_u32(in) % 4 - 1 + (how & 32 ? 0 : (int32_t)fz_u8(in));
                    if (how & 64) T.on_budget = (int32_t)(fz_u8(in) % 3) - (how & 128 ? 1 : 0);
                    break;
            }
            break;
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static int named;
    for (; named < VF_MAX_PROPS + 8; named++) snprintf(NAMES[named], sizeof NAMES[named], "p%d", named);
    fzIn in = {data, size};
    const vfTable* base = BASES[fz_u8(&in) % NBASES];
    copy_base(base);
    int fix_schema = 1;  // recompute the schema from the (mutated) names, so that the rest is reached
    int fix_calib = 1;   // and the calibration digest from the (mutated) thresholds and sha256
    int nmut = fz_u8(&in) % 16;
    for (int k = 0; k < nmut; k++) mutate(&in, &fix_schema, &fix_calib);
    T.states = ST;
    T.edges = ED;
    T.cubes = CU;
    T.actions = AC;
    T.props = PR;
    T.drift = DR;
    T.effects = EF;
    int names_ok = T.nprops >= 1 && T.nprops <= VF_MAX_PROPS;
    for (int i = 0; names_ok && i < T.nprops; i++) names_ok = PR[i] != NULL;
    if (fix_schema && names_ok) T.schema = fnv_names(T.props, T.nprops);
    if (fix_calib) T.calib_digest = calib_digest(T.t, T.f, T.calib_sha256);
    char err[256];
    memset(err, 0x55, sizeof err);
    int rc = vf_checkTable(&T, err, sizeof err);
    FZ_CHECK(rc <= 0 && rc >= -VF_EDRIFT && memchr(err, 0, sizeof err) != NULL);
    int shape = well_formed(&T), cal = calib_ok(&T), wf = shape && cal;
    if (shape) FZ_CHECK(rc == (cal ? 0 : -VF_ECALIB));  // the calibration is checked last, as that
    if (wf != (rc == 0))
        fprintf(stderr, "fuzz_table: checker says %d (%s), rules say %s\n", rc, err, wf ? "well formed" : "malformed");
    FZ_CHECK(wf == (rc == 0));
    if (rc < 0) FZ_CHECK(err[0] != 0);  // a rejection says why
    if (getenv("FUZZ_TRACE")) fprintf(stderr, "fuzz_table: %s: rc %d %s\n", base->task, rc, rc ? err : "accepted");
    if (rc == 0) {  // an accepted table never makes vf_step misbehave
        for (int32_t q = 0; q < T.nstates; q++) {
            for (int v = 0; v < 4; v++) {
                int8_t value[VF_MAX_PROPS];
                uint32_t r = fz_u32(&in) ^ (uint32_t)(q * 2654435761u) ^ (uint32_t)v;
                uint32_t u = v == 0 ? 0 : fz_u32(&in) & (v == 1 ? 0 : 0xFFFFFFFFu);
                uint32_t bits = 0, unc = 0;
                for (int i = 0; i < T.nprops; i++) {
                    value[i] = (u >> i) & 1u ? VF_U : ((r >> i) & 1u ? VF_T : VF_F);
                    if (value[i] == VF_T) bits |= 1u << i;
                    if (value[i] == VF_U) unc |= 1u << i;
                }
                vfDecision got, want;
                vf_step(&T, q, bits, unc, &got);
                ref_step(&T, q, value, 0, &want);
                FZ_CHECK(same_decision(&got, &want));
                FZ_CHECK(got.state_to >= 0 && got.state_to < T.nstates && got.action >= 0 && got.action < T.nactions);
                FZ_CHECK(got.edge >= -1 && got.edge < T.states[q].nedges && got.kind >= VF_TAKE &&
                         got.kind <= VF_BLOCKED);
                FZ_CHECK(got.kind != VF_TAKE || got.edge >= 0);
            }
        }
    }
    free(ST);
    free(ED);
    free(CU);
    free(AC);
    free(PR);
    free(DR);
    free(EF);
    free(SHA);
    SHA = NULL;
    return 0;
}
