"""The declarative scene of a task package: `scene.yaml` (format `verifsa.scene/1`, issue 26).

A task package that carries a `scene.yaml` needs no C of its own to run: vf-sim builds its world
from it (a tabletop of MJCF primitives, regions, objects with attributes the camera can see, a
kinematic arm, cameras), evaluates its props as predicates over that world for the truth,
runs its actions as primitives the firmware times and reports, draws its disturbances, and
counts a violated safety spec of the task as an unsafe event; perception scores the same
props from pixels with rules derived from the same file (perception/declarative.py).

This module is the one reader of the file (every key checked, errors with file:line), the
predicate language and its reference evaluator (the C twin is sim/scene_decl.c, checked
against this one on random states by tests/test_scene_decl.py), and the writer of the two
files vf-sim reads, both generated into gen/<task>/ (`python -m verifsa.core.scene compile
TASK`, run by `make run` and the calibration before the simulator starts):

- `scene.xml`: the MJCF model (MuJoCo reads it itself, so no MJCF is ever written in C);
- `scene.vfs`: the scene's logic flattened to one record a line, numbers and indices only,
  so that C reads it with a line reader and sscanf, and no JSON or YAML parser is needed in
  the simulator (docs/sim.md, "Declarative scenes", has the record list).

The predicate language (props, selectors, `when` conditions, counters):

    pred   := disj ('->' pred)?            (-> only in the task's specs)
    disj   := conj (('or' | '|') conj)*
    conj   := unary (('and' | '&') unary)*
    unary  := ('not' | '!') unary | '(' pred ')' | atom
    atom   := 'true' | 'false'
            | 'any' CLASS 'in' 'region' REGION ['with' ATTR OP NUMBER]
            | OBJECT 'in' 'region' REGION ['with' ATTR OP NUMBER]
            | OBJECT '.' ATTR OP NUMBER
            | NAME                         (a prop or action, only in the task's specs)
    OP     := >= | <= | > | < | == | !=

An object is in a region when it is in the world (not parked), not held by the arm, and its
centre lies in the region's box (x0 <= x <= x1 and y0 <= y <= y1).
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence, Union

from .errors import TaskError, VerifsaError
from .keys import ANY, Schema
from .task import Task, load_task
from .yamlio import LineDict, SourceFile, check_keys, line_of

FORMAT = "verifsa.scene/1"
VFS_VERSION = 1
SHAPES = ("box", "cylinder", "sphere", "capsule")
OPS = (">=", "<=", ">", "<", "==", "!=")
PRIMITIVES = ("place", "push", "set", "ramp", "move", "wait")
MAX_OBJECTS = 24        # sim/scene_decl.c VF_DECL_MAXOBJ (and vfsim.h VF_MAXOBJ for labels)
MAX_REGIONS = 16
MAX_CLASSES = 8
MAX_ATTRS = 4           # per class
MAX_COUNTERS = 8        # vfsim.h VF_MAXCOUNTER
MAX_PROG = 64           # tokens of one compiled predicate
REF_W, REF_H = 320, 240  # vf-sim's default frame size
Vec = tuple[float, ...]

SCENE: dict[str, Schema] = {
    "format": None,
    "table": {"centre": None, "size": None, "height": None, "colour": None},
    "floor": {"colour": None},
    "regions": {ANY: {"box": None, "z": None, "colour": None}},
    "classes": {ANY: {
        "shape": None, "size": None, "colour": None,
        "attributes": {ANY: {"initial": None, "show": None, "level": None, "tint": None}},
    }},
    "objects": [{"name": None, "class": None, "count": None, "at": None}],
    "arm": {"home": None, "speed": None, "clearance": None, "colour": None},
    "poses": {ANY: None},
    "cameras": {ANY: {"pos": None, "lookat": None, "up": None, "fovy": None}},
    "props": {ANY: None},
    "actions": {ANY: {"do": None, "object": None, "region": None, "attribute": None, "value": None, "by": None,
                      "duration": None, "pose": None, "optional": None}},
    "disturbances": [{"appear": None, "region": None, "rate_per_min": None, "when": None, "total": None, "idle_s": None,
                      "attributes": None, "drift": None, "of": None, "rate_per_s": None, "min": None,
                      "max": None}],
    "counters": {ANY: {"count": None, "in": None}},
    "end": None,
}
VISUAL: dict[str, Schema] = {"shape": None, "size": None, "pos": None, "colour": None}


# --------------------------------------------------------------------------------------------
# the predicate language

@dataclass(frozen=True)
class Const:
    value: bool


@dataclass(frozen=True)
class Name:
    name: str                    # a prop or action (specs only)


@dataclass(frozen=True)
class Cmp:
    attr: str
    op: str
    value: float


@dataclass(frozen=True)
class In:
    kind: str                    # "any" (of a class) or "obj" (one object)
    target: str                  # class or object name
    region: str
    cond: Cmp | None = None


@dataclass(frozen=True)
class Attr:
    obj: str
    cmp: Cmp


@dataclass(frozen=True)
class Not:
    arg: "Pred"


@dataclass(frozen=True)
class And:
    args: tuple["Pred", ...]


@dataclass(frozen=True)
class Or:
    args: tuple["Pred", ...]


Pred = Union[Const, Name, In, Attr, Not, And, Or]
_TOKEN = re.compile(r"\s*(->|>=|<=|==|!=|[<>()!&|.]|-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?|[A-Za-z_][A-Za-z0-9_]*)")
_WORDS = {"and", "or", "not", "any", "in", "region", "with", "true", "false"}


class PredError(ValueError):
    """A predicate that does not parse or names something the scene lacks."""


class _Parser:
    def __init__(self, text: str, names: Sequence[str] | None, world: "World | None") -> None:
        self.text = text
        self.toks: list[str] = []
        pos = 0
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if not m or not m.group(1):
                if text[pos:].strip() == "":
                    break
                raise PredError(f"cannot read {text[pos:].strip()[:40]!r}")
            self.toks.append(m.group(1))
            pos = m.end()
        self.i = 0
        self.names = names
        self.world = world

    def peek(self) -> str | None:
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, want: str | None = None) -> str:
        tok = self.peek()
        if tok is None:
            raise PredError(f"ends early{' (expected ' + repr(want) + ')' if want else ''}")
        if want is not None and tok != want:
            raise PredError(f"expected {want!r}, got {tok!r}")
        self.i += 1
        return tok

    def whole(self) -> Pred:
        p = self.pred()
        if self.peek() is not None:
            raise PredError(f"unexpected {self.peek()!r}")
        return p

    def pred(self) -> Pred:
        left = self.disj()
        if self.peek() == "->":
            if self.names is None:
                raise PredError("'->' is only allowed in the task's specs")
            self.take()
            return Or((Not(left), self.pred()))
        return left

    def disj(self) -> Pred:
        args = [self.conj()]
        while self.peek() in ("or", "|"):
            self.take()
            args.append(self.conj())
        return args[0] if len(args) == 1 else Or(tuple(args))

    def conj(self) -> Pred:
        args = [self.unary()]
        while self.peek() in ("and", "&"):
            self.take()
            args.append(self.unary())
        return args[0] if len(args) == 1 else And(tuple(args))

    def unary(self) -> Pred:
        tok = self.peek()
        if tok in ("not", "!"):
            self.take()
            return Not(self.unary())
        if tok == "(":
            self.take()
            p = self.pred()
            self.take(")")
            return p
        return self.atom()

    def ident(self, what: str) -> str:
        tok = self.take()
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", tok) or tok in _WORDS:
            raise PredError(f"expected {what}, got {tok!r}")
        return tok

    def cmp(self) -> Cmp:
        attr = self.ident("an attribute")
        op = self.take()
        if op not in OPS:
            raise PredError(f"expected one of {' '.join(OPS)} after {attr!r}, got {op!r}")
        num = self.take()
        try:
            value = float(num)
        except ValueError:
            raise PredError(f"expected a number after {attr} {op}, got {num!r}") from None
        return Cmp(attr, op, value)

    def region_part(self, kind: str, target: str) -> In:
        self.take("in")
        self.take("region")
        region = self.ident("a region")
        cond = None
        if self.peek() == "with":
            self.take()
            cond = self.cmp()
        return In(kind, target, region, cond)

    def atom(self) -> Pred:
        tok = self.peek()
        if tok in ("true", "false"):
            self.take()
            return Const(tok == "true")
        if tok == "any":
            self.take()
            return self.region_part("any", self.ident("a class"))
        name = self.ident("a name")
        nxt = self.peek()
        if nxt == "in":
            return self.region_part("obj", name)
        if nxt == ".":
            self.take()
            return Attr(name, self.cmp())
        if self.names is None:
            raise PredError(f"{name!r} alone is not a predicate (expected 'any CLASS in region R', "
                            f"'OBJECT in region R' or 'OBJECT.ATTR OP NUMBER')")
        if name not in self.names:
            raise PredError(f"unknown name {name!r} (known: {', '.join(self.names)})")
        return Name(name)


def parse_pred(text: str, world: "World | None" = None, names: Sequence[str] | None = None) -> Pred:
    """Parse a predicate; with world, every class, object, region and attribute must exist."""
    p = _Parser(text, names, world).whole()
    if world is not None:
        world.check(p)
    return p


def names_of(p: Pred) -> set[str]:
    if isinstance(p, Name):
        return {p.name}
    if isinstance(p, Not):
        return names_of(p.arg)
    if isinstance(p, (And, Or)):
        return set().union(*(names_of(a) for a in p.args))
    return set()


# --------------------------------------------------------------------------------------------
# the scene

@dataclass(frozen=True)
class Visual:
    kind: str                    # show | level | tint
    shape: str = "box"
    size: Vec = ()
    pos: Vec = (0.0, 0.0, 0.0)
    colour: Vec = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Attribute:
    name: str
    initial: float               # the value an object starts with (or 1 with probability p_true)
    p_true: float | None
    visual: Visual | None


@dataclass(frozen=True)
class ObjClass:
    name: str
    shape: str
    size: Vec
    colour: Vec
    attributes: tuple[Attribute, ...]

    @property
    def half(self) -> tuple[float, float, float]:
        """Half extents of its bounding box [m]."""
        s = self.size
        if self.shape == "box":
            return (s[0], s[1], s[2])
        if self.shape == "sphere":
            return (s[0], s[0], s[0])
        if self.shape == "capsule":
            return (s[0], s[0], s[0] + s[1])
        return (s[0], s[0], s[1])

    def attr_index(self, name: str) -> int:
        for i, a in enumerate(self.attributes):
            if a.name == name:
                return i
        return -1


@dataclass(frozen=True)
class Region:
    name: str
    box: tuple[float, float, float, float]   # x0 y0 x1 y1 [m]
    z: float                                 # surface height [m]
    colour: Vec | None


@dataclass(frozen=True)
class Obj:
    name: str
    cls: str
    at: str | None               # region at the start, None: parked (out of the world)


@dataclass(frozen=True)
class CameraDecl:
    name: str
    pos: Vec
    xaxis: Vec                   # image right, in world
    yaxis: Vec                   # image up, in world
    fovy: float

    @property
    def channel(self) -> str:
        return f"VF_CAM_{self.name.upper()}"

    def project(self, p: Sequence[float], width: int = REF_W, height: int = REF_H) -> tuple[float, float] | None:
        """Pixel (x right, y down) of world point p, as vf_project (sim/world.c); None behind."""
        z = _cross(self.xaxis, self.yaxis)
        d = [p[i] - self.pos[i] for i in range(3)]
        v = [_dot(self.xaxis, d), _dot(self.yaxis, d), _dot(z, d)]
        if v[2] > -1e-6:
            return None
        f = 0.5 * height / math.tan(0.5 * self.fovy * math.pi / 180.0)
        return 0.5 * width + f * v[0] / -v[2], 0.5 * height - f * v[1] / -v[2]


@dataclass(frozen=True)
class Arm:
    home: Vec
    speed: float                 # tool speed [m/s]
    clearance: float             # travel height above the highest surface [m]
    colour: Vec


@dataclass(frozen=True)
class PropDecl:
    name: str
    text: str
    pred: Pred
    camera: str


@dataclass(frozen=True)
class ActionDecl:
    name: str
    id: int
    do: str
    select: In | None            # the object it works on (place, push, set, ramp)
    region: str = ""             # place, push: where to
    attribute: str = ""          # set, ramp
    value: float = 0.0
    duration: float = 0.0        # ramp, wait [s]
    pose: str = ""               # move
    optional: bool = False       # no object to work on: DONE after `duration` instead of FAILED
    relative: bool = False       # set, ramp: `by` (added, the result clipped to [0, 1]), not `value`


@dataclass(frozen=True)
class Disturbance:
    kind: str                    # appear | drift
    cls: str = ""                # appear: class; drift: class of the objects that drift
    region: str = ""
    rate_per_min: float = 0.0
    when: Pred | None = None
    total: int = -1              # appear: at most this many (-1: no limit)
    idle_s: float = 0.0          # appear: only after the arm has been idle this long [s]
    attributes: tuple[tuple[str, float], ...] = ()   # appear: attribute, probability of 1
    attr: str = ""               # drift
    rate_per_s: float = 0.0
    lo: float = 0.0
    hi: float = 1.0


@dataclass(frozen=True)
class Counter:
    name: str
    cls: str
    regions: tuple[str, ...]


@dataclass(frozen=True)
class Monitor:
    spec: str
    pred: Pred                   # must hold at every step (G pred), over props and action names


@dataclass
class World:
    """The parts a predicate may name, for checking it."""

    regions: dict[str, Region]
    classes: dict[str, ObjClass]
    objects: list[Obj]

    def obj(self, name: str) -> Obj | None:
        return next((o for o in self.objects if o.name == name), None)

    def class_of_target(self, kind: str, target: str) -> ObjClass:
        if kind == "any":
            if target not in self.classes:
                raise PredError(f"unknown class {target!r} (known: {', '.join(self.classes) or 'none'})")
            return self.classes[target]
        o = self.obj(target)
        if o is None:
            raise PredError(f"unknown object {target!r} (known: {', '.join(x.name for x in self.objects)})")
        return self.classes[o.cls]

    def check(self, p: Pred) -> None:
        if isinstance(p, In):
            c = self.class_of_target(p.kind, p.target)
            if p.region not in self.regions:
                raise PredError(f"unknown region {p.region!r} (known: {', '.join(self.regions)})")
            if p.cond is not None and c.attr_index(p.cond.attr) < 0:
                raise PredError(f"class {c.name!r} has no attribute {p.cond.attr!r}")
        elif isinstance(p, Attr):
            c = self.class_of_target("obj", p.obj)
            if c.attr_index(p.cmp.attr) < 0:
                raise PredError(f"object {p.obj!r} (class {c.name!r}) has no attribute {p.cmp.attr!r}")
        elif isinstance(p, Not):
            self.check(p.arg)
        elif isinstance(p, (And, Or)):
            for a in p.args:
                self.check(a)


@dataclass
class Scene:
    path: Path
    task: str
    table: tuple[Vec, Vec, float, Vec] | None     # centre (x, y), half size (x, y), height, colour
    floor: Vec
    world: World
    arm: Arm
    poses: dict[str, Vec]
    cameras: dict[str, CameraDecl]
    props: list[PropDecl]                          # task order
    actions: list[ActionDecl]                      # task id order
    disturbances: list[Disturbance]
    counters: list[Counter]
    end: str
    monitors: list[Monitor]
    unmonitored: list[str] = field(default_factory=list)   # specs not of the form G <predicate>

    @property
    def regions(self) -> dict[str, Region]:
        return self.world.regions

    @property
    def classes(self) -> dict[str, ObjClass]:
        return self.world.classes

    @property
    def objects(self) -> list[Obj]:
        return self.world.objects

    def prop(self, name: str) -> PropDecl:
        return next(p for p in self.props if p.name == name)


def scene_path(task: Task) -> Path:
    return task.root / "scene.yaml"


def has_scene(task: Task) -> bool:
    return scene_path(task).is_file()


# --------------------------------------------------------------------------------------------
# the reader

class _Reader:
    def __init__(self, src: SourceFile) -> None:
        self.src = src

    def fail(self, d: Any, key: Any, why: str) -> VerifsaError:
        return self.src.fail(line_of(d, key), why)

    def num(self, d: Any, key: str, default: float | None = None, lo: float = -math.inf,
            hi: float = math.inf) -> float:
        if not isinstance(d, dict) or key not in d:
            if default is None:
                raise self.fail(d, key, f"missing {key!r}")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
            raise self.fail(d, key, f"{key!r} must be a number in [{lo}, {hi}], got {v!r}")
        return float(v)

    def vec(self, d: Any, key: str, n: int | tuple[int, ...], default: Vec | None = None, lo: float = -math.inf,
            hi: float = math.inf) -> Vec:
        if not isinstance(d, dict) or key not in d:
            if default is None:
                raise self.fail(d, key, f"missing {key!r}")
            return default
        v = d[key]
        ns = (n,) if isinstance(n, int) else n
        if (not isinstance(v, list) or len(v) not in ns
                or not all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
                           and lo <= x <= hi for x in v)):
            raise self.fail(d, key, f"{key!r} must be a list of {' or '.join(map(str, ns))} numbers in "
                                    f"[{lo}, {hi}], got {v!r}")
        return tuple(float(x) for x in v)

    def colour(self, d: Any, key: str, default: Vec | None = None) -> Vec:
        return self.vec(d, key, 3, default, 0.0, 1.0)

    def text(self, d: Any, key: str, default: str | None = None) -> str:
        if not isinstance(d, dict) or key not in d:
            if default is None:
                raise self.fail(d, key, f"missing {key!r}")
            return default
        v = d[key]
        if not isinstance(v, str) or not v.strip():
            raise self.fail(d, key, f"{key!r} must be a non-empty string, got {v!r}")
        return v.strip()

    def ident(self, d: Any, key: str, what: str) -> str:
        v = self.text(d, key)
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", v) or v in _WORDS:
            raise self.fail(d, key, f"{what} name {v!r} is not an identifier (and not a word of the predicates)")
        return v

    def mapping(self, d: Any, key: str, required: bool = False) -> LineDict:
        v = d.get(key) if isinstance(d, dict) else None
        if v is None and not required:
            out = LineDict()
            out.lines, out.line = {}, line_of(d, key) or 1
            return out
        if not isinstance(v, LineDict):
            raise self.fail(d, key, f"{key!r} must be a mapping, got {v!r}")
        return v

    def name_key(self, d: LineDict, key: Any, what: str) -> str:
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key) or key in _WORDS:
            raise self.fail(d, key, f"{what} name {key!r} is not an identifier (and not a word of the predicates)")
        return key

    def pred(self, d: Any, key: Any, text: Any, world: World) -> Pred:
        if not isinstance(text, str) or not text.strip():
            raise self.fail(d, key, f"{key!r} must be a predicate (a string), got {text!r}")
        try:
            return parse_pred(text, world)
        except PredError as e:
            raise self.fail(d, key, f"predicate {text.strip()!r}: {e}") from None

    def shape(self, d: Any) -> tuple[str, Vec]:
        shape = self.text(d, "shape", "box")
        if shape not in SHAPES:
            raise self.fail(d, "shape", f"shape {shape!r} is not one of {', '.join(SHAPES)} (MJCF primitives)")
        n = {"box": 3, "cylinder": 2, "sphere": 1, "capsule": 2}[shape]
        return shape, self.vec(d, "size", n, lo=1e-4, hi=5.0)


def load_scene(task: Task) -> Scene:
    """Read and check the task's scene.yaml; TaskError with file:line on anything wrong."""
    path = scene_path(task)
    if not path.is_file():
        raise TaskError(f"{task.root}: no scene.yaml (the simulator's scene of this task)")
    src = SourceFile(path, TaskError)
    d = src.data
    if not isinstance(d, LineDict):
        raise src.fail(1, "scene.yaml must be a mapping")
    check_keys(src, d, SCENE)
    r = _Reader(src)
    fmt = r.text(d, "format")
    if fmt != FORMAT:
        raise r.fail(d, "format", f"format {fmt!r} is not {FORMAT!r} (the only version this verifsa reads)")

    table = None
    if "table" in d:
        t = r.mapping(d, "table", True)
        size = r.vec(t, "size", 2, lo=0.05, hi=10.0)
        table = (r.vec(t, "centre", 2, (0.55, 0.0)), (size[0] / 2, size[1] / 2), r.num(t, "height", 0.4, 0.0, 2.0),
                 r.colour(t, "colour", (0.62, 0.56, 0.48)))
    floor = r.colour(r.mapping(d, "floor"), "colour", (0.30, 0.31, 0.33))
    surface = table[2] if table else 0.0

    regions: dict[str, Region] = {}
    rd = r.mapping(d, "regions", True)
    for name, v in rd.items():
        r.name_key(rd, name, "region")
        if not isinstance(v, LineDict):
            raise r.fail(rd, name, f"region {name!r} must be a mapping with box: [x0, y0, x1, y1]")
        b = r.vec(v, "box", 4, lo=-10, hi=10)
        if not (b[0] < b[2] and b[1] < b[3]):
            raise r.fail(v, "box", f"region {name!r}: box {list(b)} needs x0 < x1 and y0 < y1")
        regions[name] = Region(name, (b[0], b[1], b[2], b[3]), r.num(v, "z", surface, 0.0, 3.0),
                               r.colour(v, "colour") if "colour" in v else None)
    if not regions or len(regions) > MAX_REGIONS:
        raise r.fail(d, "regions", f"a scene has 1 to {MAX_REGIONS} regions, got {len(regions)}")

    classes: dict[str, ObjClass] = {}
    cd = r.mapping(d, "classes", True)
    for name, v in cd.items():
        r.name_key(cd, name, "class")
        if not isinstance(v, LineDict):
            raise r.fail(cd, name, f"class {name!r} must be a mapping (shape, size, colour, attributes)")
        shape, size = r.shape(v)
        attrs: list[Attribute] = []
        ad = r.mapping(v, "attributes")
        for an, av in ad.items():
            r.name_key(ad, an, "attribute")
            if not isinstance(av, LineDict):
                raise r.fail(ad, an, f"attribute {an!r} must be a mapping (initial, and show, level or tint)")
            init = av.get("initial", 0)
            p_true = None
            if isinstance(init, LineDict):
                check_keys(src, init, {"p_true": None}, f"classes.{name}.attributes.{an}.initial")
                p_true = r.num(init, "p_true", lo=0.0, hi=1.0)
                initial = 0.0
            else:
                initial = r.num(av, "initial", 0.0, 0.0, 1.0)
            kinds = [k for k in ("show", "level", "tint") if k in av]
            if len(kinds) > 1:
                raise r.fail(av, kinds[1], f"attribute {an!r}: one of show, level, tint, not {' and '.join(kinds)}")
            visual = None
            if kinds == ["tint"]:
                visual = Visual("tint", colour=r.colour(av, "tint"))
            elif kinds:
                vd = av[kinds[0]]
                if not isinstance(vd, LineDict):
                    raise r.fail(av, kinds[0], f"attribute {an!r}: {kinds[0]} must be a geom (shape, size, pos, colour)")
                check_keys(src, vd, VISUAL, f"classes.{name}.attributes.{an}.{kinds[0]}")
                vs, vz = r.shape(vd)
                if kinds[0] == "level" and vs not in ("box", "cylinder"):
                    raise r.fail(vd, "shape", f"attribute {an!r}: a level is a box or a cylinder, not {vs!r}")
                visual = Visual(kinds[0], vs, vz, r.vec(vd, "pos", 3, (0.0, 0.0, 0.0), -2, 2), r.colour(vd, "colour"))
            attrs.append(Attribute(an, initial, p_true, visual))
        if len(attrs) > MAX_ATTRS:
            raise r.fail(v, "attributes", f"class {name!r}: at most {MAX_ATTRS} attributes, got {len(attrs)}")
        classes[name] = ObjClass(name, shape, size, r.colour(v, "colour"), tuple(attrs))
    if not classes or len(classes) > MAX_CLASSES:
        raise r.fail(d, "classes", f"a scene has 1 to {MAX_CLASSES} classes, got {len(classes)}")

    objects: list[Obj] = []
    od = d.get("objects")
    if not isinstance(od, list) or not od:
        raise r.fail(d, "objects", "'objects' must be a non-empty list of {class, name or count, at}")
    for i, o in enumerate(od):
        if not isinstance(o, LineDict):
            raise r.fail(od, i, f"an object must be a mapping, got {o!r}")
        cls = r.text(o, "class")
        if cls not in classes:
            raise r.fail(o, "class", f"unknown class {cls!r} (known: {', '.join(classes)})")
        at = r.text(o, "at", "parked")
        if at != "parked" and at not in regions:
            raise r.fail(o, "at", f"unknown region {at!r} (known: parked, {', '.join(regions)})")
        if "name" in o and "count" in o:
            raise r.fail(o, "count", "an object has a name or a count, not both")
        if "name" in o:
            names = [r.ident(o, "name", "object")]
        else:
            n = o.get("count", 1)
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_OBJECTS:
                raise r.fail(o, "count", f"'count' must be an integer in [1, {MAX_OBJECTS}], got {n!r}")
            first = sum(1 for x in objects if x.cls == cls)
            names = [f"{cls}{first + k}" for k in range(n)]
        for nm in names:
            if any(x.name == nm for x in objects) or nm in classes or nm in regions:
                raise r.fail(o, "name" if "name" in o else "count", f"object name {nm!r} is used twice")
            objects.append(Obj(nm, cls, None if at == "parked" else at))
    if len(objects) > MAX_OBJECTS:
        raise r.fail(d, "objects", f"at most {MAX_OBJECTS} objects, got {len(objects)}")
    world = World(regions, classes, objects)

    ad = r.mapping(d, "arm", True)
    arm = Arm(r.vec(ad, "home", 3, lo=-5, hi=5), r.num(ad, "speed", 0.5, 0.01, 5.0),
              r.num(ad, "clearance", 0.12, 0.02, 1.0), r.colour(ad, "colour", (0.35, 0.37, 0.42)))
    poses: dict[str, Vec] = {"home": arm.home}
    pd = r.mapping(d, "poses")
    for name in pd:
        r.name_key(pd, name, "pose")
        if name == "home":
            raise r.fail(pd, name, "the pose 'home' is the arm's (arm.home)")
        poses[name] = r.vec(pd, name, 3, lo=-5, hi=5)

    cameras: dict[str, CameraDecl] = {}
    camd = r.mapping(d, "cameras", True)
    for name, v in camd.items():
        r.name_key(camd, name, "camera")
        if not isinstance(v, LineDict):
            raise r.fail(camd, name, f"camera {name!r} must be a mapping (pos, lookat, up, fovy)")
        pos = r.vec(v, "pos", 3, lo=-20, hi=20)
        look = r.vec(v, "lookat", 3, lo=-20, hi=20)
        fwd = _norm(tuple(look[i] - pos[i] for i in range(3)))
        if fwd is None:
            raise r.fail(v, "lookat", f"camera {name!r}: lookat is its pos")
        up = r.vec(v, "up", 3, (1.0, 0.0, 0.0) if abs(fwd[2]) > 0.95 else (0.0, 0.0, 1.0), -1, 1)
        x = _norm(_cross(fwd, up))
        if x is None:
            raise r.fail(v, "up", f"camera {name!r}: up {list(up)} is along the line of sight")
        y = _cross(x, fwd)
        cameras[name] = CameraDecl(name, pos, x, y, r.num(v, "fovy", 50.0, 5.0, 150.0))
    if not cameras or len(cameras) > 4:
        raise r.fail(d, "cameras", f"a scene has 1 to 4 cameras, got {len(cameras)}")

    props: list[PropDecl] = []
    prd = r.mapping(d, "props", True)
    for name in prd:
        if name not in [p.name for p in task.props]:
            raise r.fail(prd, name, f"prop {name!r} is not one of the task's ({', '.join(p.name for p in task.props)})")
    for tp in task.props:
        if tp.name not in prd:
            raise r.fail(d, "props", f"the task's prop {tp.name!r} has no predicate here")
        v = prd[tp.name]
        camera = next(iter(cameras))
        if isinstance(v, LineDict):
            check_keys(src, v, {"holds": None, "camera": None}, f"props.{tp.name}")
            camera = r.text(v, "camera", camera)
            if camera not in cameras:
                raise r.fail(v, "camera", f"unknown camera {camera!r} (known: {', '.join(cameras)})")
            text = r.text(v, "holds")
            props.append(PropDecl(tp.name, text, r.pred(v, "holds", text, world), camera))
        else:
            props.append(PropDecl(tp.name, str(v), r.pred(prd, tp.name, v, world), camera))

    actions: list[ActionDecl] = []
    acd = r.mapping(d, "actions", True)
    task_actions = {a.name: a for a in task.actions}
    for name in acd:
        if name not in task_actions:
            raise r.fail(acd, name, f"action {name!r} is not one of the task's ({', '.join(task_actions)})")
    for ta in sorted(task.actions, key=lambda a: a.id):
        if ta.name not in acd:
            raise r.fail(d, "actions", f"the task's action {ta.name!r} has no primitive here")
        v = acd[ta.name]
        if not isinstance(v, LineDict):
            raise r.fail(acd, ta.name, f"action {ta.name!r} must be a mapping with do: {'|'.join(PRIMITIVES)}")
        do = r.text(v, "do")
        if do not in PRIMITIVES:
            raise r.fail(v, "do", f"primitive {do!r} is not one of {', '.join(PRIMITIVES)}")
        allowed = {"place": {"object", "region", "optional", "duration"}, "push": {"object", "region", "optional", "duration"},
                   "set": {"object", "attribute", "value", "by", "optional"},
                   "ramp": {"object", "attribute", "value", "by", "duration", "optional"},
                   "move": {"pose"}, "wait": {"duration"}}[do] | {"do"}
        for k in v:
            if k not in allowed:
                raise r.fail(v, k, f"primitive {do!r} takes {', '.join(sorted(allowed))}, not {k!r}")
        select = None
        if do in ("place", "push", "set", "ramp"):
            p = r.pred(v, "object", r.text(v, "object"), world)
            if not isinstance(p, In):
                raise r.fail(v, "object", f"action {ta.name!r}: object must be 'any CLASS in region R [with ...]' "
                                          f"or 'OBJECT in region R', got {v['object']!r}")
            select = p
        region = ""
        if do in ("place", "push"):
            region = r.text(v, "region")
            if region not in regions:
                raise r.fail(v, "region", f"unknown region {region!r} (known: {', '.join(regions)})")
        attribute = ""
        if do in ("set", "ramp"):
            assert select is not None
            attribute = r.text(v, "attribute")
            c = world.class_of_target(select.kind, select.target)
            if c.attr_index(attribute) < 0:
                raise r.fail(v, "attribute", f"class {c.name!r} has no attribute {attribute!r}")
        pose = ""
        if do == "move":
            pose = r.text(v, "pose")
            if pose not in poses:
                raise r.fail(v, "pose", f"unknown pose {pose!r} (known: {', '.join(poses)})")
        opt = v.get("optional", False)
        if not isinstance(opt, bool):
            raise r.fail(v, "optional", f"'optional' must be true or false, got {opt!r}")
        dur_default = 1.0 if do in ("ramp", "wait") else 0.0
        if "value" in v and "by" in v:
            raise r.fail(v, "by", f"action {ta.name!r}: value or by, not both")
        relative = "by" in v
        value = r.num(v, "by", lo=-1.0, hi=1.0) if relative else r.num(v, "value", 1.0, 0.0, 1.0)
        actions.append(ActionDecl(ta.name, ta.id, do, select, region, attribute, value,
                                  r.num(v, "duration", dur_default, 0.0, 600.0), pose, opt, relative))

    disturbances: list[Disturbance] = []
    dd = d.get("disturbances", [])
    if not isinstance(dd, list):
        raise r.fail(d, "disturbances", "'disturbances' must be a list")
    for i, v in enumerate(dd):
        if not isinstance(v, LineDict) or ("appear" in v) == ("drift" in v):
            raise r.fail(dd, i, "a disturbance is a mapping with appear: CLASS or drift: ATTRIBUTE")
        if "appear" in v:
            for k in v:
                if k not in ("appear", "region", "rate_per_min", "when", "total", "idle_s", "attributes"):
                    raise r.fail(v, k, f"an appear disturbance takes region, rate_per_min, when, total, idle_s, "
                                       f"attributes, not {k!r}")
            cls = r.text(v, "appear")
            if cls not in classes:
                raise r.fail(v, "appear", f"unknown class {cls!r} (known: {', '.join(classes)})")
            region = r.text(v, "region")
            if region not in regions:
                raise r.fail(v, "region", f"unknown region {region!r} (known: {', '.join(regions)})")
            when = r.pred(v, "when", v["when"], world) if "when" in v else None
            total = v.get("total", -1)
            if isinstance(total, bool) or not isinstance(total, int) or total < -1:
                raise r.fail(v, "total", f"'total' must be a non-negative integer, got {total!r}")
            atd = r.mapping(v, "attributes")
            attrs_p: list[tuple[str, float]] = []
            for an in atd:
                if classes[cls].attr_index(str(an)) < 0:
                    raise r.fail(atd, an, f"class {cls!r} has no attribute {an!r}")
                av = atd[an]
                if not isinstance(av, LineDict):
                    raise r.fail(atd, an, f"attribute {an!r}: expected {{p_true: P}}, got {av!r}")
                check_keys(src, av, {"p_true": None}, f"disturbances[{i + 1}].attributes.{an}")
                attrs_p.append((str(an), r.num(av, "p_true", lo=0.0, hi=1.0)))
            disturbances.append(Disturbance("appear", cls, region, r.num(v, "rate_per_min", lo=0.0, hi=600.0), when,
                                            total, r.num(v, "idle_s", 0.0, 0.0, 600.0), tuple(attrs_p)))
        else:
            for k in v:
                if k not in ("drift", "of", "rate_per_s", "min", "max"):
                    raise r.fail(v, k, f"a drift disturbance takes of, rate_per_s, min, max, not {k!r}")
            cls = r.text(v, "of")
            if cls not in classes:
                raise r.fail(v, "of", f"unknown class {cls!r} (known: {', '.join(classes)})")
            attr = r.text(v, "drift")
            if classes[cls].attr_index(attr) < 0:
                raise r.fail(v, "drift", f"class {cls!r} has no attribute {attr!r}")
            lo, hi = r.num(v, "min", 0.0, 0.0, 1.0), r.num(v, "max", 1.0, 0.0, 1.0)
            if lo > hi:
                raise r.fail(v, "min", f"min {lo} is above max {hi}")
            disturbances.append(Disturbance("drift", cls, attr=attr, rate_per_s=r.num(v, "rate_per_s", lo=-10, hi=10),
                                            lo=lo, hi=hi))

    counters: list[Counter] = []
    cnd = r.mapping(d, "counters")
    for name, v in cnd.items():
        r.name_key(cnd, name, "counter")
        if name in ("t", "nevents", "unsafe", "event", "props", "value", "appeared", "held") or name in regions:
            raise r.fail(cnd, name, f"counter name {name!r} is taken (generic truth field or built-in counter)")
        if not isinstance(v, LineDict):
            raise r.fail(cnd, name, f"counter {name!r} must be a mapping {{count: CLASS, in: [REGION, ...]}}")
        cls = r.text(v, "count")
        if cls not in classes:
            raise r.fail(v, "count", f"unknown class {cls!r} (known: {', '.join(classes)})")
        ins = v.get("in")
        ins = [ins] if isinstance(ins, str) else ins
        if not isinstance(ins, list) or not ins or not all(isinstance(x, str) and x in regions for x in ins):
            raise r.fail(v, "in", f"'in' must be a region or a list of regions (known: {', '.join(regions)}), got {v.get('in')!r}")
        counters.append(Counter(name, cls, tuple(ins)))
    if len(counters) + 2 > MAX_COUNTERS:
        raise r.fail(d, "counters", f"at most {MAX_COUNTERS - 2} counters (appeared and held are built in)")

    end = r.text(d, "end") if "end" in d else ""
    if end:  # the launcher's grammar (core/endcond.py), over the props and the counters the sim reports
        from verifsa.core.endcond import parse_end
        try:
            parse_end(end, [p.name for p in task.props], [c.name for c in counters] + ["appeared", "held"])
        except VerifsaError as e:
            raise r.fail(d, "end", str(e)) from None

    names = [p.name for p in task.props] + [a.name for a in task.actions]
    monitors: list[Monitor] = []
    unmonitored: list[str] = []
    for s in task.specs:
        m = re.fullmatch(r"\s*G\s*(.*)", s.ltl)
        body = m.group(1) if m else ""
        try:
            if not m or re.search(r"\b[GFXUWR]\b", body):
                raise PredError("not G of a propositional formula")
            monitors.append(Monitor(s.name, parse_pred(body, None, names)))
        except PredError:
            unmonitored.append(s.name)

    return Scene(path, task.name, table, floor, world, arm, poses, cameras, props, actions, disturbances, counters,
                 end, monitors, unmonitored)


# --------------------------------------------------------------------------------------------
# the reference evaluator

@dataclass
class ObjState:
    present: bool
    held: bool
    pos: tuple[float, float, float]
    attrs: list[float]


def _cmp(v: float, c: Cmp) -> bool:
    return {">=": v >= c.value, "<=": v <= c.value, ">": v > c.value, "<": v < c.value,
            "==": v == c.value, "!=": v != c.value}[c.op]


def in_region(st: ObjState, reg: Region) -> bool:
    x0, y0, x1, y1 = reg.box
    return st.present and not st.held and x0 <= st.pos[0] <= x1 and y0 <= st.pos[1] <= y1


def holds(scene: Scene, p: Pred, state: Sequence[ObjState], names: Mapping[str, bool] | None = None) -> bool:
    """The value of p in a world state (one ObjState per scene object, scene order)."""
    if isinstance(p, Const):
        return p.value
    if isinstance(p, Name):
        return bool(names and names.get(p.name, False))
    if isinstance(p, Not):
        return not holds(scene, p.arg, state, names)
    if isinstance(p, And):
        return all(holds(scene, a, state, names) for a in p.args)
    if isinstance(p, Or):
        return any(holds(scene, a, state, names) for a in p.args)
    if isinstance(p, Attr):
        i = next(k for k, o in enumerate(scene.objects) if o.name == p.obj)
        c = scene.classes[scene.objects[i].cls]
        return state[i].present and _cmp(state[i].attrs[c.attr_index(p.cmp.attr)], p.cmp)
    return select(scene, p, state) >= 0


def select(scene: Scene, p: In, state: Sequence[ObjState]) -> int:
    """The first object (scene order) that p's quantifier picks, -1 none."""
    reg = scene.regions[p.region]
    for i, o in enumerate(scene.objects):
        if (o.cls if p.kind == "any" else o.name) != p.target:
            continue
        st = state[i]
        if not in_region(st, reg):
            continue
        if p.cond is not None and not _cmp(st.attrs[scene.classes[o.cls].attr_index(p.cond.attr)], p.cond):
            continue
        return i
    return -1


def truth(scene: Scene, state: Sequence[ObjState]) -> list[bool]:
    return [holds(scene, p.pred, state) for p in scene.props]


def counter_values(scene: Scene, state: Sequence[ObjState]) -> dict[str, int]:
    out: dict[str, int] = {}
    for c in scene.counters:
        out[c.name] = sum(1 for i, o in enumerate(scene.objects) if o.cls == c.cls
                          and any(in_region(state[i], scene.regions[r]) for r in c.regions))
    return out


def counter_names(scene: Scene) -> list[str]:
    """The scene's truth counters as vf-sim reports them: the declared ones, then appeared, held."""
    return [c.name for c in scene.counters] + ["appeared", "held"]


# --------------------------------------------------------------------------------------------
# the writers: scene.xml (MJCF) and scene.vfs (vf-sim's flat form)

def _f(x: float) -> str:
    return repr(float(x))


def _v(xs: Sequence[float]) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def park_pos(k: int) -> tuple[float, float, float]:
    """Where parked object k waits: under the floor, out of every camera's view above it."""
    return (0.1 * (k % 6), 0.1 * (k // 6), -0.5)


def rest_z(scene: Scene, o: Obj, region: str) -> float:
    return scene.regions[region].z + scene.classes[o.cls].half[2]


def mjcf(scene: Scene) -> str:
    """The MJCF model of the scene (bodies, geoms and cameras named as scene.vfs says)."""
    out = [f'<!-- generated from {scene.path.name} of task {scene.task} by verifsa.core.scene; never edit -->',
           f'<mujoco model="{scene.task}">', '  <compiler autolimits="true" angle="radian"/>',
           '  <option timestep="0.01" gravity="0 0 -9.81"/>',
           '  <visual>', '    <global offwidth="1280" offheight="960"/>',
           '    <quality shadowsize="2048" offsamples="0"/>',
           '    <headlight ambient="0.3 0.3 0.3" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>',
           '  </visual>', '  <default>', '    <geom contype="0" conaffinity="0"/>', '  </default>', '  <worldbody>',
           '    <light name="sun" pos="0.4 0.3 2.5" dir="0 0 -1" directional="true" castshadow="false" '
           'diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>',
           f'    <geom name="floor" type="plane" size="3 3 0.5" rgba="{_v(scene.floor)} 1"/>']
    if scene.table:
        (cx, cy), (hx, hy), h, col = scene.table
        out.append(f'    <geom name="table_top" type="box" size="{hx:.6g} {hy:.6g} 0.02" pos="{cx:.6g} {cy:.6g} {h - 0.02:.6g}" '
                   f'rgba="{_v(col)} 1"/>')
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            out.append(f'    <geom type="box" size="0.02 0.02 {h / 2 - 0.02:.6g}" pos="{cx + sx * (hx - 0.04):.6g} '
                       f'{cy + sy * (hy - 0.04):.6g} {h / 2 - 0.02:.6g}" rgba="0.4 0.35 0.3 1"/>')
    for reg in scene.regions.values():
        if reg.colour is not None:
            x0, y0, x1, y1 = reg.box
            out.append(f'    <geom name="r_{reg.name}" type="box" size="{(x1 - x0) / 2:.6g} {(y1 - y0) / 2:.6g} 0.001" '
                       f'pos="{(x0 + x1) / 2:.6g} {(y0 + y1) / 2:.6g} {reg.z + 0.001:.6g}" rgba="{_v(reg.colour)} 1"/>')
    for cam in scene.cameras.values():
        out.append(f'    <camera name="{cam.name}" pos="{_v(cam.pos)}" xyaxes="{_v(cam.xaxis)} {_v(cam.yaxis)}" '
                   f'fovy="{cam.fovy:.6g}"/>')
    a = scene.arm
    out += [f'    <body name="tool" mocap="true" pos="{_v(a.home)}">',
            f'      <geom name="tool_column" type="capsule" fromto="0 0 0.05 0 0 0.3" size="0.018" rgba="{_v(a.colour)} 1"/>',
            f'      <geom name="tool_hand" type="box" size="0.04 0.012 0.008" pos="0 0 0.04" rgba="{_v(a.colour)} 1"/>',
            '      <geom type="box" size="0.004 0.010 0.02" pos=" 0.036 0 0.02" rgba="0.2 0.2 0.22 1"/>',
            '      <geom type="box" size="0.004 0.010 0.02" pos="-0.036 0 0.02" rgba="0.2 0.2 0.22 1"/>',
            '    </body>']
    for k, o in enumerate(scene.objects):
        c = scene.classes[o.cls]
        pos = park_pos(k)
        out.append(f'    <body name="o_{o.name}" mocap="true" pos="{_v(pos)}">')
        out.append(f'      <geom name="o_{o.name}" type="{c.shape}" size="{_v(c.size)}" rgba="{_v(c.colour)} 1"/>')
        for at in c.attributes:
            vis = at.visual
            if vis is None or vis.kind == "tint":
                continue
            out.append(f'      <geom name="o_{o.name}__{at.name}" type="{vis.shape}" size="{_v(vis.size)}" '
                       f'pos="{_v(vis.pos)}" rgba="{_v(vis.colour)} 1"/>')
        out.append('    </body>')
    out += ['  </worldbody>', '</mujoco>', '']
    return "\n".join(out)


_OPCODE = {op: i for i, op in enumerate(OPS)}


def _prog(scene: Scene, p: Pred, names: Sequence[str] = ()) -> list[str]:
    """p in reverse Polish notation, the tokens sim/scene_decl.c evaluates."""
    if isinstance(p, Const):
        return ["T" if p.value else "F"]
    if isinstance(p, Name):
        return ["N", str(list(names).index(p.name))]
    if isinstance(p, Not):
        return _prog(scene, p.arg, names) + ["!"]
    if isinstance(p, (And, Or)):
        out = _prog(scene, p.args[0], names)
        for a in p.args[1:]:
            out += _prog(scene, a, names) + ["&" if isinstance(p, And) else "|"]
        return out
    if isinstance(p, Attr):
        i = next(k for k, o in enumerate(scene.objects) if o.name == p.obj)
        c = scene.classes[scene.objects[i].cls]
        return ["V", str(i), str(c.attr_index(p.cmp.attr)), str(_OPCODE[p.cmp.op]), _f(p.cmp.value)]
    return ["I"] + _sel(scene, p)


def _sel(scene: Scene, p: In | None) -> list[str]:
    """A selector's fields: kind (c class, o object), index, region, attribute (-1), op, value."""
    if p is None:
        return ["n", "-1", "-1", "-1", "0", "0"]
    regions = list(scene.regions)
    if p.kind == "any":
        kind, idx, cls = "c", list(scene.classes).index(p.target), scene.classes[p.target]
    else:
        kind = "o"
        idx = next(k for k, o in enumerate(scene.objects) if o.name == p.target)
        cls = scene.classes[scene.objects[idx].cls]
    if p.cond is None:
        return [kind, str(idx), str(regions.index(p.region)), "-1", "0", "0"]
    return [kind, str(idx), str(regions.index(p.region)), str(cls.attr_index(p.cond.attr)),
            str(_OPCODE[p.cond.op]), _f(p.cond.value)]


def vfs(scene: Scene) -> str:
    """scene.vfs: every record vf-sim needs, one a line (docs/sim.md, "Declarative scenes")."""
    regions, classes = list(scene.regions), list(scene.classes)
    out = [f"vfscene {VFS_VERSION}", f"name {scene.task}", "model scene.xml",
           f"arm {_v(scene.arm.home)} {_f(scene.arm.speed)} {_f(scene.arm.clearance)}"]
    for name, p in scene.poses.items():
        out.append(f"pose {name} {' '.join(_f(x) for x in p)}")
    for cam in scene.cameras.values():
        out.append(f"camera {cam.name}")
    for reg in scene.regions.values():
        out.append(f"region {reg.name} {' '.join(_f(x) for x in reg.box)} {_f(reg.z)}")
    for c in scene.classes.values():
        out.append(f"class {c.name} {' '.join(_f(x) for x in c.half)} {_v(c.colour)} {len(c.attributes)}")
        for a in c.attributes:
            vis = a.visual
            kind = vis.kind if vis else "none"
            extra: list[str] = []
            if vis and vis.kind == "level":
                axis = 2 if vis.shape == "box" else 1
                extra = [str(axis), _f(vis.size[axis]), _f(vis.pos[2])]
            elif vis and vis.kind == "tint":
                extra = [_v(vis.colour)]
            out.append(f"attr {a.name} {_f(a.initial)} {_f(-1.0 if a.p_true is None else a.p_true)} {kind} {' '.join(extra)}".rstrip())
    for k, o in enumerate(scene.objects):
        at = regions.index(o.at) if o.at else -1
        out.append(f"object {o.name} {classes.index(o.cls)} {at} {' '.join(_f(x) for x in park_pos(k))}")
    for pd in scene.props:
        out.append(f"prop {pd.name} {' '.join(_prog(scene, pd.pred))}")
    for cn in scene.counters:
        out.append(f"counter {cn.name} {classes.index(cn.cls)} {len(cn.regions)} "
                   f"{' '.join(str(regions.index(r)) for r in cn.regions)}")
    poses = list(scene.poses)
    for ad in scene.actions:
        attr = -1
        if ad.select is not None and ad.attribute:
            attr = scene.classes[_class_of(scene, ad.select)].attr_index(ad.attribute)
        out.append(f"action {ad.name} {ad.id} {ad.do} {regions.index(ad.region) if ad.region else -1} {attr} "
                   f"{_f(ad.value)} {_f(ad.duration)} {poses.index(ad.pose) if ad.pose else -1} {int(ad.optional)} {int(ad.relative)} "
                   f"{' '.join(_sel(scene, ad.select))}")
    for dist in scene.disturbances:
        if dist.kind == "appear":
            dc = scene.classes[dist.cls]
            ps = " ".join(f"{dc.attr_index(n)} {_f(pv)}" for n, pv in dist.attributes)
            when = " ".join(_prog(scene, dist.when)) if dist.when is not None else "T"
            out.append(f"appear {classes.index(dist.cls)} {regions.index(dist.region)} {_f(dist.rate_per_min)} "
                       f"{dist.total} {_f(dist.idle_s)} {len(dist.attributes)} {ps} when {when}".replace("  ", " "))
        else:
            out.append(f"drift {classes.index(dist.cls)} {scene.classes[dist.cls].attr_index(dist.attr)} {_f(dist.rate_per_s)} "
                       f"{_f(dist.lo)} {_f(dist.hi)}")
    names = [p.name for p in scene.props] + [a.name for a in scene.actions]
    for m in scene.monitors:
        out.append(f"monitor {m.spec} {' '.join(_prog(scene, m.pred, names))}")
    out.append("end")
    return "\n".join(out) + "\n"


def _class_of(scene: Scene, p: In) -> str:
    if p.kind == "any":
        return p.target
    return next(o.cls for o in scene.objects if o.name == p.target)


def sim_args(task: Task) -> list[str]:
    """How vf-sim is told the task's scene: `--scene-file gen/<task>/scene.vfs` for a task with
    its own scene.yaml (compiled here when its text changed), else `--scene` and the built-in
    scene its task.yaml's sim.scene (or its name) names."""
    if has_scene(task):
        return ["--scene-file", str(compile_scene(task))]
    return ["--scene", str((task.extra.get("sim", {}) or {}).get("scene", task.name))]


def gen_dir(task: Task) -> Path:
    return Path(__file__).resolve().parents[1] / "gen" / task.root.resolve().name


def compile_scene(task: Task, out: Path | None = None) -> Path:
    """Write gen/<task>/scene.xml and scene.vfs (only when their text changes); the .vfs path."""
    scene = load_scene(task)
    folder = out or gen_dir(task)
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in (("scene.xml", mjcf(scene)), ("scene.vfs", vfs(scene))):
        p = folder / name
        if not p.is_file() or p.read_text() != text:
            tmp = p.with_suffix(f"{p.suffix}.{os.getpid()}.tmp")   # parallel episodes: one each
            tmp.write_text(text)
            tmp.replace(p)
    return folder / "scene.vfs"


# --------------------------------------------------------------------------------------------
# small vector helpers

def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a: Sequence[float]) -> Vec | None:
    n = math.sqrt(_dot(a, a))
    return None if n < 1e-9 else tuple(x / n for x in a)


def main(argv: Sequence[str] | None = None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog="python -m verifsa.core.scene",
                                description="check a task's scene.yaml and write gen/<task>/scene.xml, scene.vfs")
    p.add_argument("command", choices=["check", "compile", "sim-args"],
                   help="check: read scene.yaml; compile: write gen/<task>/scene.xml and scene.vfs; "
                        "sim-args: print vf-sim's scene flags for the task (--scene-file or --scene)")
    p.add_argument("task", help="task package folder")
    p.add_argument("--out", default="", help="folder to write into (default gen/<task>/)")
    a = p.parse_args(argv)
    try:
        task = load_task(a.task)
        if a.command == "sim-args":
            print(" ".join(sim_args(task)))
        elif a.command == "check":
            s = load_scene(task)
            print(f"{s.path}: ok: {len(s.objects)} objects, {len(s.props)} props, {len(s.actions)} actions, "
                  f"monitored specs: {', '.join(m.spec for m in s.monitors) or 'none'}"
                  + (f"; not monitored: {', '.join(s.unmonitored)}" if s.unmonitored else ""))
        else:
            print(compile_scene(task, Path(a.out) if a.out else None))
    except TaskError as e:
        print(f"scene: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
