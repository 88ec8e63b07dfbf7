"""`verifsa`: the synthesis command line. `verifsa --help`, `verifsa gen --help`, ...

Exit status: 0 success; 1 a spec does not hold (gen, verify); 2 bad input or a tool failed
(the message quotes what was wrong).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.errors import VerifsaError, is_file
from verifsa.core.task import Task, load_task
from . import __version__
from . import grammar as g
from .fsa import Controller

GEN_MARK = ".verifsa-gen"


def _say(msg: str) -> None:
    print(f"verifsa: {msg}", file=sys.stderr, flush=True)


def _backend_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=["replay", "openai"], help="language-model backend (default: task.yaml's glm.backend)")
    p.add_argument("--base-url", default="", help="OpenAI-compatible endpoint, e.g. http://127.0.0.1:8000/v1 (openai backend)")
    p.add_argument("--model", default="", help="model name at the endpoint (openai backend)")
    p.add_argument("--record", type=Path,
                   help="write every exchange to this transcript (openai backend); it is recorded into "
                        "<name>.partial.jsonl beside it and moved into place only when the command succeeds")


@dataclass
class _Progress:
    """How far `verifsa gen` got, for the report.md a failure leaves behind."""

    out: Path | None = None          # gen/<task>.new/: where this run writes (see cmd_gen)
    task: str = ""
    stage: str = "loading the task package"
    syn: Any = None                  # the Synthesis so far
    verifying: bool = False          # verification started and has no verdict yet
    verdict: str = ""                # its section of report.md, once it has one
    install: bool = False            # the result replaces gen/<task>/ (every check passed, or --allow-unverified)
    why: str = ""                    # a check after the table failed (Frama-C, translation validation)


def _backend(args: argparse.Namespace, task: Task) -> Any:
    from .pipeline import make_backend
    return make_backend(task, args.backend, base_url=args.base_url, model=args.model,
                        record=getattr(args, "recording", None))


def _announce(task: Task, syn: Any) -> None:
    c = syn.controller
    _say(f"{task.name}: {len(syn.step_texts)} steps -> {len(c.states)} states, {len(c.edges)} edges")
    for w in syn.warnings:
        _say(f"warning: {w}")


def _synth(args: argparse.Namespace, task: Task, be: Any = None, progress: _Progress | None = None) -> Any:
    from .pipeline import Synthesis, synthesize_full
    be = be if be is not None else _backend(args, task)
    _say(f"{task.name}: asking the language model ({be.name}) for steps and PDDL")
    syn = Synthesis(task, be.name)
    if progress is not None:
        progress.stage, progress.syn = "synthesis (language model, grammar, PDDL, phrase matching)", syn
    synthesize_full(task, be, into=syn)
    assert syn.controller is not None
    _announce(task, syn)
    return syn


def _prepare_out(out: Path) -> None:
    """gen/<task>/ holds only generated output: clear what an earlier run left, so a failed
    verification can never leave an older table behind."""
    if out.exists():
        if not (out / GEN_MARK).exists() and any(out.iterdir()):
            raise VerifsaError(f"{out} exists and was not written by verifsa gen; choose another --out")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / GEN_MARK).write_text("written by verifsa gen; the whole folder is regenerated\n")


def _write_controller(syn: Any, out: Path) -> str:
    from .render import synthesis_markdown, to_dot, write_svg
    c: Controller = syn.controller
    (out / "controller.json").write_text(c.dumps(), encoding="utf-8")
    (out / "controller.dot").write_text(to_dot(c), encoding="utf-8")
    write_svg(out / "controller.dot", out / "controller.svg")
    md: str = synthesis_markdown(syn)
    (out / "report.md").write_text(md, encoding="utf-8")
    return md


def _out_dir(args: argparse.Namespace, task: Task) -> Path:
    return Path(args.out) if args.out else Path("gen") / task.root.resolve().name


def _task_yaml(args: argparse.Namespace) -> Path:
    p = Path(args.task)
    return p if p.name == "task.yaml" else p / "task.yaml"


def _error_text(e: BaseException) -> str:
    if isinstance(e, KeyboardInterrupt):
        return "KeyboardInterrupt: interrupted (Ctrl-C or SIGINT)"
    return f"{type(e).__name__}: {e}"


def _write_failure(p: _Progress, e: BaseException) -> None:
    """report.md (and verification.json when verification ran) saying what failed, in p.out (the
    run's own folder, which cmd_gen then moves to gen/<task>.failed/)."""
    from .render import failure_markdown, synthesis_markdown
    assert p.out is not None
    md = failure_markdown(p.task, p.stage, _error_text(e))
    if p.syn is not None:
        md += synthesis_markdown(p.syn)
    (p.out / "report.md").write_text(md + (("\n" + p.verdict) if p.verdict else ""), encoding="utf-8")
    if p.verifying:
        from .verify.result import FORMAT
        (p.out / "verification.json").write_text(json.dumps(
            {"format": FORMAT, "task": p.task, "ok": False, "error": _error_text(e), "specs": []},
            indent=2) + "\n", encoding="utf-8")


# --- where gen writes (issue 25, item 6) ------------------------------------------------------
#
# A run writes into gen/<task>.new/ and analyses the table there. Only when every check passed
# (or --allow-unverified asked for an UNVERIFIED table) does that folder replace gen/<task>/;
# otherwise (a spec fails, a Frama-C alarm or error, a translation difference, any exception,
# Ctrl-C) it becomes gen/<task>.failed/, its table files renamed *.rejected and its
# verification.json "ok": false, and gen/<task>/ stays as it was.

NEW, FAILED, REJECTED = ".new", ".failed", ".rejected"


def _beside(out: Path, suffix: str) -> Path:
    return out.with_name(out.name + suffix)


def _check_ours(d: Path) -> None:
    if d.exists() and not (d / GEN_MARK).exists() and (not d.is_dir() or any(d.iterdir())):
        raise VerifsaError(f"{d} exists and was not written by verifsa gen; choose another --out")


def _reject(work: Path, why: str) -> None:
    """Make work a failed run's folder: no file named vf_table.* (the rules of runtime/rules.mk and
    deploy/leveltable.py read those), verification.json "ok": false saying why."""
    for table in work.glob("vf_table.*"):
        if table.suffix != REJECTED:
            table.replace(table.with_name(table.name + REJECTED))
    vj = work / "verification.json"
    if vj.is_file():
        try:
            data = json.loads(vj.read_text(encoding="utf-8"))
        except ValueError:
            data = None
        if not isinstance(data, dict) or data.get("ok") is not False or "error" not in data:
            data = data if isinstance(data, dict) else {}
            data["ok"], data["error"] = False, data.get("error") or why
            vj.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _head_failure(out: Path, task: str, stage: str, why: str) -> None:
    """Put the failure head on out/report.md for a check after the table (the report so far
    follows it, the check's own section at its end)."""
    from .render import failure_markdown
    rep = out / "report.md"
    head = failure_markdown(task, stage, why).replace(
        "No C table was written:", f"The C table written was refused (kept as vf_table.c{REJECTED} and "
                                   f"vf_table.h{REJECTED}):", 1)
    rep.write_text(head + rep.read_text(encoding="utf-8"), encoding="utf-8")


def _finish(work: Path, out: Path, install: bool) -> Path:
    """Move work to out (install) or to out.failed; returns where it went."""
    dest = out if install else _beside(out, FAILED)
    old = _beside(out, ".old")
    if install and out.is_dir():   # an unchanged file keeps its time: make does not rebuild for it
        import os
        for f in work.iterdir():
            prev = out / f.name
            if f.is_file() and prev.is_file() and prev.read_bytes() == f.read_bytes():
                st = prev.stat()
                os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    for d in (old, *([] if install else [dest])):
        if d.exists():
            shutil.rmtree(d)
    if install and out.exists():
        out.replace(old)
    work.replace(dest)
    if install:
        for d in (old, _beside(out, FAILED)):
            if d.exists():
                shutil.rmtree(d)
    return dest


def _calibration(task: Task) -> Path | None:
    p = task.perception.calibration
    return p if p is not None and is_file(p) else None


def _repair_rounds(args: argparse.Namespace, task: Task, be: Any) -> int:
    """--repair K; else a replay repairs as many rounds as its transcript records, a live
    backend as many as task.yaml's glm.repair allows."""
    if args.repair is not None:
        return int(args.repair)
    return int(be.rounds) if be.name == "replay" else task.glm.repair


def cmd_gen(args: argparse.Namespace) -> int:
    """gen into gen/<task>.new/, moved into place only when everything passed (see _finish); on a
    failure the run's folder is gen/<task>.failed/ with report.md saying why."""
    progress = _Progress(task=Path(args.task).name)
    if not is_file(_task_yaml(args)):
        return _gen(args, progress)     # load_task says what is missing; nothing to report into
    root = _task_yaml(args).parent.resolve()
    out = Path(args.out) if args.out else Path("gen") / root.name
    progress.task = root.name
    for d in (out, _beside(out, NEW), _beside(out, FAILED)):
        _check_ours(d)
    _prepare_out(_beside(out, NEW))
    progress.out = work = _beside(out, NEW)
    try:
        rc = _gen(args, progress, out)
    except BaseException as e:
        _write_failure(progress, e)
        _reject(work, _error_text(e))
        dest = _finish(work, out, install=False)
        _say(f"{progress.task}: failed in {progress.stage}; see {dest / 'report.md'} ({out} left as it was)")
        raise
    if progress.install:
        _finish(work, out, install=True)
    else:
        _reject(work, progress.why or "a spec does not hold")
        dest = _finish(work, out, install=False)
        _say(f"{progress.task}: report in {dest / 'report.md'}; {out} left as it was")
    return rc


def _gen(args: argparse.Namespace, progress: _Progress, final: Path | None = None) -> int:
    """The stages of gen, writing into progress.out; sets progress.install when the result may
    replace final (gen/<task>/)."""
    task = load_task(args.task)
    progress.task = task.name
    assert progress.out is not None
    out = progress.out
    final = final or out
    be = _backend(args, task)
    syn = _synth(args, task, be, progress)
    progress.stage = "writing the controller and its diagram"
    md = _write_controller(syn, out)
    from .verify import Verification, verify_task
    from .verify.implicit import precondition_specs
    cal_path = _calibration(task)

    def verify(s: Any) -> Verification:
        pres = precondition_specs(task, s.infos)
        _say(f"{task.name}: verifying {len(task.specs)} specs and {len([p for p in pres if not p.skipped])} "
             "pre:<action> specs with Spin (under A1 and without)")
        progress.stage, progress.verifying = "verification (model.yaml, LTL specs, Spin)", True
        return verify_task(task, s.controller, preconditions=pres, assurance=_assurance(args))

    def revised(s: Any) -> None:
        _announce(task, s)
        progress.syn, progress.stage = s, "writing the controller and its diagram"
        _write_controller(s, out)

    v = verify(syn)
    k = _repair_rounds(args, task, be)
    if not v.ok and k > 0:
        from . import repair
        from .render import synthesis_markdown
        progress.stage = "counterexample-guided repair"
        rounds = repair.run(syn, v, be, k, verify, _say, on_synthesis=revised)
        syn, v = rounds[-1].syn, rounds[-1].verification
        md = synthesis_markdown(syn) + "\n" + repair.markdown(rounds, k)
    from .report import bound
    from .verify import critical  # which evaluations the proof needs A1 for (issue 23, item 1)
    crit = None
    if v.ok:
        progress.stage = "the critical evaluations (Spin under the weakened A1)"
        crit = critical.find(task, syn.controller, v)   # its summary is a line of report.text()
    progress.stage = "the guarantee (calibration, Theorem 2, stormpy)"
    report = bound(task, syn.controller, v, cal_path, crit)
    from . import codegen  # the table's inputs, as the table records them (issue 25, item 5)
    inputs = {"inputs": {f: h or None for f, h in codegen.task_inputs(task, codegen.task_calibration(task))},
              "generator_sha256": codegen.generator_sha256()}
    (out / "verification.json").write_text(json.dumps({**report.to_json(), **inputs}, indent=2) + "\n",
                                           encoding="utf-8")
    failed = [f"spec {s.name!r} does not hold {'under A1' if s.assume_a1 else 'without A1'}"
              for s in v.counted if not s.holds] + v.wait_failures()
    from .render import failure_markdown
    head = "" if v.ok else failure_markdown(task.name, "verification: " + "; ".join(failed),
                                            "see the verdicts and the counterexample of each failed spec below",
                                            unverified=args.allow_unverified)
    (out / "report.md").write_text(head + md + "\n" + report.markdown(), encoding="utf-8")
    from .verify import restart  # may a restarted executor start at q0? (issue 25, item 3)
    from .verify.model import load_model
    restart.record(out, load_model(task.model, task.prop_names, list(syn.controller.actions)),
                   list(syn.controller.actions))
    progress.stage, progress.verifying, progress.verdict = "writing the C table", False, report.markdown()
    print(report.text())
    if v.findings:
        _say(f"{task.name}: warning: {', '.join(s.name for s in v.findings)} fail under A1: the controller may act "
             "where the model's own precondition does not hold (a finding; task.yaml `preconditions: enforce` "
             "makes it count, `grammar: {guard_preconditions: true}` builds edges that respect it)")
    from .codegen import write_table
    if v.ok:
        write_table(task, syn.controller, out, verified=True,
                    critical=None if crit is None else crit.sets(len(syn.controller.states)))
        _say(f"{task.name}: every spec holds; wrote the table into {out}, checking it there")
        from .verify import translation  # the C table steps as the verified IR does (issue 25, item 16)
        progress.stage = "the translation validation (C table vs the verified IR)"
        tv = translation.validate(syn.controller, out)
        translation.record(out, tv)
        _say(f"{task.name}: {tv.summary()}")
        if not tv.ok:
            progress.why = tv.summary()
            _head_failure(out, task.name, progress.stage, progress.why)
            return 1
        from .verify import framac  # the core with this table free of runtime errors (issue 16)
        progress.stage = "the runtime-error analysis (Frama-C EVA)"
        eva = framac.record(out, label=task.name)
        if eva is not None and not eva.ok:
            progress.why = f"Frama-C EVA: {eva.verdict}" + (f": {eva.error}" if eva.error else "")
            _head_failure(out, task.name, progress.stage, progress.why)
            _say(f"{task.name}: {progress.why}: the table is not installed")
            return 1
        progress.install = True
        _say(f"{task.name}: wrote {final / 'vf_table.c'}, {final / 'vf_table.h'}; report in {final / 'report.md'}, "
             f"diagram in {final / 'controller.svg'}")
        return 0
    if args.allow_unverified:
        write_table(task, syn.controller, out, verified=False)
        progress.install = True
        _say(f"{task.name}: SPECS FAIL; wrote an UNVERIFIED table as asked ({final / 'vf_table.c'}); "
             "the executor refuses it unless started with --allow-unverified")
        return 1
    if k > 0:
        _say(f"{task.name}: a spec still does not hold after {k} repair round{'s' if k != 1 else ''}")
    _say(f"{task.name}: a spec does not hold; no C table written (see the counterexample above)")
    return 1


def cmd_controller(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    out = _out_dir(args, task)
    _prepare_out(out)
    syn = _synth(args, task)
    _write_controller(syn, out)
    _say(f"{task.name}: wrote {out / 'controller.json'}, controller.svg and report.md (not verified)")
    return 0


def cmd_query(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    syn = _synth(args, task)
    for ex in syn.exchanges:
        print(f">>> {ex.prompt}\n{ex.completion}\n")
    return 0


def cmd_parse(args: argparse.Namespace) -> int:
    task = load_task(args.task) if args.task else None
    from .matcher import is_action_phrase, is_condition_phrase
    is_action = (lambda s: is_action_phrase(task, s)) if task else None
    is_condition = (lambda s: is_condition_phrase(task, s)) if task else None
    for s in g.parse_step(args.text, is_action, is_condition):
        print(f"{s.clause.rule:6s} {g.clause_str(s.clause)}    <- {s.text!r}")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    syn = _synth(args, task)     # also for a loaded controller: the pre:<action> specs need the PDDL answers
    c = Controller.load(args.controller) if args.controller else syn.controller
    from .report import bound
    from .verify import verify_task
    from .verify.implicit import precondition_specs
    v = verify_task(task, c, preconditions=precondition_specs(task, syn.infos), assurance=_assurance(args))
    from .verify import critical
    report = bound(task, c, v, _calibration(task), critical.find(task, c, v) if v.ok else None)
    print(report.text())
    if args.json:
        Path(args.json).write_text(json.dumps(report.to_json(), indent=2) + "\n", encoding="utf-8")
    return 0 if report.ok else 1


def cmd_transcript_show(args: argparse.Namespace) -> int:
    from .glm.transcript import Transcript, conversation
    sys.stdout.write(conversation(Transcript.load(Path(args.file))))
    return 0


def _rounds(text: str) -> int:
    try:
        k = int(text)
    except ValueError:
        k = -1
    if k < 0:
        raise argparse.ArgumentTypeError(f"K must be a non-negative integer, got {text[:200]!r}")
    return k


def _latency_arg(s: argparse.ArgumentParser) -> None:
    """--latency K: the assurance mode of the proof (docs/verification.md, "Observation latency
    and arm faults")."""
    from .verify.product import MAX_LATENCY

    def steps(text: str) -> int:
        try:
            k = int(text)
        except ValueError:
            k = -1
        if not 0 <= k <= MAX_LATENCY:
            raise argparse.ArgumentTypeError(f"K must be an integer 0..{MAX_LATENCY}, got {text[:200]!r}")
        return k
    s.add_argument("--latency", type=steps, metavar="K", default=None,
                   help="prove in the assurance mode: under A1 an observation may be of the model state up to K "
                        "steps back, and an arm FAILED or timeout is a FAULT (a halt, judged by the liveness rule); "
                        "default: the default proof (latency 0, no arm faults)")
    s.add_argument("--no-fresh-look", action="store_true",
                   help="with --latency: do not rely on the executor's fresh look after an action (the lag may reach "
                        "back before the action's DONE)")


def _assurance(args: argparse.Namespace) -> Any:
    """The verify.product.Assurance that --latency / --no-fresh-look ask for."""
    from .verify.product import DEFAULT, Assurance
    if args.latency is None:
        if args.no_fresh_look:
            raise VerifsaError("--no-fresh-look needs --latency K")
        return DEFAULT
    return Assurance(args.latency, faults=True, fresh_look=not args.no_fresh_look)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="verifsa", description=__doc__.splitlines()[0] if __doc__ else None,
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="Exit status: 0 ok, 1 a spec does not hold, 2 bad input or tool failure.")
    p.add_argument("--version", action="version", version=f"verifsa {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    s = sub.add_parser("gen", help="synthesize, verify and generate the C table into gen/<task>/",
                       description="Ask the language model, build the controller, prove every spec under "
                                   "Assumption 1 with Spin, and write gen/<task>/ (controller.json/.dot/.svg, "
                                   "verification.json, report.md, and the C table only if every spec holds).")
    s.add_argument("task", help="task package directory (any folder with a task.yaml)")
    s.add_argument("--out", help="output folder (default gen/<task folder name>)")
    s.add_argument("--allow-unverified", action="store_true",
                   help="write the C table even if a spec fails, marked UNVERIFIED (exit status stays 1)")
    s.add_argument("--repair", type=_rounds, metavar="K",
                   help="when a spec fails, send its counterexample back to the model and rebuild, at most K "
                        "rounds (default: task.yaml's glm.repair, 0; replay: the rounds its transcript records)")
    _latency_arg(s)
    _backend_args(s)
    s.set_defaults(fn=cmd_gen)

    s = sub.add_parser("controller", help="synthesize only: controller.json, diagram and report (no proof)")
    s.add_argument("task", help="task package directory")
    s.add_argument("--out", help="output folder (default gen/<task folder name>)")
    _backend_args(s)
    s.set_defaults(fn=cmd_controller)

    s = sub.add_parser("query", help="run only the language-model stage and print prompts and answers")
    s.add_argument("task", help="task package directory")
    _backend_args(s)
    s.set_defaults(fn=cmd_query)

    s = sub.add_parser("parse", help="parse one step's text with the keyword grammar and print the clauses")
    s.add_argument("text", help='a step, e.g. "If the block is red, place it. If it is yellow, leave it."')
    s.add_argument("--task", help="also split `wait E VP` before the task's action phrases, and read E as a condition "
                        "over the task's props where it is one")
    s.set_defaults(fn=cmd_parse)

    s = sub.add_parser("verify", help="check a controller against the task's model and specs")
    s.add_argument("task", help="task package directory")
    s.add_argument("--controller", help="controller.json to check (default: synthesize it; the task's PDDL answers are "
                        "read either way, for the pre:<action> specs)")
    s.add_argument("--json", help="also write verification.json here")
    _latency_arg(s)
    _backend_args(s)
    s.set_defaults(fn=cmd_verify)

    s = sub.add_parser("transcript", help="read language-model transcripts")
    tsub = s.add_subparsers(dest="transcript_cmd", required=True, metavar="COMMAND")
    t = tsub.add_parser("show", help="print a transcript as a readable conversation, rounds and re-asks marked",
                        description="Print every exchange of a transcript.jsonl: the prompt and the answer, with "
                                    "the model, backend, endpoint, temperature and time where recorded; repair "
                                    "rounds and re-asks of unusable answers are marked.")
    t.add_argument("file", help="a transcript, e.g. tasks/red_blocks/transcript.jsonl")
    t.set_defaults(fn=cmd_transcript_show)

    for name, text in (("view", "serve the browser view of a recorded run: view LOG [--task T] [--port N] [--key FILE]"),
                       ("export", "write a recorded run as MCAP for Foxglove: export LOG --mcap OUT.mcap")):
        s = sub.add_parser(name, help=text, add_help=False, prefix_chars="\0")  # deploy/ parses the rest
        s.add_argument("rest", nargs=argparse.REMAINDER)
        s.set_defaults(fn=_deploy_cmd)
    return p


def _deploy_cmd(args: argparse.Namespace) -> int:
    """verifsa view / export: deploy.view's and deploy.export_mcap's own command lines."""
    if args.cmd == "view":
        from verifsa.deploy.view.server import main as view_main
        return view_main(["replay", *args.rest])
    from verifsa.deploy.export_mcap import main as export_main
    return export_main(args.rest)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    rec = None
    if getattr(args, "record", None) is not None:
        from .glm.transcript import Recording
        rec = args.recording = Recording(args.record)
    rc = 2
    try:
        rc = args.fn(args)
    except VerifsaError as e:
        print(f"verifsa: error: {e}", file=sys.stderr)
    except KeyboardInterrupt:
        print("verifsa: interrupted", file=sys.stderr)
        rc = 130
    finally:
        if rec is not None:  # the transcript replaces the old one only when the whole command succeeded
            _say(rec.commit() if rc == 0 else rec.abandon())
    return rc


if __name__ == "__main__":
    sys.exit(main())
