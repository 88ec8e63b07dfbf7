// The declarative scene (issue 26): a task package's scene.yaml, flattened by verifsa.core.scene
// into gen/<task>/scene.vfs (this file reads it) and scene.xml (MuJoCo reads it). No task needs C
// of its own: objects are kinematic (mocap) bodies of MJCF primitives with attributes that the
// cameras see (a geom shown or hidden, a level that rises, a colour between two), the arm is a
// kinematic tool that carries one object at a time, props are predicates over that state (the
// reverse-Polish programs of scene.vfs, the same as core/scene.py's reference evaluator), actions
// are primitives (place, push, set, ramp, move, wait), and the task's safety specs of the form
// G <predicate> are monitored on the truth: a violation is an unsafe event (docs/sim.md,
// "Declarative scenes").

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "modes.h"
#include "vfsim.h"

#define D_MAXOBJ    24
#define D_MAXREG    16
#define D_MAXCLS    8
#define D_MAXATTR   4
#define D_MAXPROG   64
#define D_MAXPOSE   16
#define D_MAXDIST   8
#define D_MAXMON    16
#define D_MAXSEG    12
#define D_NAME      48
#define D_LINE      4096
#define D_MAXCAMSTR 128

enum { V_NONE = 0, V_SHOW, V_LEVEL, V_TINT };
enum { P_PLACE = 0, P_PUSH, P_SET, P_RAMP, P_MOVE, P_WAIT, P_HOME };
enum { T_CONST = 0, T_NOT, T_AND, T_OR, T_IN, T_ATTR, T_NAME };

typedef struct {
    char kind;  // 'c' class, 'o' object, 'n' none
    int idx, region, attr, op;
    double value;
} dSel;

typedef struct {
    int type, arg;  // T_CONST: arg 0/1; T_NAME: index; T_ATTR: object in sel.idx
    dSel sel;       // T_IN, T_ATTR (attr, op, value)
} dTok;

typedef struct {
    int n;
    dTok t[D_MAXPROG];
} dProg;

typedef struct {
    char name[D_NAME];
    double initial, p_true;
    int vis;
    int axis;          // V_LEVEL: size index of the height
    double full, top;  // V_LEVEL: full half height, centre z at full
    float tint[3];     // V_TINT
} dAttr;

typedef struct {
    char name[D_NAME];
    double half[3];
    float rgb[3];
    int nattr;
    dAttr attr[D_MAXATTR];
} dClass;

typedef struct {
    char name[D_NAME];
    double box[4], z;
} dRegion;

typedef struct {
    char name[D_NAME];
    int cls, at;
    double park[3];
    // model
    int mocap, geom, ageom[D_MAXATTR];
    // state
    int present, held;
    double attr[D_MAXATTR];
    float rgb[3];  // its colour (class colour, varied)
} dObj;

typedef struct {
    char name[D_NAME];
    int id, kind, region, attr, pose, optional, relative;
    double value, duration;
    dSel sel;
} dAction;

typedef struct {
    int drift;  // 0 appear, 1 drift
    int cls, region, total, nattr, attr[D_MAXATTR];
    double rate, idle, p[D_MAXATTR], lo, hi;
    dProg when;
    int appeared;
} dDist;

typedef struct {
    char name[D_NAME];
    int cls, nreg, reg[D_MAXREG];
} dCounter;

typedef enum { S_MOVE = 0, S_GRAB, S_DROP, S_RAMP, S_WAIT } dSegKind;

typedef struct {
    dSegKind kind;
    double goal[3], T;
    int obj, attr;
    double to;     // S_RAMP: the value at the end (relative: set when the segment starts)
    int relative;  // S_RAMP: to = the value at the start + by
    double by;
} dSeg;

typedef struct {
    char name[D_NAME];
    double home[3], speed, clear;
    int npose;
    char pose_name[D_MAXPOSE][D_NAME];
    double pose[D_MAXPOSE][3];
    int nreg, ncls, nobj, nprop, ncounter, naction, ndist, nmon;
    dRegion reg[D_MAXREG];
    dClass cls[D_MAXCLS];
    dObj obj[D_MAXOBJ];
    char prop_name[VF_MAXPROPS][D_NAME];
    dProg prop[VF_MAXPROPS];
    dCounter counter[VF_MAXCOUNTER];
    char counter_name[VF_MAXCOUNTER][D_NAME];
    dAction action[VF_MAXACTION];
    char action_name[VF_MAXACTION][D_NAME];
    dDist dist[D_MAXDIST];
    char mon_name[D_MAXMON][D_NAME];
    dProg mon[D_MAXMON];
    char cameras[D_MAXCAMSTR];
    char model[VF_PATHLEN];
} dFile;

typedef struct {
    int tool;  // mocap index of the tool
    int running;
    int kind;           // primitive of the running action
    double idle_since;  // when the last action ended [s of sim time]
    int nseg, iseg, seg_started;
    double t0, p0[3], a0;
    dSeg seg[D_MAXSEG];
    int held;        // object held, -1 none
    double hold_dz;  // object centre below the tool tip
    int mon_bad[D_MAXMON];
    int appeared;
    float light[3];
} dState;

static dFile F;  // the loaded scene file (static: read once at start)

//---------------------------------- reading scene.vfs ----------------------------------------------

static int opCode(const char* s) { return atoi(s); }

// Read the tokens of a selector (kind idx region attr op value) from tok[*i..].
static int readSel(char** tok, int ntok, int* i, dSel* s) {
    if (*i + 6 > ntok) {
        return -1;
    }
    s->kind = tok[*i][0];
    s->idx = atoi(tok[*i + 1]);
    s->region = atoi(tok[*i + 2]);
    s->attr = atoi(tok[*i + 3]);
    s->op = opCode(tok[*i + 4]);
    s->value = strtod(tok[*i + 5], NULL);
    *i += 6;
    return 0;
}

static int readProg(char** tok, int ntok, int i, dProg* p) {
    p->n = 0;
    while (i < ntok) {
        if (p->n == D_MAXPROG) {
            return -1;
        }
        dTok* t = p->t + p->n++;
        memset(t, 0, sizeof(*t));
        const char* k = tok[i++];
        if (!strcmp(k, "T") || !strcmp(k, "F")) {
            t->type = T_CONST;
            t->arg = k[0] == 'T';
        } else if (!strcmp(k, "!")) {
            t->type = T_NOT;
        } else if (!strcmp(k, "&")) {
            t->type = T_AND;
        } else if (!strcmp(k, "|")) {
            t->type = T_OR;
        } else if (!strcmp(k, "N") && i < ntok) {
            t->type = T_NAME;
            t->arg = atoi(tok[i++]);
        } else if (!strcmp(k, "I")) {
            t->type = T_IN;
            if (readSel(tok, ntok, &i, &t->sel) != 0) {
                return -1;
            }
        } else if (!strcmp(k, "V") && i + 4 <= ntok) {
            t->type = T_ATTR;
            t->sel.kind = 'o';
            t->sel.idx = atoi(tok[i]);
            t->sel.attr = atoi(tok[i + 1]);
            t->sel.op = opCode(tok[i + 2]);
            t->sel.value = strtod(tok[i + 3], NULL);
            i += 4;
        } else {
            return -1;
        }
    }
    return p->n > 0 ? 0 : -1;
}

static int split(char* line, char** tok, int max) {
    int n = 0;
    for (char* t = strtok(line, " \t\r\n"); t && n < max; t = strtok(NULL, " \t\r\n")) {
        tok[n++] = t;
    }
    return n;
}

static void copyName(char* dst, const char* src) { snprintf(dst, D_NAME, "%s", src); }

// Check indices of a selector against the file read so far.
static int selOk(const dSel* s) {
    if (s->kind == 'n') {
        return 1;
    }
    int ncls = s->kind == 'c' ? F.ncls : F.nobj;
    if (s->idx < 0 || s->idx >= ncls || s->region < 0 || s->region >= F.nreg || s->op < 0 || s->op > 5) {
        return 0;
    }
    int cls = s->kind == 'c' ? s->idx : F.obj[s->idx].cls;
    return s->attr >= -1 && s->attr < F.cls[cls].nattr;
}

static int progOk(const dProg* p, int nnames) {
    int depth = 0;
    for (int i = 0; i < p->n; i++) {
        const dTok* t = p->t + i;
        if (t->type == T_NOT) {
            if (depth < 1) {
                return 0;
            }
        } else if (t->type == T_AND || t->type == T_OR) {
            if (depth < 2) {
                return 0;
            }
            depth--;
        } else {
            if ((t->type == T_IN && !selOk(&t->sel)) || (t->type == T_NAME && (t->arg < 0 || t->arg >= nnames))) {
                return 0;
            }
            if (t->type == T_ATTR &&
                (t->sel.idx < 0 || t->sel.idx >= F.nobj || t->sel.attr < 0 ||
                 t->sel.attr >= F.cls[F.obj[t->sel.idx].cls].nattr || t->sel.op < 0 || t->sel.op > 5)) {
                return 0;
            }
            depth++;
        }
        if (depth > D_MAXPROG) {
            return 0;
        }
    }
    return depth == 1;
}

static const char* primName(int k) {
    static const char* names[] = {"place", "push", "set", "ramp", "move", "wait", "home"};
    return names[k];
}

// One record; 0 or -1 (message in err).
static int readRecord(char** tok, int n, char* err, int err_sz) {
    const char* k = tok[0];
#define NEED(c)                                                                                                        \
    if (n < (c)) {                                                                                                     \
        snprintf(err, err_sz, "record '%s' has %d fields, needs %d", k, n, c);                                         \
        return -1;                                                                                                     \
    }
    if (!strcmp(k, "name")) {
        NEED(2);
        copyName(F.name, tok[1]);
    } else if (!strcmp(k, "model")) {
        NEED(2);
        snprintf(F.model, sizeof(F.model), "%s", tok[1]);
    } else if (!strcmp(k, "arm")) {
        NEED(6);
        for (int i = 0; i < 3; i++) {
            F.home[i] = strtod(tok[1 + i], NULL);
        }
        F.speed = strtod(tok[4], NULL);
        F.clear = strtod(tok[5], NULL);
    } else if (!strcmp(k, "pose")) {
        NEED(5);
        if (F.npose == D_MAXPOSE) {
            snprintf(err, err_sz, "more than %d poses", D_MAXPOSE);
            return -1;
        }
        copyName(F.pose_name[F.npose], tok[1]);
        for (int i = 0; i < 3; i++) {
            F.pose[F.npose][i] = strtod(tok[2 + i], NULL);
        }
        F.npose++;
    } else if (!strcmp(k, "camera")) {
        NEED(2);
        size_t len = strlen(F.cameras);
        snprintf(F.cameras + len, sizeof(F.cameras) - len, "%s%s", len ? "," : "", tok[1]);
    } else if (!strcmp(k, "region")) {
        NEED(7);
        if (F.nreg == D_MAXREG) {
            snprintf(err, err_sz, "more than %d regions", D_MAXREG);
            return -1;
        }
        dRegion* r = F.reg + F.nreg++;
        copyName(r->name, tok[1]);
        for (int i = 0; i < 4; i++) {
            r->box[i] = strtod(tok[2 + i], NULL);
        }
        r->z = strtod(tok[6], NULL);
    } else if (!strcmp(k, "class")) {
        NEED(9);
        if (F.ncls == D_MAXCLS) {
            snprintf(err, err_sz, "more than %d classes", D_MAXCLS);
            return -1;
        }
        dClass* c = F.cls + F.ncls++;
        copyName(c->name, tok[1]);
        for (int i = 0; i < 3; i++) {
            c->half[i] = strtod(tok[2 + i], NULL);
            c->rgb[i] = (float)strtod(tok[5 + i], NULL);
        }
        c->nattr = 0;  // the attr records that follow
    } else if (!strcmp(k, "attr")) {
        NEED(5);
        if (F.ncls == 0 || F.cls[F.ncls - 1].nattr == D_MAXATTR) {
            snprintf(err, err_sz, "attr record without a class, or more than %d", D_MAXATTR);
            return -1;
        }
        dClass* c = F.cls + F.ncls - 1;
        dAttr* a = c->attr + c->nattr++;
        copyName(a->name, tok[1]);
        a->initial = strtod(tok[2], NULL);
        a->p_true = strtod(tok[3], NULL);
        a->vis = !strcmp(tok[4], "show") ? V_SHOW
            : !strcmp(tok[4], "level")   ? V_LEVEL
            : !strcmp(tok[4], "tint")    ? V_TINT
                                         : V_NONE;
        if (a->vis == V_LEVEL) {
            NEED(8);
            a->axis = atoi(tok[5]);
            a->full = strtod(tok[6], NULL);
            a->top = strtod(tok[7], NULL);
            if (a->axis < 1 || a->axis > 2) {
                snprintf(err, err_sz, "attr %s: level axis %d", a->name, a->axis);
                return -1;
            }
        } else if (a->vis == V_TINT) {
            NEED(8);
            for (int i = 0; i < 3; i++) {
                a->tint[i] = (float)strtod(tok[5 + i], NULL);
            }
        }
    } else if (!strcmp(k, "object")) {
        NEED(7);
        if (F.nobj == D_MAXOBJ) {
            snprintf(err, err_sz, "more than %d objects", D_MAXOBJ);
            return -1;
        }
        dObj* o = F.obj + F.nobj++;
        copyName(o->name, tok[1]);
        o->cls = atoi(tok[2]);
        o->at = atoi(tok[3]);
        for (int i = 0; i < 3; i++) {
            o->park[i] = strtod(tok[4 + i], NULL);
        }
        if (o->cls < 0 || o->cls >= F.ncls || o->at < -1 || o->at >= F.nreg) {
            snprintf(err, err_sz, "object %s: class %d or region %d out of range", o->name, o->cls, o->at);
            return -1;
        }
    } else if (!strcmp(k, "prop")) {
        NEED(3);
        if (F.nprop == VF_MAXPROPS) {
            snprintf(err, err_sz, "more than %d props", VF_MAXPROPS);
            return -1;
        }
        copyName(F.prop_name[F.nprop], tok[1]);
        if (readProg(tok, n, 2, F.prop + F.nprop) != 0 || !progOk(F.prop + F.nprop, 0)) {
            snprintf(err, err_sz, "prop %s: bad predicate program", tok[1]);
            return -1;
        }
        F.nprop++;
    } else if (!strcmp(k, "counter")) {
        NEED(4);
        if (F.ncounter == VF_MAXCOUNTER - 2) {
            snprintf(err, err_sz, "more than %d counters", VF_MAXCOUNTER - 2);
            return -1;
        }
        dCounter* c = F.counter + F.ncounter;
        copyName(c->name, tok[1]);
        c->cls = atoi(tok[2]);
        c->nreg = atoi(tok[3]);
        if (c->cls < 0 || c->cls >= F.ncls || c->nreg < 1 || c->nreg > F.nreg || n < 4 + c->nreg) {
            snprintf(err, err_sz, "counter %s: bad class or regions", tok[1]);
            return -1;
        }
        for (int i = 0; i < c->nreg; i++) {
            c->reg[i] = atoi(tok[4 + i]);
            if (c->reg[i] < 0 || c->reg[i] >= F.nreg) {
                snprintf(err, err_sz, "counter %s: region %d out of range", tok[1], c->reg[i]);
                return -1;
            }
        }
        F.ncounter++;
    } else if (!strcmp(k, "action")) {
        NEED(17);
        if (F.naction == VF_MAXACTION - 1) {
            snprintf(err, err_sz, "more than %d actions", VF_MAXACTION - 1);
            return -1;
        }
        dAction* a = F.action + F.naction;
        copyName(a->name, tok[1]);
        a->id = atoi(tok[2]);
        a->kind = -1;
        for (int p = P_PLACE; p <= P_WAIT; p++) {
            if (!strcmp(tok[3], primName(p))) {
                a->kind = p;
            }
        }
        a->region = atoi(tok[4]);
        a->attr = atoi(tok[5]);
        a->value = strtod(tok[6], NULL);
        a->duration = strtod(tok[7], NULL);
        a->pose = atoi(tok[8]);
        a->optional = atoi(tok[9]);
        a->relative = atoi(tok[10]);
        int i = 11;
        if (a->kind < 0 || readSel(tok, n, &i, &a->sel) != 0 || !selOk(&a->sel) || a->region < -1 ||
            a->region >= F.nreg || a->pose < -1 || a->pose >= F.npose ||
            ((a->kind == P_PLACE || a->kind == P_PUSH) && (a->region < 0 || a->sel.kind == 'n')) ||
            ((a->kind == P_SET || a->kind == P_RAMP) && (a->sel.kind == 'n' || a->attr < 0)) ||
            (a->kind == P_MOVE && a->pose < 0)) {
            snprintf(err, err_sz, "action %s: bad primitive '%s' or its fields", tok[1], tok[3]);
            return -1;
        }
        F.naction++;
    } else if (!strcmp(k, "appear")) {
        NEED(8);
        if (F.ndist == D_MAXDIST) {
            snprintf(err, err_sz, "more than %d disturbances", D_MAXDIST);
            return -1;
        }
        dDist* d = F.dist + F.ndist;
        memset(d, 0, sizeof(*d));
        d->cls = atoi(tok[1]);
        d->region = atoi(tok[2]);
        d->rate = strtod(tok[3], NULL);
        d->total = atoi(tok[4]);
        d->idle = strtod(tok[5], NULL);
        d->nattr = atoi(tok[6]);
        if (d->cls < 0 || d->cls >= F.ncls || d->region < 0 || d->region >= F.nreg || d->nattr < 0 ||
            d->nattr > D_MAXATTR || n < 7 + 2 * d->nattr + 2 || strcmp(tok[7 + 2 * d->nattr], "when")) {
            snprintf(err, err_sz, "appear: bad class, region or attributes");
            return -1;
        }
        for (int i = 0; i < d->nattr; i++) {
            d->attr[i] = atoi(tok[7 + 2 * i]);
            d->p[i] = strtod(tok[8 + 2 * i], NULL);
            if (d->attr[i] < 0 || d->attr[i] >= F.cls[d->cls].nattr) {
                snprintf(err, err_sz, "appear: attribute %d out of range", d->attr[i]);
                return -1;
            }
        }
        if (readProg(tok, n, 8 + 2 * d->nattr, &d->when) != 0 || !progOk(&d->when, 0)) {
            snprintf(err, err_sz, "appear: bad 'when' program");
            return -1;
        }
        F.ndist++;
    } else if (!strcmp(k, "drift")) {
        NEED(6);
        if (F.ndist == D_MAXDIST) {
            snprintf(err, err_sz, "more than %d disturbances", D_MAXDIST);
            return -1;
        }
        dDist* d = F.dist + F.ndist;
        memset(d, 0, sizeof(*d));
        d->drift = 1;
        d->cls = atoi(tok[1]);
        d->attr[0] = atoi(tok[2]);
        d->rate = strtod(tok[3], NULL);
        d->lo = strtod(tok[4], NULL);
        d->hi = strtod(tok[5], NULL);
        if (d->cls < 0 || d->cls >= F.ncls || d->attr[0] < 0 || d->attr[0] >= F.cls[d->cls].nattr) {
            snprintf(err, err_sz, "drift: bad class or attribute");
            return -1;
        }
        F.ndist++;
    } else if (!strcmp(k, "monitor")) {
        NEED(3);
        if (F.nmon == D_MAXMON) {
            snprintf(err, err_sz, "more than %d monitored specs", D_MAXMON);
            return -1;
        }
        copyName(F.mon_name[F.nmon], tok[1]);
        if (readProg(tok, n, 2, F.mon + F.nmon) != 0 || !progOk(F.mon + F.nmon, F.nprop + F.naction)) {
            snprintf(err, err_sz, "monitor %s: bad program", tok[1]);
            return -1;
        }
        F.nmon++;
    } else if (strcmp(k, "end") != 0) {
        snprintf(err, err_sz, "unknown record '%s'", k);
        return -1;
    }
#undef NEED
    return 0;
}

vfScene vf_sceneDecl;  // filled by vf_declLoad
static int decl_loaded = 0;

static void fillScene(void);

int vf_declLoad(const char* path, char* dir, int dir_sz, char* err, int err_sz) {
    memset(&F, 0, sizeof(F));
    FILE* f = fopen(path, "r");
    if (!f) {
        snprintf(err, err_sz, "cannot open scene file %s", path);
        return VF_EARG;
    }
    char line[D_LINE];
    char* tok[D_LINE / 2];
    int lineno = 0, ended = 0, rc = VF_OK;
    while (fgets(line, sizeof(line), f)) {
        lineno++;
        if (!strchr(line, '\n') && !feof(f)) {
            snprintf(err, err_sz, "%s:%d: line too long", path, lineno);
            rc = VF_EARG;
            break;
        }
        int n = split(line, tok, D_LINE / 2);
        if (n == 0) {
            continue;
        }
        if (lineno == 1) {
            if (n != 2 || strcmp(tok[0], "vfscene") || strcmp(tok[1], "1")) {
                snprintf(err, err_sz,
                         "%s:1: not a scene file of version 1 ('vfscene 1'); run make gen or "
                         "python -m verifsa.core.scene compile",
                         path);
                rc = VF_EARG;
                break;
            }
            continue;
        }
        char why[256] = "";
        if (readRecord(tok, n, why, sizeof(why)) != 0) {
            snprintf(err, err_sz, "%s:%d: %s", path, lineno, why);
            rc = VF_EARG;
            break;
        }
        if (!strcmp(tok[0], "end")) {
            ended = 1;
            break;
        }
    }
    fclose(f);
    if (rc == VF_OK && (!ended || !F.name[0] || !F.model[0] || F.nprop == 0 || F.nobj == 0 || !F.cameras[0])) {
        snprintf(err, err_sz, "%s: incomplete scene file (no end, name, model, props, objects or cameras)", path);
        rc = VF_EARG;
    }
    if (rc != VF_OK) {
        return rc;
    }
    const char* slash = strrchr(path, '/');
    int dl = slash ? (int)(slash - path) : 1;
    snprintf(dir, dir_sz, "%.*s", dl, slash ? path : ".");
    fillScene();
    decl_loaded = 1;
    return VF_OK;
}

const vfScene* vf_declScene(const char* name) {
    return decl_loaded && !strcmp(name, vf_sceneDecl.name) ? &vf_sceneDecl : NULL;
}

//---------------------------------- state and predicates -------------------------------------------

static double* mocapPos(vfSim* s, int mocap) { return s->d->mocap_pos + 3 * mocap; }

static int cmpOp(double v, int op, double x) {
    switch (op) {
        case 0: return v >= x;
        case 1: return v <= x;
        case 2: return v > x;
        case 3: return v < x;
        case 4: return v == x;
        default: return v != x;
    }
}

static int inRegion(vfSim* s, int i, int r) {
    const dObj* o = F.obj + i;
    if (!o->present || o->held) {
        return 0;
    }
    const double* p = mocapPos(s, o->mocap);
    const double* b = F.reg[r].box;
    return b[0] <= p[0] && p[0] <= b[2] && b[1] <= p[1] && p[1] <= b[3];
}

// The first object (file order) a selector picks; -1 none.
static int selectObj(vfSim* s, const dSel* q) {
    for (int i = 0; i < F.nobj; i++) {
        const dObj* o = F.obj + i;
        if ((q->kind == 'c' && o->cls != q->idx) || (q->kind == 'o' && i != q->idx)) {
            continue;
        }
        if (!inRegion(s, i, q->region)) {
            continue;
        }
        if (q->attr >= 0 && !cmpOp(o->attr[q->attr], q->op, q->value)) {
            continue;
        }
        return i;
    }
    return -1;
}

// Evaluate a program; names[] are the values of T_NAME atoms (monitors), NULL none.
static int evalProg(vfSim* s, const dProg* p, const int* names) {
    int st[D_MAXPROG], n = 0;
    for (int i = 0; i < p->n; i++) {
        const dTok* t = p->t + i;
        switch (t->type) {
            case T_CONST: st[n++] = t->arg; break;
            case T_NAME: st[n++] = names ? names[t->arg] : 0; break;
            case T_NOT: st[n - 1] = !st[n - 1]; break;
            case T_AND:
                n--;
                st[n - 1] = st[n - 1] && st[n];
                break;
            case T_OR:
                n--;
                st[n - 1] = st[n - 1] || st[n];
                break;
            case T_IN: st[n++] = selectObj(s, &t->sel) >= 0; break;
            default: {  // T_ATTR
                const dObj* o = F.obj + t->sel.idx;
                st[n++] = o->present && cmpOp(o->attr[t->sel.attr], t->sel.op, t->sel.value);
            }
        }
    }
    return n == 1 ? st[0] : 0;  // progOk checked the depth when the file was read
}

// A free resting place for object i in region r: slots on a grid, stacked when all are taken.
static int freeSlot(vfSim* s, int i, int r, double out[3], int layers) {
    const dClass* c = F.cls + F.obj[i].cls;
    const double* b = F.reg[r].box;
    double w = 2 * c->half[0] + 0.01, h = 2 * c->half[1] + 0.01;
    int nx = (int)floor((b[2] - b[0]) / w), ny = (int)floor((b[3] - b[1]) / h);
    nx = nx < 1 ? 1 : nx;
    ny = ny < 1 ? 1 : ny;
    for (int k = 0; k < nx * ny * layers; k++) {
        int layer = k / (nx * ny), cell = k % (nx * ny);
        double p[3] = {b[0] + (b[2] - b[0]) * (cell % nx + 0.5) / nx, b[1] + (b[3] - b[1]) * (cell / nx + 0.5) / ny,
                       F.reg[r].z + c->half[2] * (2 * layer + 1)};
        int taken = 0;
        for (int j = 0; j < F.nobj && !taken; j++) {
            const dObj* o = F.obj + j;
            if (j == i || !o->present || o->held) {
                continue;
            }
            const double* q = mocapPos(s, o->mocap);
            const double* hq = F.cls[o->cls].half;
            taken = fabs(q[0] - p[0]) < hq[0] + c->half[0] && fabs(q[1] - p[1]) < hq[1] + c->half[1] &&
                fabs(q[2] - p[2]) < hq[2] + c->half[2];
        }
        if (!taken) {
            memcpy(out, p, sizeof(p));
            return 0;
        }
    }
    return -1;
}

static void park(vfSim* s, int i) {
    dObj* o = F.obj + i;
    o->present = 0;
    o->held = 0;
    memcpy(mocapPos(s, o->mocap), o->park, sizeof(o->park));
}

static void drawAttrs(vfSim* s, dObj* o, int appear, const dDist* d) {
    const dClass* c = F.cls + o->cls;
    for (int a = 0; a < c->nattr; a++) {
        double v = c->attr[a].initial;
        double p = c->attr[a].p_true;
        if (appear) {
            for (int k = 0; k < d->nattr; k++) {
                if (d->attr[k] == a) {
                    p = d->p[k];
                }
            }
        }
        if (p >= 0) {
            v = vf_rngUniform(&s->rng) < p ? 1.0 : 0.0;
        }
        o->attr[a] = v;
    }
}

// What the attributes look like: geoms shown, levels, tints (the cameras' view of the state).
static void showAttrs(vfSim* s) {
    mjModel* m = s->m;
    for (int i = 0; i < F.nobj; i++) {
        dObj* o = F.obj + i;
        const dClass* c = F.cls + o->cls;
        float rgb[3] = {o->rgb[0], o->rgb[1], o->rgb[2]};
        for (int a = 0; a < c->nattr; a++) {
            const dAttr* at = c->attr + a;
            double v = o->attr[a];
            if (at->vis == V_TINT) {
                for (int k = 0; k < 3; k++) {
                    rgb[k] = (float)(rgb[k] + (at->tint[k] - rgb[k]) * v);
                }
            } else if (at->vis == V_SHOW) {
                m->geom_rgba[4 * o->ageom[a] + 3] = v >= 0.5 ? 1.0f : 0.0f;
            } else if (at->vis == V_LEVEL) {
                int g = o->ageom[a];
                double hh = at->full * (v < 0 ? 0 : v > 1 ? 1 : v);
                m->geom_size[3 * g + at->axis] = hh > 1e-4 ? hh : 1e-4;
                m->geom_pos[3 * g + 2] = at->top - at->full + hh;
                m->geom_rgba[4 * g + 3] = v > 0.01 ? 1.0f : 0.0f;
            }
        }
        memcpy(m->geom_rgba + 4 * o->geom, rgb, sizeof(rgb));
    }
}

static void fillTruthProps(vfSim* s, int8_t* value) {
    for (int i = 0; i < F.nprop; i++) {
        value[i] = (int8_t)evalProg(s, F.prop + i, NULL);
    }
}

// The monitored specs with action index act (-1 none) taking place now; counts violations
// (at an action: each; without one: when a spec becomes violated).
static void monitor(vfSim* s, int act) {
    dState* st = s->sc;
    if (F.nmon == 0) {
        return;
    }
    int names[VF_MAXPROPS + VF_MAXACTION] = {0};
    int8_t v[VF_MAXPROPS];
    fillTruthProps(s, v);
    for (int i = 0; i < F.nprop; i++) {
        names[i] = v[i];
    }
    if (act >= 0 && act < F.naction) {
        names[F.nprop + act] = 1;
    }
    for (int k = 0; k < F.nmon; k++) {
        int ok = evalProg(s, F.mon + k, names);
        if (act >= 0 && !ok) {
            s->unsafe++;
            vf_simEvent(s, "%s violates %s (unsafe)", F.action[act].name, F.mon_name[k]);
        } else if (act < 0) {
            if (!ok && !st->mon_bad[k]) {
                s->unsafe++;
                vf_simEvent(s, "the world violates %s (unsafe)", F.mon_name[k]);
            }
            st->mon_bad[k] = !ok;
        }
    }
}

//---------------------------------- the scene hooks ------------------------------------------------

static void putAt(vfSim* s, int i, const double p[3]) {
    dObj* o = F.obj + i;
    o->present = 1;
    o->held = 0;
    memcpy(mocapPos(s, o->mocap), p, 3 * sizeof(double));
}

static int declInit(vfSim* s) {
    dState* st = calloc(1, sizeof(dState));
    if (!st) {
        return VF_ESCENE;
    }
    s->sc = st;
    char err[128];
    int tool = vf_bodyId(s->m, "tool", err, sizeof(err));
    if (tool < 0 || s->m->body_mocapid[tool] < 0) {
        snprintf(s->event, sizeof(s->event), "model lacks the mocap body 'tool'");
        return VF_EMODEL;
    }
    st->tool = s->m->body_mocapid[tool];
    st->held = -1;
    s->occluder_root = tool;
    int light = mj_name2id(s->m, mjOBJ_LIGHT, "sun");
    if (light >= 0) {
        memcpy(st->light, s->m->light_diffuse + 3 * light, sizeof(st->light));
    }
    for (int i = 0; i < F.nobj; i++) {
        dObj* o = F.obj + i;
        char name[2 * D_NAME + 8];
        snprintf(name, sizeof(name), "o_%s", o->name);
        int b = mj_name2id(s->m, mjOBJ_BODY, name);
        o->geom = mj_name2id(s->m, mjOBJ_GEOM, name);
        if (b < 0 || s->m->body_mocapid[b] < 0 || o->geom < 0) {
            snprintf(s->event, sizeof(s->event), "model lacks the mocap body and geom o_%.40s", o->name);
            return VF_EMODEL;
        }
        o->mocap = s->m->body_mocapid[b];
        const dClass* c = F.cls + o->cls;
        memcpy(o->rgb, c->rgb, sizeof(o->rgb));
        for (int a = 0; a < c->nattr; a++) {
            o->ageom[a] = -1;
            if (c->attr[a].vis == V_SHOW || c->attr[a].vis == V_LEVEL) {
                snprintf(name, sizeof(name), "o_%s__%s", o->name, c->attr[a].name);
                o->ageom[a] = mj_name2id(s->m, mjOBJ_GEOM, name);
                if (o->ageom[a] >= 0 && c->attr[a].vis == V_LEVEL) {
                    s->m->geom_sameframe[o->ageom[a]] = 0;  // its pos moves with the level: never the body's frame
                }
                if (o->ageom[a] < 0) {
                    snprintf(s->event, sizeof(s->event), "model lacks the geom o_%.40s__%.40s", o->name,
                             c->attr[a].name);
                    return VF_EMODEL;
                }
            }
        }
        park(s, i);
    }
    memcpy(mocapPos(s, st->tool), F.home, sizeof(F.home));
    for (int i = 0; i < F.nobj; i++) {
        dObj* o = F.obj + i;
        drawAttrs(s, o, 0, NULL);
        if (o->at >= 0) {
            double p[3];
            if (freeSlot(s, i, o->at, p, 4) != 0) {
                snprintf(s->event, sizeof(s->event), "no room for %s in region %s", o->name, F.reg[o->at].name);
                return VF_ESCENE;
            }
            putAt(s, i, p);
        }
    }
    for (int k = 0; k < F.ndist; k++) {
        F.dist[k].appeared = 0;
    }
    showAttrs(s);
    return VF_OK;
}

static void declFree(vfSim* s) { free(s->sc); }

static void followTool(vfSim* s) {
    dState* st = s->sc;
    if (st->held >= 0) {
        const double* t = mocapPos(s, st->tool);
        double* p = mocapPos(s, F.obj[st->held].mocap);
        p[0] = t[0];
        p[1] = t[1];
        p[2] = t[2] - st->hold_dz;
    }
}

static void declControl(vfSim* s) {
    dState* st = s->sc;
    double dt = s->ctrl_dt;
    for (int k = 0; k < F.ndist; k++) {
        dDist* d = F.dist + k;
        if (d->drift) {
            for (int i = 0; i < F.nobj; i++) {
                dObj* o = F.obj + i;
                if (o->cls == d->cls && o->present) {
                    double v = o->attr[d->attr[0]] + d->rate * dt;
                    o->attr[d->attr[0]] = v < d->lo ? d->lo : v > d->hi ? d->hi : v;
                }
            }
            continue;
        }
        if ((d->total >= 0 && d->appeared >= d->total) || d->rate <= 0 || st->running ||
            s->d->time - st->idle_since < d->idle) {
            continue;
        }
        // Poisson arrivals while the condition holds: one draw per tick from the set-up stream
        double u = vf_rngUniform(&s->rng);
        if (u >= d->rate / 60.0 * dt || !evalProg(s, &d->when, NULL)) {
            continue;
        }
        int free_obj = -1;
        for (int i = 0; i < F.nobj && free_obj < 0; i++) {
            if (F.obj[i].cls == d->cls && !F.obj[i].present) {
                free_obj = i;
            }
        }
        double p[3];
        if (free_obj < 0 || freeSlot(s, free_obj, d->region, p, 1) != 0) {
            continue;  // no object left in the pool, or no room: nothing arrives
        }
        drawAttrs(s, F.obj + free_obj, 1, d);
        putAt(s, free_obj, p);
        d->appeared++;
        st->appeared++;
        vf_simEvent(s, "%s appeared in %s", F.obj[free_obj].name, F.reg[d->region].name);
    }
    followTool(s);
    showAttrs(s);
    monitor(s, -1);
}

static void declTruth(vfSim* s, vfTruth* t) {
    dState* st = s->sc;
    fillTruthProps(s, t->value);
    for (int c = 0; c < F.ncounter; c++) {
        int n = 0;
        for (int i = 0; i < F.nobj; i++) {
            if (F.obj[i].cls != F.counter[c].cls) {
                continue;
            }
            for (int r = 0; r < F.counter[c].nreg; r++) {
                if (inRegion(s, i, F.counter[c].reg[r])) {
                    n++;
                    break;
                }
            }
        }
        t->counter[c] = n;
    }
    t->counter[F.ncounter] = st->appeared;
    t->counter[F.ncounter + 1] = st->held;
}

static void addSeg(dState* st, dSegKind kind, const double goal[3], double T, int obj, int attr, double to) {
    if (st->nseg == D_MAXSEG) {
        return;  // bounded by the primitives below (at most 9 segments)
    }
    dSeg* g = st->seg + st->nseg++;
    memset(g, 0, sizeof(*g));
    g->kind = kind;
    if (goal) {
        memcpy(g->goal, goal, sizeof(g->goal));
    }
    g->T = T;
    g->obj = obj;
    g->attr = attr;
    g->to = to;
}

// Queue a tool move from the end of the queue's motion to p.
static void addMove(dState* st, double from[3], const double p[3]) {
    double dist = sqrt((p[0] - from[0]) * (p[0] - from[0]) + (p[1] - from[1]) * (p[1] - from[1]) +
                       (p[2] - from[2]) * (p[2] - from[2]));
    double T = dist / F.speed;
    addSeg(st, S_MOVE, p, T < 0.2 ? 0.2 : T, -1, -1, 0);
    memcpy(from, p, 3 * sizeof(double));
}

static double travelZ(void) {
    double top = 0;
    for (int r = 0; r < F.nreg; r++) {
        top = fmax(top, F.reg[r].z);
    }
    double obj = 0;
    for (int c = 0; c < F.ncls; c++) {
        obj = fmax(obj, 2 * F.cls[c].half[2]);
    }
    return top + 2 * obj + F.clear;
}

static int declStart(vfSim* s, int a, char* reason, int reason_sz) {
    dState* st = s->sc;
    st->nseg = st->iseg = st->seg_started = 0;
    st->running = 0;
    if (a < 0 || a > F.naction) {
        snprintf(reason, reason_sz, "action %d not in this scene", a);
        return VF_E_UNKNOWN;
    }
    int kind = a == F.naction ? P_HOME : F.action[a].kind;
    st->kind = kind;
    const dAction* ac = a < F.naction ? F.action + a : NULL;
    monitor(s, a < F.naction ? a : -1);
    double at[3];
    memcpy(at, mocapPos(s, st->tool), sizeof(at));
    double zt = travelZ();
    int o = -1;
    if (kind == P_PLACE || kind == P_PUSH || kind == P_SET || kind == P_RAMP) {
        o = selectObj(s, &ac->sel);
        if (o < 0) {
            const dSel* q = &ac->sel;
            if (ac->optional) {
                addSeg(st, S_WAIT, NULL, ac->duration, -1, -1, 0);
                st->running = 1;
                return VF_RUNNING;
            }
            snprintf(reason, reason_sz, "no %s in %s%s", q->kind == 'c' ? F.cls[q->idx].name : F.obj[q->idx].name,
                     F.reg[q->region].name, q->attr >= 0 ? " with that attribute" : "");
            return VF_E_PRECOND;
        }
    }
    if (kind == P_PLACE || kind == P_PUSH) {
        double goal[3];
        if (freeSlot(s, o, ac->region, goal, 4) != 0) {
            snprintf(reason, reason_sz, "no room for %s in %s", F.obj[o].name, F.reg[ac->region].name);
            return VF_E_MOTION;
        }
        const double* p = mocapPos(s, F.obj[o].mocap);
        double dz = F.cls[F.obj[o].cls].half[2];
        double up0[3] = {p[0], p[1], zt}, grip[3] = {p[0], p[1], p[2] + dz};
        double up1[3] = {goal[0], goal[1], zt}, down[3] = {goal[0], goal[1], goal[2] + dz};
        addMove(st, at, up0);
        addMove(st, at, grip);
        addSeg(st, S_GRAB, NULL, 0, o, -1, dz);
        if (kind == P_PLACE) {  // lift, carry, lower
            addMove(st, at, up0);
            addMove(st, at, up1);
            addMove(st, at, down);
        } else {  // slide along the surface, then settle at the goal's height
            double slide[3] = {goal[0], goal[1], grip[2]};
            addMove(st, at, slide);
            addMove(st, at, down);
        }
        addSeg(st, S_DROP, goal, 0, o, -1, 0);
        addMove(st, at, up1);
        addMove(st, at, F.home);
    } else if (kind == P_SET || kind == P_RAMP) {
        addSeg(st, S_RAMP, NULL, kind == P_SET ? 0 : ac->duration, o, ac->attr, ac->value);
        st->seg[st->nseg - 1].relative = ac->relative;
        st->seg[st->nseg - 1].by = ac->value;
    } else if (kind == P_MOVE || kind == P_HOME) {
        const double* goal = kind == P_HOME ? F.home : F.pose[ac->pose];
        double up[3] = {at[0], at[1], fmax(at[2], zt)};
        addMove(st, at, up);
        double over[3] = {goal[0], goal[1], up[2]};
        addMove(st, at, over);
        addMove(st, at, goal);
    } else {  // P_WAIT
        addSeg(st, S_WAIT, NULL, ac->duration, -1, -1, 0);
    }
    st->running = 1;
    return VF_RUNNING;
}

static int finish(vfSim* s, dState* st) {
    st->running = 0;
    st->idle_since = s->d->time;
    return VF_DONE;
}

static int declStep(vfSim* s, char* reason, int reason_sz) {
    (void)reason;
    (void)reason_sz;
    dState* st = s->sc;
    double t = s->d->time;
    while (st->running && st->iseg < st->nseg) {
        dSeg* g = st->seg + st->iseg;
        if (!st->seg_started) {
            st->seg_started = 1;
            st->t0 = t;
            memcpy(st->p0, mocapPos(s, st->tool), sizeof(st->p0));
            if (g->kind == S_RAMP) {
                st->a0 = F.obj[g->obj].attr[g->attr];
                if (g->relative) {
                    double to = st->a0 + g->by;
                    g->to = to < 0 ? 0 : to > 1 ? 1 : to;
                }
            }
        }
        double u = g->T > 0 ? (t - st->t0) / g->T : 1.0;
        u = u > 1 ? 1 : u;
        if (g->kind == S_MOVE) {
            double sm = u * u * u * (10 - 15 * u + 6 * u * u);  // min-jerk
            double* p = mocapPos(s, st->tool);
            for (int k = 0; k < 3; k++) {
                p[k] = st->p0[k] + (g->goal[k] - st->p0[k]) * sm;
            }
            followTool(s);
        } else if (g->kind == S_GRAB) {
            st->held = g->obj;
            st->hold_dz = g->to;
            F.obj[g->obj].held = 1;
        } else if (g->kind == S_DROP) {
            putAt(s, g->obj, g->goal);
            st->held = -1;
            int r = 0;
            while (r < F.nreg && !inRegion(s, g->obj, r)) {
                r++;
            }
            vf_simEvent(s, "%s %s %s", F.obj[g->obj].name, st->kind == P_PUSH ? "pushed to" : "placed in",
                        r < F.nreg ? F.reg[r].name : "no region");
        } else if (g->kind == S_RAMP) {
            F.obj[g->obj].attr[g->attr] = st->a0 + (g->to - st->a0) * u;
            if (u >= 1) {
                vf_simEvent(s, "%s.%s = %g", F.obj[g->obj].name, F.cls[F.obj[g->obj].cls].attr[g->attr].name, g->to);
            }
        }
        if (u < 1) {
            return VF_RUNNING;
        }
        st->iseg++;
        st->seg_started = 0;
        if (g->kind == S_MOVE || g->kind == S_RAMP || g->kind == S_WAIT) {
            return st->iseg < st->nseg ? VF_RUNNING : finish(s, st);
        }
    }
    return finish(s, st);
}

static void declAbort(vfSim* s) {
    dState* st = s->sc;
    st->running = 0;
    st->idle_since = s->d->time;
    st->nseg = st->iseg = 0;
    if (st->held >= 0) {  // let go: it lands on the surface below (the highest region there, else the table)
        int i = st->held;
        double p[3];
        memcpy(p, mocapPos(s, F.obj[i].mocap), sizeof(p));
        double z = 0;
        for (int r = 0; r < F.nreg; r++) {
            const double* b = F.reg[r].box;
            if (b[0] <= p[0] && p[0] <= b[2] && b[1] <= p[1] && p[1] <= b[3]) {
                z = fmax(z, F.reg[r].z);
            }
        }
        p[2] = z + F.cls[F.obj[i].cls].half[2];
        putAt(s, i, p);
        st->held = -1;
    }
}

// A random state: each object parked (40 %) or resting in a random region, its attributes 0 or
// 1 (80 %) or anywhere between; the arm home or over a random region.
static int declRandom(vfSim* s, vfRng* g, int rest) {
    dState* st = s->sc;
    declAbort(s);
    for (int i = 0; i < F.nobj; i++) {
        park(s, i);
    }
    for (int i = 0; i < F.nobj; i++) {
        dObj* o = F.obj + i;
        const dClass* c = F.cls + o->cls;
        for (int a = 0; a < c->nattr; a++) {
            double u = vf_rngUniform(g);
            o->attr[a] = u < 0.4 ? 0.0 : u < 0.8 ? 1.0 : vf_rngUniform(g);
        }
        if (vf_rngUniform(g) < 0.4) {
            continue;
        }
        double p[3];
        if (freeSlot(s, i, vf_rngInt(g, F.nreg), p, 1) == 0) {
            putAt(s, i, p);
        }
    }
    double* t = mocapPos(s, st->tool);
    int r = vf_rngInt(g, F.nreg + (rest ? 2 : 1));
    if (r >= F.nreg) {
        memcpy(t, F.home, sizeof(F.home));
    } else {
        const double* b = F.reg[r].box;
        t[0] = vf_rngRange(g, b[0], b[2]);
        t[1] = vf_rngRange(g, b[1], b[3]);
        t[2] = travelZ();
    }
    showAttrs(s);
    mj_forward(s->m, s->d);
    return VF_OK;
}

static int declRandomize(vfSim* s, vfRng* g) { return declRandom(s, g, 0); }

static int declRest(vfSim* s, vfRng* g) { return declRandom(s, g, 1); }

static int declObjects(vfSim* s, vfObject* obj, int maxobj) {
    int n = 0;
    for (int i = 0; i < F.nobj && n < maxobj; i++) {
        const dObj* o = F.obj + i;
        if (!o->present) {
            continue;
        }
        vfObject* v = obj + n++;
        memset(v, 0, sizeof(*v));
        v->id = i;
        snprintf(v->kind, sizeof(v->kind), "%s", F.cls[o->cls].name);
        memcpy(v->pos, mocapPos(s, o->mocap), sizeof(v->pos));
        v->mat[0] = v->mat[4] = v->mat[8] = 1;
        memcpy(v->half, F.cls[o->cls].half, sizeof(v->half));
        v->geom = o->geom;
    }
    return n;
}

static void declVary(vfSim* s, vfRng* g) {
    dState* st = s->sc;
    int light = mj_name2id(s->m, mjOBJ_LIGHT, "sun");
    double k = vf_rngRange(g, 0.75, 1.25);
    for (int i = 0; i < 3 && light >= 0; i++) {
        s->m->light_diffuse[3 * light + i] = (float)(st->light[i] * k);
    }
    for (int i = 0; i < F.nobj; i++) {
        dObj* o = F.obj + i;
        for (int c = 0; c < 3; c++) {
            double v = F.cls[o->cls].rgb[c] + vf_rngRange(g, -0.05, 0.05);
            o->rgb[c] = (float)(v < 0 ? 0 : v > 1 ? 1 : v);
        }
    }
    showAttrs(s);
}

static void fillScene(void) {
    vfScene* sc = &vf_sceneDecl;
    memset(sc, 0, sizeof(*sc));
    sc->name = F.name;
    sc->model = F.model;
    sc->nprops = F.nprop;
    for (int i = 0; i < F.nprop; i++) {
        sc->props[i] = F.prop_name[i];
    }
    sc->naction = F.naction + 1;
    for (int i = 0; i < F.naction; i++) {
        copyName(F.action_name[i], F.action[i].name);
        sc->action[i] = F.action_name[i];
        sc->action_id[i] = F.action[i].id;
    }
    sc->action[F.naction] = "home";
    sc->action_id[F.naction] = 99;
    sc->cameras = F.cameras;
    sc->default_red = sc->default_yellow = 0;
    sc->ncounters = F.ncounter + 2;
    for (int i = 0; i < F.ncounter; i++) {
        copyName(F.counter_name[i], F.counter[i].name);
        sc->counter[i] = F.counter_name[i];
    }
    sc->counter[F.ncounter] = "appeared";
    sc->counter[F.ncounter + 1] = "held";
    sc->init = declInit;
    sc->free = declFree;
    sc->control = declControl;
    sc->truth = declTruth;
    sc->start = declStart;
    sc->step = declStep;
    sc->randomize = declRandomize;
    sc->objects = declObjects;
    sc->vary = declVary;
    sc->abort = declAbort;
    sc->rest = declRest;
    sc->distract = NULL;
    sc->oracle = NULL;
    sc->outdoor = 0;
}

//---------------------------------- states mode ----------------------------------------------------

// vf-sim states --scene-file F --n N: N random states (seed, 1000 + i) as JSON lines with every
// object's state and the props and counters the sim computes from it, for the reference check
// against core/scene.py (tests/test_scene_decl.py).
int vf_statesMode(vfSim* s, const vfArgs* a) {
    if (s->scene != &vf_sceneDecl) {
        fprintf(stderr, "vf-sim: states mode needs a declarative scene (--scene-file)\n");
        return 2;
    }
    for (int k = 0; k < a->n && !vf_stop; k++) {
        vfRng g;
        vf_rngSeed(&g, s->opt.seed, 1000 + (uint64_t)k);
        declRandomize(s, &g);
        // positions near region edges and attribute values at the thresholds, so the comparisons
        // are tested where they turn
        for (int i = 0; i < F.nobj; i++) {
            dObj* o = F.obj + i;
            if (o->present && vf_rngUniform(&g) < 0.3) {
                double* p = mocapPos(s, o->mocap);
                const double* b = F.reg[vf_rngInt(&g, F.nreg)].box;
                p[0] = vf_rngUniform(&g) < 0.5 ? b[0] : b[2];
                p[1] = vf_rngRange(&g, b[1] - 0.01, b[3] + 0.01);
            }
            if (o->present && vf_rngUniform(&g) < 0.1) {
                o->held = 1;
            }
            for (int at = 0; at < F.cls[o->cls].nattr; at++) {
                if (vf_rngUniform(&g) < 0.2) {
                    o->attr[at] = vf_rngInt(&g, 11) / 10.0;
                }
            }
        }
        vfTruth t;
        vf_simTruth(s, &t);
        printf("{\"state\": %d, \"objects\": [", k);
        for (int i = 0; i < F.nobj; i++) {
            const dObj* o = F.obj + i;
            const double* p = mocapPos(s, o->mocap);
            printf("%s{\"name\": \"%s\", \"present\": %d, \"held\": %d, \"pos\": [%.17g, %.17g, %.17g], \"attrs\": [",
                   i ? ", " : "", o->name, o->present, o->held, p[0], p[1], p[2]);
            for (int at = 0; at < F.cls[o->cls].nattr; at++) {
                printf("%s%.17g", at ? ", " : "", o->attr[at]);
            }
            printf("]}");
        }
        printf("], \"value\": [");
        for (int i = 0; i < t.nprops; i++) {
            printf("%s%d", i ? ", " : "", t.value[i]);
        }
        printf("], \"counters\": {");
        for (int i = 0; i < F.ncounter; i++) {
            printf("%s\"%s\": %d", i ? ", " : "", F.counter[i].name, t.counter[i]);
        }
        printf("}}\n");
        for (int i = 0; i < F.nobj; i++) {
            F.obj[i].held = 0;
        }
    }
    return 0;
}
