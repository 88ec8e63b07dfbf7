"""Promela for the product M ⊗ C̄ (docs/design.md section 6), for the Spin adapter (spin.py).

Each product step is one `atomic` block of a fixed number of transitions, the same on every
branch: M's move on the previous action, the free picks, one observation slot per observed prop
(it chooses in the states whose guards read the prop and does nothing elsewhere; one `if` per
prop keeps pan's code linear in the props instead of one option per state and observation), the
controller's choice, and a record. Each phase is one `if` whose options are `d_step`s: the non-determinism is
in the choice of option (Spin explores all of them), and a `d_step` body is deterministic (an
`if` inside a `d_step` would silently lose its non-determinism, so there is none). Two
consequences: Spin's never claim, which does not interleave inside a non-blocking atomic block,
sees one state per step (the letter L(p) ∪ free picks ∪ {a}); and in -DBFS runs, where pan
stores the states inside atomic blocks and counts depth in transitions, depth is proportional to
steps, so its first counterexample is a shortest one in steps. Scratch variables (observation,
edge) are printed for the trail and reset to 0 in the record, so they never split states.

Variables are `byte` or `short`, never `unsigned` bit-fields or `hidden` (Spin truncates
`hidden unsigned x : 12` to 8 bits), and there is no `mtype` (Spin numbers mtypes in reverse).

Under the weakened A1 (Product.critical, synth/verify/critical.py) a prop's slot has two groups
of options: the states where the pair is critical (the A1 options: the truth or U) and the others
(any of T, F, U); without a critical set the text is the same as before it existed.

Check kinds: "safety" asserts ψ in every record (G ψ); "dead" asserts at a dead end; "wait"
asserts at a dead end whose action is noop (the controller waits where M cannot stay); "ltl" adds
an `ltl` block `(!started U (started && formula))`: the claim reads the initial all-zero state
before the first step, a letter of no step, and this skips it. At a dead end (M has no successor for the action) the path ends: in assertion
runs the process terminates normally (a valid end state, so pan does not report a bogus
"invalid end state"); in ltl runs Spin extends the ended run by stuttering its last state, where `dead` and `unc`
are 1, so the fairness "perception is certain infinitely often" excludes it (docs/verification.md).
"halt" is the ltl run for exactly those finite runs: at a dead end it also sets `halt` and the
action to noop, so the stuttered state is the *halted* letter (the dead end's model state, no
action), and its block is `(!started U (started && (<> HALTED -> formula)))`: a run that halts
at a dead end and, halted for ever, breaks the formula, is a counterexample.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Literal

from .. import logic
from ..logic import Var
from . import ltl
from .model import Cube, Dnf
from .product import Product

Kind = Literal["safety", "dead", "wait", "ltl", "halt"]
ASSERTION_KINDS: tuple[Kind, ...] = ("safety", "dead", "wait")   # pan -DSAFETY -DBFS
HALTED = "__halted"      # the LTL atom of a halt run: the run has stopped at a dead end


@dataclass(frozen=True)
class Layout:
    """The order of the integers each `@@S ... @@E` record of a trail carries."""

    fields: tuple[str, ...]
    obs_props: tuple[str, ...]      # task props with an ob<i> field


def atom_names(p: Product) -> dict[str, str]:
    """LTL atom -> Promela macro name."""
    out = {x: f"L_{i}" for i, x in enumerate(p.controller.props)}
    out.update({a: f"A_{j}" for j, a in enumerate(p.controller.actions)})
    out["__certain"] = "CERTAIN"      # the step was not UNC and the path has not ended
    out[HALTED] = "HALTED"            # (halt runs) the run has stopped at a dead end
    return out


def _dnf(d: Dnf, var: str = "v") -> str:
    """d as a Promela condition over the variables var<i> (v<i>: the model state; h<j>v<i>: the
    state j steps back, in latency mode)."""
    if not d:
        return "0"
    if any(not c for c in d):
        return "1"
    return "(" + " || ".join("(" + " && ".join(f"{var}{i} == {v}" for i, v in c) + ")" for c in d) + ")"


def _after(d: Dnf, assigned: dict[int, int]) -> Dnf:
    """d over the next state, as a condition on the current one, when `assigned` vars get the
    given values and the others keep theirs."""
    out: list[Cube] = []
    for c in d:
        keep: list[tuple[int, int]] = []
        ok = True
        for i, v in c:
            if i in assigned:
                ok = ok and assigned[i] == v
            else:
                keep.append((i, v))
        if ok:
            out.append(tuple(keep))
    return tuple(out)


def _guard(f: logic.Formula, index: dict[str, int]) -> str:
    if isinstance(f, logic.Const):
        return "1" if f.value else "0"
    if isinstance(f, logic.Var):
        return f"(ob{index[f.name]} == 1)"
    if isinstance(f, logic.Not):
        return f"(!{_guard(f.arg, index)})"
    op = " && " if isinstance(f, logic.And) else " || "
    return "(" + op.join(_guard(a, index) for a in f.args) + ")"


def _and(*parts: str) -> str:
    keep = [x for x in parts if x != "1"]
    if "0" in keep:
        return "0"
    return "(" + " && ".join(keep) + ")" if keep else "1"


@dataclass
class _Text:
    """The product being written and the facts every part of its text uses."""
    p: Product
    kind: Kind
    pidx: dict[str, int]                    # prop -> its index in the controller's props
    obs_props: tuple[str, ...]              # the props some state reads (each has an ob slot)
    vtype: list[str]                        # Promela type of each model variable
    lines: list[str]

    def w(self, line: str) -> None:
        self.lines.append(line)


def generate(p: Product, kind: Kind, *, invariant: ltl.Ltl | None = None,
             formula: ltl.Ltl | None = None) -> tuple[str, Layout]:
    """The Promela text and the layout of its trail records."""
    sysm, c = p.system, p.controller
    t = _Text(p, kind, {x: i for i, x in enumerate(c.props)},
              tuple(x for x in c.props if any(x in c.relevant(q) for q in range(len(c.states)))),
              ["byte" if n <= 256 else "short" for n in sysm.var_sizes], [])
    _declarations(t)
    _defines(t)
    _init(t)
    _move(t)
    fields = [f"v{i}" for i in range(len(sysm.var_sizes))] + [f"fr{t.pidx[x]}" for x in p.tracked] \
        + ["qf", "q", "kd", "e", "a"] + [f"ob{t.pidx[x]}" for x in t.obs_props]
    _step(t, fields, invariant)
    _product(t)
    if kind in ("ltl", "halt"):
        assert formula is not None
        if kind == "halt":
            formula = ltl.Bin("->", ltl.Un("F", Var(HALTED)), formula)
        # The never claim also reads the global state before the first step (every variable
        # 0, a letter of no step). `started` is 0 exactly there, so (!started U (started && φ))
        # says φ from position 1, the first step's letter (this Spin has no X operator).
        t.w(f"ltl spec {{ ((!started) U (started && {ltl.to_spin(formula, atom_names(p))})) }}")
    return "\n".join(t.lines) + "\n", Layout(tuple(fields), t.obs_props)


def _declarations(t: _Text) -> None:
    """The header comment and every global: model variables, controller state, scratch, history."""
    p, kind, pidx, vtype, w = t.p, t.kind, t.pidx, t.vtype, t.w
    sysm, c = p.system, p.controller
    qtype = "byte" if len(c.states) <= 255 else "short"
    w("/* Generated by synth.verify.promela (verifsa). Do not edit. */")
    w(f"/* product of model {sysm.name!r} ({sysm.kind}) and controller {c.task!r}, mode {p.mode}, check {kind} */")
    if p.critical is not None:
        w(f"/* weakened A1: it holds only at the {len(p.critical)} critical (state, prop) pairs: "
          + (", ".join(f"{c.states[q].name} {x}" for q, x in sorted(p.critical)) or "none") + " */")
    for i, (n, ty) in enumerate(zip(sysm.var_names, vtype)):
        w(f"{ty} v{i};   /* model variable {n} (0..{sysm.var_sizes[i] - 1}) */")
    w(f"{qtype} q;   /* controller state */")
    w(f"{qtype} qf;  /* controller state before the step (scratch) */")
    w("byte a;   /* action of the step (index into the controller's actions, noop = 0) */")
    w("byte kd;  /* 0 edge taken, 1 UNC, 2 blocked (scratch) */")
    w("byte e;   /* edge index within qf's edges (scratch) */")
    for x in p.tracked:
        w(f"byte fr{pidx[x]};   /* free prop {x} */")
    obs_decl = [f"ob{pidx[x]}" for x in t.obs_props]
    if obs_decl:
        w(f"byte {', '.join(obs_decl)};   /* observations 0 F, 1 T, 2 U (scratch) */")
    K = p.latency
    for j in range(1, K + 1):
        for i, (n, ty) in enumerate(zip(sysm.var_names, vtype)):
            w(f"{ty} h{j}v{i};   /* model variable {n}, {j} step(s) back */")
        for x in p.tracked:
            w(f"byte h{j}fr{pidx[x]};   /* free prop {x}, {j} step(s) back */")
    if K:
        w(f"byte age;   /* steps of history held (0..{K}): an observation may be of a state up to age steps back */")
    w("bit unc;   /* the step was UNC */")
    w("bit started;  /* the first step has been taken */")
    w("bit dead;  /* the path has ended (dead end) */")
    if kind == "halt":
        w("bit halt;  /* the run has stopped at a dead end (not a pruned initial state) */")


def _defines(t: _Text) -> None:
    """The labels of the props (L_i), the actions (A_j) and the step's letters (CERTAIN, HALTED)."""
    p, kind, pidx, w = t.p, t.kind, t.pidx, t.w
    sysm, c = p.system, p.controller
    for x in c.props:
        if x in sysm.props:
            w(f"#define L_{pidx[x]} {_dnf(sysm.label_dnf(x))}   /* {x} */")
        elif x in p.tracked:
            w(f"#define L_{pidx[x]} (fr{pidx[x]} == 1)   /* {x} (free) */")
    for j, a in enumerate(c.actions):
        w(f"#define A_{j} (a == {j})   /* {a} */")
    w("#define CERTAIN ((!unc) && (!dead))")
    if kind == "halt":
        w("#define HALTED (halt == 1)")


def _init(t: _Text) -> None:
    """init_state(): one choice per variable, then the initial condition and the invariant."""
    sysm, c, w = t.p.system, t.p.controller, t.w
    w("inline init_state() {")
    for i, size in enumerate(sysm.var_sizes):
        w(f"  if {' '.join(f':: v{i} = {v}' for v in range(size))} fi;")
    cond = _and(_dnf(sysm.initial), _dnf(sysm.invariant))
    w(f"  if :: {cond} -> q = {c.initial} :: else -> goto pruned fi")
    w("}")


def _move(t: _Text) -> None:
    """move(): M's successor on action a, one option per successor."""
    sysm, c, w = t.p.system, t.p.controller, t.w
    w("inline move() {")
    w("  if")
    for cmd in sysm.commands:
        idx = [v for v, _ in cmd.choices]
        for vals in itertools.product(*(vs for _, vs in cmd.choices)):
            assigned = dict(zip(idx, vals))
            g = _and(f"a == {c.actions.index(cmd.action)}",
                     *[f"v{i} == {v}" for i, v in cmd.guard],
                     _dnf(_after(cmd.post, assigned)), _dnf(_after(sysm.invariant, assigned)))
            if g == "0":
                continue
            body = "; ".join(f"v{i} = {v}" for i, v in assigned.items())
            what = cmd.where
            if sysm.kind == "explicit":
                src, dst = sysm.state_names[cmd.guard[0][1]], sysm.state_names[assigned[0]]
                what = f"{src} -{cmd.action}-> {dst}, {cmd.where}"
            w(f"  :: d_step {{ {g}{'; ' + body if body else ''} }}   /* {what} */")
    w("  :: else -> goto dead_end")
    w("  fi")
    w("}")


def _step(t: _Text, fields: list[str], invariant: ltl.Ltl | None) -> None:
    """step(): the free props' picks, each observation, the controller's choice, the record."""
    p, kind, pidx, w = t.p, t.kind, t.pidx, t.w
    c = p.controller
    obs_decl = [f"ob{pidx[x]}" for x in t.obs_props]
    w("inline step() {")
    if p.tracked:
        w("  if")
        for vals in itertools.product((0, 1), repeat=len(p.tracked)):
            w("  :: d_step { " + "; ".join(f"fr{pidx[x]} = {v}" for x, v in zip(p.tracked, vals)) + " }")
        w("  fi;")
    for x in t.obs_props:
        _observation(t, x)
    w("  if")
    for q in range(len(c.states)):
        rel = c.relevant(q)
        sure = _and(*[f"ob{pidx[x]} != 2" for x in rel])
        if rel:
            anyu = "(" + " || ".join(f"ob{pidx[x]} == 2" for x in rel) + ")"
            w(f"  :: d_step {{ q == {q} && {anyu}; qf = q; kd = 1; a = 0 }}   /* {c.states[q].name}: UNC */")
        guards = []
        for k, ed in enumerate(c.out(q)):
            gx = _guard(ed.formula(c.props), pidx)
            guards.append(gx)
            w(f"  :: d_step {{ q == {q} && {_and(sure, gx)}; qf = q; e = {k}; q = {ed.dst}; a = {c.actions.index(ed.action)} }}"
              f"   /* {c.states[q].name} -[{ed.guard} / {ed.action}]-> {c.states[ed.dst].name} */")
        none = "(!(" + " || ".join(guards) + "))" if guards else "1"
        w(f"  :: d_step {{ q == {q} && {_and(sure, none)}; qf = q; kd = 2; a = 0 }}   /* {c.states[q].name}: blocked */")
    w("  fi;")
    rec = ["unc = (kd == 1)", 'printf("@@S\\n")']
    for k in range(0, len(fields), 8):
        chunk = fields[k:k + 8]
        rec.append(f'printf("@@V{" %d" * len(chunk)}\\n", {", ".join(chunk)})')
    rec.append('printf("@@E\\n")')
    if kind == "safety":
        assert invariant is not None
        rec.append(f"assert({ltl.to_expr(invariant, atom_names(p))})")
    rec += [f"{f} = 0" for f in ["qf", "kd", "e"] + obs_decl]
    w("  d_step { " + "; ".join(rec) + " }")
    w("}")


def _states_cond(qs: list[int]) -> str:
    return "(" + " || ".join(f"q == {q}" for q in qs) + ")"


def _observation(t: _Text, x: str) -> None:
    """One slot per observed prop: it chooses the prop's observation in the states whose guards
    read it and does nothing elsewhere, so every step has the same transitions."""
    p, pidx, w = t.p, t.pidx, t.w
    sysm, c, K = p.system, p.controller, p.latency
    i = pidx[x]
    reads = [q for q in range(len(c.states)) if x in c.relevant(q)]
    where = _states_cond(reads)
    back: list[tuple[str, str]] = []     # (extra guard, value): the truth j steps back
    truthful = x in sysm.props or x in p.tracked   # A1 can tie the observation to a truth
    held = [q for q in reads if truthful and p.assumes(q, x)]    # the states where A1 holds for x
    free = [q for q in reads if q not in held]                  # any of T, F, U there
    if held and x in sysm.props:
        seen = [f"(L_{i} -> 1 : 0)", "2"]
        back = [(f" && age >= {j}", f"({_dnf(sysm.label_dnf(x), f'h{j}v')} -> 1 : 0)") for j in range(1, K + 1)]
    elif held:
        seen = [f"fr{i}", "2"]
        back = [(f" && age >= {j}", f"h{j}fr{i}") for j in range(1, K + 1)]
    else:
        seen = ["0", "1", "2"]
    # the default proof holds every reading state to A1 (or none): one condition, `where`
    sure = where if not held or not free else _states_cond(held)
    w(f"  if   /* observation of {x} */")
    for v in seen:
        w(f"  :: d_step {{ {sure}; ob{i} = {v} }}")
    for extra, v in back:
        w(f"  :: d_step {{ {sure}{extra}; ob{i} = {v} }}")
    if held and free:   # the weakened A1: not held at these states
        for v in ("0", "1", "2"):
            w(f"  :: d_step {{ {_states_cond(free)}; ob{i} = {v} }}   /* not critical here: any value */")
    w(f"  :: d_step {{ !{where}; skip }}")
    w("  fi;")


def _product(t: _Text) -> None:
    """The product process: the first step chooses the initial state, the others move M; its
    endings (dead end, fault, pruned initial state)."""
    p, kind, pidx, w = t.p, t.kind, t.pidx, t.w
    sysm = p.system
    K = p.latency
    # one inline site of step() (pan's code grows with each): the first step chooses the
    # initial state, the others move M; every path has exactly one first step, so BFS depth
    # stays the same function of the step count on every path
    later = "move()"
    if K:
        # the history shifts before M moves: h1 is the state of the step just taken
        sh = [f"h{j}v{i} = h{j - 1}v{i}" for j in range(K, 1, -1) for i in range(len(sysm.var_sizes))]
        sh += [f"h{j}fr{pidx[x]} = h{j - 1}fr{pidx[x]}" for j in range(K, 1, -1) for x in p.tracked]
        sh += [f"h1v{i} = v{i}" for i in range(len(sysm.var_sizes))] + [f"h1fr{pidx[x]} = fr{pidx[x]}" for x in p.tracked]
        grow = f"(age < {K} -> age + 1 : age)"
        # the fresh look: after a non-noop action only props captured after its DONE count
        sh.append(f"age = (a != 0 -> 0 : {grow})" if p.fresh_look else f"age = {grow}")
        later = "d_step { " + "; ".join(sh) + " }; " + later
    if kind == "halt" and p.faults:
        # a non-noop action may end in FAULT (FAILED, or no DONE within its timeout): the
        # executor halts, the world where the action left it: not moved, or moved
        fault = "if :: a != 0 -> goto fault :: skip fi"
        later = f"{fault}; {later}; {fault}"
    w("active proctype product() {")
    w("  do")
    w(f"  :: atomic {{ if :: started -> {later} :: else -> started = 1; init_state() fi; step() }}")
    w("  od;")
    w("dead_end:")
    w('  printf("@@D\\n");')
    if kind == "dead":
        w("  assert(0);")
    if kind == "wait":
        w("  assert(a != 0);   /* the step waited (noop) and M has no noop transition here */")
    # the process ends; in ltl runs Spin extends the finite run by stuttering its last state,
    # in which dead and unc are 1, so the fairness antecedent excludes it; a halt run makes
    # that state the halted letter: the same model state, no action
    w("  atomic { dead = 1; unc = 1; a = 0; halt = 1 };" if kind == "halt" else "  atomic { dead = 1; unc = 1 };")
    w("  goto done;")
    if kind == "halt" and p.faults:
        w("fault:")
        vs = [f"v{i}" for i in range(len(sysm.var_sizes))]
        w(f'  printf("@@F{" %d" * len(vs)}\\n", {", ".join(vs)});')
        w("  atomic { dead = 1; unc = 1; a = 0; halt = 1 };")
        w("  goto done;")
    w("pruned:")
    w("  atomic { dead = 1; unc = 1 };")
    w("done:")
    w("  skip")
    w("}")
