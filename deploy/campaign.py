"""`make campaign`: Theorem 2 against closed-loop runs, episode after episode (docs/campaign.md).

For each level in --levels and each i < --episodes, one episode (deploy/campaign_episode.py): a
full hardware-in-the-loop run at that level, seed = --seed + i (the same scenes at every
level: the levels differ only in what the camera sees), with the task's verified controller
and the level's calibration. --jobs episodes run at a time in a local pool (default: the
cores), or one Ray task each (--ray auto|local|ADDRESS; deploy/campaign_ray.py). The
results, the per-level table and the plots go to campaigns/<id>/ (deploy/campaign_report.py).

Ctrl-C or SIGTERM stops the campaign: running episodes are stopped (each launcher removes its
namespace; one that cannot is cleaned up after), episodes not yet run are recorded as such,
and the partial results are written like complete ones (results.json beside, then moved).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path
from types import FrameType
from typing import Any, Callable, Sequence

from verifsa.core.errors import VerifsaError
from verifsa.core.task import load_task

from .campaign_episode import PRUNED, EpisodeSpec, draw_timeline, run_episode

ROOT = Path(__file__).resolve().parents[1]
FORMAT = "verifsa.campaign/2"  # /2: n, a1, accuracy per prop evaluation (/1: per decision)


def _say(msg: str) -> None:
    print(f"campaign: {msg}", file=sys.stderr, flush=True)


def parse_levels(text: str) -> list[int]:
    try:
        levels = [int(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise VerifsaError(f"--levels: expected comma-separated levels 0..3, got {text[:200]!r}") from None
    if not levels or any(k not in range(4) for k in levels) or len(set(levels)) != len(levels):
        raise VerifsaError(f"--levels: expected distinct levels 0..3, got {text[:200]!r}")
    return levels


def specs(a: argparse.Namespace) -> list[EpisodeSpec]:
    if a.seed < 1 or a.seed + a.episodes - 1 >= 10000:  # perception/levels.py SEED_BASE
        raise VerifsaError(f"seeds {a.seed}..{a.seed + a.episodes - 1}: campaign seeds must lie in 1..9999, "
                           f"disjoint from the calibration datasets' 10000 + level")
    out: list[EpisodeSpec] = []
    for k in parse_levels(a.levels):
        for i in range(a.episodes):
            out.append(EpisodeSpec(len(out), a.task, k, a.seed + i, a.duration, a.realtime, a.keep_frames,
                                   legacy=a.legacy_episode))
    return out


def _write_episode(out: Path, rec: dict[str, Any]) -> dict[str, Any]:
    """The episode's files into out/episodes/<name>/; the record without the bytes."""
    d = out / "episodes" / rec["name"]
    d.mkdir(parents=True, exist_ok=True)
    for fname, data in rec.pop("files", {}).items():
        tmp = d / (fname + ".tmp")
        tmp.write_bytes(data)
        tmp.replace(d / fname)
    rec["dir"] = str(d.relative_to(out))
    return rec


def _git_commit() -> str:
    r = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    return r.stdout.strip() + ("+dirty" if dirty else "")


def _write_json(out: Path, doc: dict[str, Any]) -> None:
    tmp = out / "results.json.tmp"
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    tmp.replace(out / "results.json")


def write_results(out: Path, doc: dict[str, Any]) -> None:
    """results.json with the episode records first, then the report and the table: a report that
    fails (a bug, a missing plotting library) loses no episode's record."""
    _write_json(out, doc)
    from .campaign_report import write_report
    doc["table"] = write_report(out, doc)
    _write_json(out, doc)


class _Bar:
    """The progress line: episodes done, ETA, unsafe episodes and failures so far."""

    def __init__(self, total: int) -> None:
        from verifsa.core.progress import Progress
        self.p = Progress(total, "campaign")
        self.unsafe = self.failed = 0

    def done(self, rec: dict[str, Any]) -> None:
        m = rec.get("metrics") or {}
        self.unsafe += 0 if m.get("safe", True) else 1
        self.failed += rec["status"] == "failed"
        self.p.step(f"{rec['name']} {rec['status']}; unsafe so far {self.unsafe}, failed {self.failed}")
        if not self.p.on:
            _say(f"{self.p.k}/{self.p.total} {rec['name']}: {rec['status']}"
                 + (f" safe={m.get('safe')} N={m.get('n')} A1={m.get('a1')} decisions={m.get('n_decisions')} halts={m.get('halts')} "
                    f"rt={m.get('rt_factor')}" if m else f" ({rec.get('reason', '')[:120]})")
                 + f"; unsafe so far {self.unsafe}")


class Drawer:
    """Each episode's timeline.png, drawn on one thread beside the running episodes (the launcher
    draws none: deploy/campaign_episode.py draw_timeline). A picture that cannot be drawn is
    said in the episode's record (timeline_error); the episode's result stands."""

    def __init__(self, out: Path, eps: list[EpisodeSpec]) -> None:
        self.out = out
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="timeline")
        if any(not e.legacy for e in eps):  # matplotlib's import while the first episodes start
            self.pool.submit(self._warm)

    @staticmethod
    def _warm() -> None:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot  # noqa: F401
        except ImportError:
            pass   # said per episode, as timeline_error

    def submit(self, rec: dict[str, Any]) -> None:
        if rec.get("spec", {}).get("legacy") or not (self.out / rec.get("dir", "-") / PRUNED).is_file():
            return
        self.pool.submit(self._draw, rec)

    def _draw(self, rec: dict[str, Any]) -> None:
        t0 = time.time()
        try:
            draw_timeline(rec["spec"]["task"], self.out / rec["dir"])
        except Exception as e:
            rec["timeline_error"] = f"{type(e).__name__}: {str(e)[:200]}"
        rec["timeline_s"] = round(time.time() - t0, 3)

    def finish(self, cancel: bool) -> None:
        """Wait for the pictures asked for (cancel: only the one being drawn)."""
        self.pool.shutdown(wait=True, cancel_futures=cancel)


def bound_rate_of(task: Any, cal: Any) -> float:
    """The per-evaluation rate of the bound the campaign tests, the one the executor's running
    bound and make gen's Budget line use (synth/guarantee.py bound_rate: the worst min(p_t, p_f)
    of the props the controller reads, with the level's calibration)."""
    from verifsa.synth.fsa import Controller
    from verifsa.synth.guarantee import bound_rate, prop_rates

    c = Controller.load(ROOT / "gen" / task.root.resolve().name / "controller.json")
    return bound_rate(prop_rates(cal, list(c.props)), c)


class LevelSprt:
    """`--stop sprt`: per level, Wald's SPRT (core/boundtest.py, alpha = beta = 0.05) of H0:
    P[Φ] = bound (p_min^budget) against H1: P[Φ] = bound - delta, fed with the level's episodes
    in index order (an episode is fed once it and every earlier one of its level have ended, so
    the order episodes finish in, which may depend on their outcome, cannot bias it; failed
    episodes are skipped and listed). Once a level is decided, its episodes not yet started are
    not run."""

    def __init__(self, eps: list[EpisodeSpec], bounds: dict[int, float], delta: float) -> None:
        from verifsa.core.boundtest import Sprt
        self.order = {k: [e.index for e in eps if e.level == k] for k in bounds}
        self.tests = {k: Sprt(b, max(0.0, b - delta)) for k, b in bounds.items()}
        self.done: dict[int, dict[str, Any]] = {}
        self.fed = {k: 0 for k in bounds}
        self.at: dict[int, int] = {}   # level -> episodes fed when it was decided

    def record(self, rec: dict[str, Any]) -> None:
        self.done[rec["spec"]["index"]] = rec
        k = rec["spec"]["level"]
        order, t = self.order[k], self.tests[k]
        while self.fed[k] < len(order) and order[self.fed[k]] in self.done and t.decision == "undecided":
            r = self.done[order[self.fed[k]]]
            self.fed[k] += 1
            if r["status"] == "ok":
                if t.add(bool(r["metrics"]["safe"])) != "undecided":
                    self.at[k] = t.n

    def skip(self, spec: EpisodeSpec) -> bool:
        return self.tests[spec.level].decision != "undecided"

    def summary(self) -> dict[str, Any]:
        return {str(k): {"p0": t.p0, "p1": t.p1, "alpha": t.alpha, "beta": t.beta, "decision": t.decision,
                         "episodes": t.n, "safe": t.k, "llr": t.llr} for k, t in self.tests.items()}


def run_local(eps: list[EpisodeSpec], jobs: int, stop: threading.Event,
              sink: Callable[[dict[str, Any]], None],
              skip: Callable[[EpisodeSpec], bool] | None = None) -> None:
    """Run eps, jobs at a time, each record to sink; a spec that skip() refuses when its turn
    comes is not started (the caller records it as not run)."""
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        pending: set[Future[dict[str, Any]]] = set()
        todo = list(eps)
        while todo or pending:
            while todo and len(pending) < jobs and not stop.is_set():
                spec = todo.pop(0)
                if skip is not None and skip(spec):
                    continue
                pending.add(pool.submit(run_episode, spec, stop))
            if stop.is_set():
                todo.clear()
            if not pending:
                break
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for f in done:
                sink(f.result())


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.campaign", description=__doc__.splitlines()[0])
    p.add_argument("--task", default="tasks/red_blocks")
    p.add_argument("--episodes", type=int, default=16, help="episodes per level (default 16)")
    p.add_argument("--levels", default="0,1,2,3", help="difficulty levels, comma- or space-separated (default 0,1,2,3)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="episodes at a time (default: the cores)")
    p.add_argument("--seed", type=int, default=1, help="seed of the first episode: seed + i (1..9999)")
    p.add_argument("--duration", type=float, default=60.0, help="wall-clock cap per episode [s] (default 60)")
    p.add_argument("--realtime", type=float, default=2.0, help="sim speed asked for (the achieved one is reported)")
    p.add_argument("--ray", default="", help="run on Ray: auto (a running cluster), local (a private one on "
                                              "127.0.0.1), or the cluster's ADDRESS")
    p.add_argument("--out", type=Path, default=ROOT / "campaigns", help="campaigns/<id>/ goes here")
    p.add_argument("--id", default="", help="campaign id (default: <date>-<task>)")
    p.add_argument("--keep-frames", action="store_true", help="keep each episode's full log (camera frames)")
    p.add_argument("--legacy-episode", action="store_true",
                   help="run each episode's launcher as before issue 23 item 4 (it logs the camera frames and "
                        "draws timeline.png itself): the same episode, slower; make bench's 'before'")
    p.add_argument("--stop", choices=("all", "sprt"), default="all",
                   help="all: run every episode; sprt: stop a level once a sequential probability ratio test "
                        "of its Theorem 2 bound decides (alpha = beta = 0.05; local pool only)")
    p.add_argument("--sprt-delta", type=float, default=0.1,
                   help="--stop sprt: the violation the test is to detect, H1: P[Φ] = bound - DELTA (default 0.1)")
    a = p.parse_args(argv)
    try:
        task = load_task(a.task)
        if a.episodes < 1 or a.jobs < 1:
            raise VerifsaError(f"--episodes and --jobs must be >= 1, got {a.episodes} and {a.jobs}")
        eps = specs(a)
        if a.stop == "sprt" and a.ray:
            raise VerifsaError("--stop sprt runs on the local pool only (without --ray)")
        if a.stop == "sprt" and not 0.0 < a.sprt_delta < 1.0:
            raise VerifsaError(f"--sprt-delta must be in (0, 1), got {a.sprt_delta!r}")
        backend = task.perception.backend
        from verifsa.core.calibration import load_calibration

        from . import leveltable
        tables: dict[str, str] = {}
        bounds: dict[int, float] = {}
        rates: dict[str, float] = {}
        for k in sorted({e.level for e in eps}):  # before any episode: launchers then find them built
            leveltable.ensure(task, backend, k)
            cal_path = leveltable.calibration_file(task, backend, k)
            tables[str(k)] = str(cal_path.resolve().relative_to(ROOT))
            rates[str(k)] = bound_rate_of(task, load_calibration(cal_path))
            bounds[k] = rates[str(k)] ** task.n_max
        sprt = LevelSprt(eps, bounds, a.sprt_delta) if a.stop == "sprt" else None
    except VerifsaError as e:
        print(f"campaign: error: {e}", file=sys.stderr)
        return 2
    cid = a.id or f"{time.strftime('%Y%m%d-%H%M%S')}-{task.root.resolve().name}"
    out = a.out / cid
    out.mkdir(parents=True, exist_ok=False)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if not stop.is_set():
            _say(f"signal {signum}: stopping the running episodes, writing partial results")
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    doc: dict[str, Any] = {
        "format": FORMAT, "id": cid, "task": task.name, "task_dir": a.task, "backend": backend,
        "levels": parse_levels(a.levels), "episodes_per_level": a.episodes, "seed_base": a.seed,
        "jobs": a.jobs, "engine": f"ray:{a.ray}" if a.ray else "local", "duration_s": a.duration,
        "realtime": a.realtime, "legacy_episode": a.legacy_episode, "calibrations": tables, "budget": task.n_max, "bound_rates": rates, "commit": _git_commit(),
        "machine": {"host": os.uname().nodename, "cores": os.cpu_count(), "load_at_start": os.getloadavg()},
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": " ".join(["python -m verifsa.deploy.campaign", *(argv if argv is not None else sys.argv[1:])]),
        "stop": a.stop, "interrupted": False, "episodes": [],
    }
    _say(f"{len(eps)} episodes ({a.episodes} per level {a.levels}) of {task.name}, {a.jobs} at a time"
         f"{' on Ray ' + a.ray if a.ray else ''}; results in {out}")
    bar = _Bar(len(eps))
    records: dict[int, dict[str, Any]] = {}
    drawer = Drawer(out, eps)

    def sink(rec: dict[str, Any]) -> None:
        records[rec["spec"]["index"]] = _write_episode(out, rec)
        drawer.submit(rec)
        bar.done(rec)
        if sprt is not None:
            sprt.record(rec)

    t0 = time.time()
    failure = ""
    try:
        if a.ray:
            from .campaign_ray import run_ray
            run_ray(eps, a.ray, stop, sink, num_cpus=a.jobs if a.ray == "local" else None)
        else:
            run_local(eps, a.jobs, stop, sink, sprt.skip if sprt is not None else None)
    except VerifsaError as e:
        failure = str(e)
    finally:
        drawer.finish(cancel=stop.is_set())
        bar.p.done()
        from dataclasses import asdict
        for sp in eps:  # an episode never run is recorded, never dropped
            if sp.index not in records:
                why = "the campaign was stopped before it started"
                if sprt is not None and sprt.skip(sp):
                    why = (f"--stop sprt: level {sp.level} decided ({sprt.tests[sp.level].decision}) after "
                           f"{sprt.at.get(sp.level, 0)} episodes")
                records[sp.index] = {"spec": asdict(sp), "name": sp.name, "status": "not run", "reason": why}
        if sprt is not None:
            doc["sprt"] = sprt.summary()
        doc["interrupted"] = stop.is_set()
        doc["wall_s"] = round(time.time() - t0, 1)
        doc["machine"]["load_at_end"] = os.getloadavg()
        doc["episodes"] = [records[i] for i in sorted(records)]
        write_results(out, doc)
    if failure:
        print(f"campaign: error: {failure}; wrote {out}/results.json with every episode not run", file=sys.stderr)
        return 2
    _say(f"wrote {out}/results.json, report.md" + (" (partial: interrupted)" if doc["interrupted"] else ""))
    for row in doc["table"]:
        if row.get("finding"):
            print(f"\n*** FINDING: {row['finding']} ***\n", file=sys.stderr)
    print((out / "report.md").read_text().split("\n## ")[1] if "\n## " in (out / "report.md").read_text() else "")
    return 130 if doc["interrupted"] else 0


if __name__ == "__main__":
    sys.exit(main())
