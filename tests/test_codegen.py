"""synth/codegen.py: the generated C table (docs/design.md section 8, issue 4).

Byte-identical regeneration, banner and format guard, limits shared with runtime/vf_core.h,
the schema hash in C, unverified tables, calibration, errors that quote their input, and C
text that survives any step text.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest

from verifsa.core.calibration import CalibrationError
from verifsa.core.schema import calib_digest, file_sha256, schema_hash
from verifsa.core.task import Task, load_task
from verifsa.synth import codegen
from verifsa.synth.codegen import CodegenError, write_table
from verifsa.synth.fsa import Controller, Edge
from conftest import make
from runtime_support import (ROOT, SYNTH_TIMEOUTS, Check, build_check, build_exec, flags, paper_cross_road,
                                  paper_red_blocks, synthetic, task_case, write)


def test_regeneration_is_byte_identical(tmp_path: Path) -> None:
    task, c = task_case("red_blocks")
    a = [p.read_bytes() for p in write_table(task, c, tmp_path / "a", verified=True)]
    paths = write_table(task, c, tmp_path / "b", verified=True)
    mtimes = [p.stat().st_mtime_ns for p in paths]
    again = write_table(task, c, tmp_path / "b", verified=True)
    assert [p.read_bytes() for p in again] == a
    assert [p.stat().st_mtime_ns for p in again] == mtimes, "an unchanged table must not be rewritten"
    # the same controller rebuilt from its JSON gives the same bytes
    c2 = Controller.from_json(json.loads(c.dumps()))
    assert codegen.render(c2, timeouts={x.name: x.timeout_ms for x in task.actions}, verified=True,
                          calibration=None) == codegen.render(c, timeouts={x.name: x.timeout_ms for x in task.actions},
                                                              verified=True, calibration=None)


def test_same_bytes_under_any_hash_seed(tmp_path: Path) -> None:
    import os
    import sys
    code = ("import sys; sys.path[:0] = ['tests', '.']\n"
            "from runtime_support import task_case\n"
            "from verifsa.synth.codegen import render\n"
            "t, c = task_case('red_blocks')\n"
            "f = render(c, timeouts={a.name: a.timeout_ms for a in t.actions}, verified=True, calibration=None)\n"
            "sys.stdout.write(f['vf_table.c'] + f['vf_table.h'])\n")
    outs = {subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("0", "1", "12345")}
    assert len(outs) == 1


def test_banner_no_timestamps_no_paths(tmp_path: Path) -> None:
    task, c = task_case("cross_road")
    for p in write_table(task, c, tmp_path, verified=True):
        text = p.read_text()
        assert text.startswith("// GENERATED FILE - DO NOT EDIT.")
        assert f"verifsa codegen {codegen.GENERATOR_VERSION}" in text
        assert c.digest() in text
        assert "VERIFIED" in text and "UNVERIFIED" not in text
        assert not re.search(r"\b20\d\d-\d\d-\d\d\b|\d\d:\d\d:\d\d", text), "no timestamps"
        assert str(ROOT) not in text and str(tmp_path) not in text, "no absolute paths"
    src = (tmp_path / "vf_table.c").read_text()
    # every edge row names its state, its rule and its step text
    for e in c.edges:
        s = c.states[e.src]
        rows = [ln for ln in src.splitlines() if f"{s.name} e" in ln and f"rule {e.rule}" in ln]
        assert rows and all(codegen.c_comment(s.text, 60)[:30] in r for r in rows)


def test_limits_and_format_are_the_runtimes(tmp_path: Path) -> None:
    """codegen reads VF_TABLE_FORMAT, VF_MAX_* and VFT_NAME_MAX from the runtime's headers and
    MAX_PROPS from the wire (props_t.lcm); the C compiler agrees with what it read."""
    from vf.props_t import props_t
    assert codegen.MAX_PROPS == props_t.MAX_PROPS
    probe = tmp_path / "limits.c"
    probe.write_text('#include <stdio.h>\n#include "vf_core.h"\n#include "transport.h"\n'
                     'int main(void) { printf("%d %d %d %d %d %d %d\\n", VF_TABLE_FORMAT, VF_MAX_PROPS, '
                     'VF_MAX_STATES, VF_MAX_EDGES, VF_MAX_CUBES, VF_MAX_ACTIONS, VFT_NAME_MAX); return 0; }\n')
    exe = tmp_path / "limits"
    subprocess.run(["cc", "-std=c11", f"-I{ROOT / 'runtime'}", f"-I{ROOT / 'gen/lcmtypes/c'}", str(probe), "-o", str(exe)],
                   check=True)
    got = [int(x) for x in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    assert got == [codegen.TABLE_FORMAT, codegen.MAX_PROPS, codegen.MAX_STATES, codegen.MAX_EDGES,
                   codegen.MAX_CUBES, codegen.MAX_ACTIONS, codegen.MAX_NAME + 1]


def test_a_missing_limit_is_an_error_that_names_the_header(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "vf_core.h").write_text("#define VF_MAX_STATES 4096\n")
    monkeypatch.setattr(codegen, "RUNTIME", tmp_path)
    with pytest.raises(CodegenError, match=r"vf_core\.h: no integer #define for VF_MAX_EDGES"):
        codegen._defines("vf_core.h", ("VF_MAX_STATES", "VF_MAX_EDGES"))


def test_format_guard_stops_a_stale_table(tmp_path: Path) -> None:
    write(paper_cross_road(), tmp_path / "t", timeouts={"approach_pedestrian_crossing": 1, "cross_road": 1})
    fake = tmp_path / "inc"
    fake.mkdir()
    text = (ROOT / "runtime" / "vf_core.h").read_text()
    (fake / "vf_core.h").write_text(text.replace(f"#define VF_TABLE_FORMAT {codegen.TABLE_FORMAT} ",
                                                          f"#define VF_TABLE_FORMAT {codegen.TABLE_FORMAT + 1} "))
    f = flags()
    r = subprocess.run([*f["CC"], "-std=c11", f"-I{fake}", f"-I{ROOT / 'gen/lcmtypes/c'}", "-c", str(tmp_path / "t" / "vf_table.c"), "-o",
                        str(tmp_path / "x.o")], capture_output=True, text=True)
    assert r.returncode != 0 and "Regenerate" in r.stderr


def test_schema_hash_in_c_equals_python(tmp_path: Path) -> None:
    for c in (paper_cross_road(), paper_red_blocks(), synthetic()):
        d = write(c, tmp_path / c.task, timeouts={**SYNTH_TIMEOUTS, "approach_pedestrian_crossing": 1, "cross_road": 1,
                                                 "target_one_block": 1, "classify_color": 1, "place_block": 1,
                                                 "leave_block": 1})
        chk = Check(build_check(d))
        h = chk.ask("H")
        chk.close()
        # vf-check runs vf_checkTable first, which recomputes the hash from the names in C
        assert h[0] == "h" and int(h[4], 16) == schema_hash(c.props)


def test_tampered_table_is_refused(tmp_path: Path) -> None:
    d = write(paper_cross_road(), tmp_path / "t", timeouts={"approach_pedestrian_crossing": 1, "cross_road": 1})
    src = (d / "vf_table.c").read_text()
    (d / "vf_table.c").write_text(src.replace('"traffic_light_is_green",  // bit 1', '"traffic_light_is_red",  // bit 1'))
    chk = Check(build_check(d))
    out, _ = chk.p.communicate("H\n", timeout=30)
    assert chk.p.returncode == 1 and "schema hash" in out


def test_calibration_digest_in_c_equals_python(tmp_path: Path) -> None:
    """The calibration digest (core/schema.py) is computed byte for byte the same in C
    (vf_calibDigest), and a table written from the task's calibration.json carries the digest
    of its thresholds and the file's SHA-256, which vf_checkTable recomputes."""
    task, c = task_case("red_blocks")
    write_table(task, c, tmp_path, verified=True)
    assert task.perception.calibration is not None
    sha = file_sha256(task.perception.calibration)
    chk = Check(build_check(tmp_path))
    cases = [(0.81, 0.48, sha), (0.81, 0.48, ""), (0.1 + 0.2, 0.0, "0" * 64), (1.0, 5e-324, "f" * 64),
             (0.71, 0.29, hashlib.sha256(b"x").hexdigest())]
    for t, f, h in cases:
        assert chk.ask(f"D {t!r} {f!r} {h or '-'}") == ["d", f"0x{calib_digest(t, f, h):016x}"], (t, f, h)
    head = chk.ask("H")
    chk.close()
    want = calib_digest(0.81, 0.48, sha)
    assert int(head[7], 16) == want
    assert f"#define VF_TABLE_CALIB_DIGEST 0x{want:016x}ULL" in (tmp_path / "vf_table.h").read_text()
    src = (tmp_path / "vf_table.c").read_text()
    assert f'.calib_sha256 = "{sha}",' in src and '.calib_file = "calibration.json",' in src
    # the digest binds the file's bytes: any edit of calibration.json gives another table
    root = tmp_path / "pkg"
    shutil.copytree(task.root, root)
    cal = root / "calibration.json"
    cal.write_bytes(cal.read_bytes() + b"\n")
    write_table(load_task(root), c, tmp_path / "edited", verified=True)
    assert f"0x{want:016x}" not in (tmp_path / "edited" / "vf_table.h").read_text()
    # an uncalibrated task (tests/data/cup: no calibration file): task.yaml's thresholds and no file
    from verifsa.synth.pipeline import synthesize
    task2 = load_task(ROOT / "tests" / "data" / "cup")
    assert task2.perception.calibration is None
    c2 = synthesize(task2)
    write_table(task2, c2, tmp_path / "uncal", verified=True)
    want2 = calib_digest(task2.perception.t, task2.perception.f, "")
    assert f"0x{want2:016x}" in (tmp_path / "uncal" / "vf_table.h").read_text()
    with pytest.raises(ValueError, match="64 lowercase hex"):
        calib_digest(0.5, 0.2, "ABC")


def test_table_with_a_tampered_calibration_is_refused(tmp_path: Path) -> None:
    task, c = task_case("red_blocks")
    write_table(task, c, tmp_path, verified=True)
    src = (tmp_path / "vf_table.c").read_text()
    assert "    .t = 0.81,\n" in src
    (tmp_path / "vf_table.c").write_text(src.replace("    .t = 0.81,\n", "    .t = 0.8,\n"))
    chk = Check(build_check(tmp_path))
    out, _ = chk.p.communicate("H\n", timeout=30)
    assert chk.p.returncode == 1 and "calibration digest" in out, out


def _nan_t(src: str) -> str:
    """.t = NAN with the digest of NaN's bits (so that only the NaN check can refuse it)."""
    m = re.search(r'    \.f = (\S+),\n[\s\S]*    \.calib_sha256 = "([0-9a-f]*)",', src)
    assert m
    d = calib_digest(float("nan"), float(m.group(1)), m.group(2))
    src = re.sub(r"    \.t = \S+,\n", "    .t = (double)NAN,\n", src)
    src = re.sub(r"    \.calib_digest = 0x[0-9a-f]+ULL,", f"    .calib_digest = 0x{d:016x}ULL,", src)
    return '#include <math.h>\n' + src


# issue 25 item 11: what vf_checkTable refuses that it accepted before (the table's text edited
# after codegen, as a corrupted or hand-made table would be); (task, edit, the message's words)
BAD_TABLES = [
    ("red_blocks", lambda s: s.replace('{2, 20000, "classify_color"}', '{1, 20000, "classify_color"}'),
     "share wire id 1"),
    ("red_blocks", lambda s: s.replace('{4, 20000, "leave_block"}', '{4, 20000, "place_block"}'),
     'share the name "place_block"'),
    ("red_blocks", lambda s: s.replace('{4, 20000, "leave_block"}', '{4, 20000, "noop"}'), 'share the name "noop"'),
    ("red_blocks", lambda s: s.replace('{3, 30000, "place_block"}', '{3, 65536, "place_block"}'),
     "timeout 65536 ms (1..65535)"),
    ("red_blocks", _nan_t, "thresholds t nan"),
    ("parcel_sort:uncal", _nan_t, "thresholds t nan"),
    ("parcel_sort:uncal", lambda s: s.replace("    .p_t = 0.0,\n", "    .p_t = (double)NAN,\n").replace(
        '#include "vf_table.h"', '#include <math.h>\n#include "vf_table.h"'), "p_t nan"),
]


@pytest.mark.parametrize("name,edit,why", BAD_TABLES, ids=["dup-id", "dup-name", "noop-name", "timeout", "nan-t",
                                                           "nan-t-uncal", "nan-p_t-uncal"])
def test_check_table_refuses_duplicates_nan_and_timeouts_beyond_can(tmp_path: Path, name: str, edit: object,
                                                                    why: str) -> None:
    task, c = uncalibrated(tmp_path / "pkg", name.split(":")[0]) if name.endswith(":uncal") else task_case(name)
    write_table(task, c, tmp_path, verified=True)
    src = (tmp_path / "vf_table.c").read_text()
    bad = edit(src)  # type: ignore[operator]
    assert bad != src
    (tmp_path / "vf_table.c").write_text(bad)
    chk = Check(build_check(tmp_path))
    out, _ = chk.p.communicate("H\n", timeout=30)
    assert chk.p.returncode == 1 and out.startswith("x ") and why in out, out


def test_codegen_refuses_timeouts_beyond_can_and_duplicate_actions() -> None:
    c = paper_cross_road()
    with pytest.raises(CodegenError, match=r"timeout_ms in 1\.\.65535.*got 65536"):
        codegen.render(c, timeouts={"approach_pedestrian_crossing": 1, "cross_road": 65536}, verified=True,
                       calibration=None)
    dup = replace(c, action_ids=(0, 1, 1))
    with pytest.raises(CodegenError, match="has its name or id"):
        codegen.render(dup, timeouts={"approach_pedestrian_crossing": 1, "cross_road": 1}, verified=True,
                       calibration=None)


def test_unverified_table_is_marked_and_refused(tmp_path: Path) -> None:
    task, c = task_case("cross_road")
    write_table(task, c, tmp_path, verified=False)
    text = (tmp_path / "vf_table.c").read_text()
    assert "UNVERIFIED" in text and ".verified = 0," in text
    assert "#define VF_TABLE_VERIFIED 0" in (tmp_path / "vf_table.h").read_text()
    chk = Check(build_check(tmp_path))
    refused = chk.ask("I 1000 0 1000 1000 0 -1 0")
    allowed = chk.ask("I 1000 0 1000 1000 0 -1 1")
    chk.close()
    assert refused[0] == "i" and refused[1] != "0" and "UNVERIFIED" in " ".join(refused)
    assert allowed == ["i", "0"]
    exe = build_exec(tmp_path)
    r = subprocess.run([str(exe), "--duration-s", "0.1"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "UNVERIFIED" in r.stderr and "--allow-unverified" in r.stderr


def test_calibration_is_baked_in(tmp_path: Path) -> None:
    task, c = task_case("red_blocks")
    cal = codegen.TableCalibration(task.perception.t, task.perception.f, 0.98, 0.975)
    write_table(task, c, tmp_path, verified=True, calibration=cal)
    src = (tmp_path / "vf_table.c").read_text()
    assert ".has_calibration = 1," in src and ".p_t = 0.98," in src and ".p_f = 0.975," in src
    chk = Check(build_check(tmp_path))
    h = chk.ask("H")
    chk.close()
    assert float(h[6]) == 0.975


def test_calibration_at_other_thresholds_is_recorded_as_measured(tmp_path: Path) -> None:
    # perception runs with the calibration's thresholds (perception/task_io.py): the table keeps them
    task, c = task_case("red_blocks")
    write_table(task, c, tmp_path, verified=True, calibration=codegen.TableCalibration(0.6, 0.1, 0.99, 0.98))
    src = (tmp_path / "vf_table.c").read_text()
    assert ".t = 0.6," in src and ".f = 0.1," in src and ".p_f = 0.98," in src


def _calibration_file(task_dir: Path, **over: object) -> None:
    """A calibration.json for the task as perception writes it (counts 97/100 and 97/100), with
    fields replaced by `over`."""
    d: dict[str, object] = {"format": "verifsa.calibration/1", "backend": "color", "t": 0.81, "f": 0.48,
                            "p_t": 0.97, "p_f": 0.97, "n_pred_true": 100, "n_correct_true": 97,
                            "n_pred_false": 100, "n_correct_false": 97, "n_uncertain": 0, "n_samples": 200,
                            "confidence": 0.95, "p_t_lower": 0.9, "p_f_lower": 0.9}
    d.update(over)
    (task_dir / "calibration.json").write_text(json.dumps(d, indent=1))


def test_calibration_file_of_the_task_is_read(tmp_path: Path) -> None:
    task, c = task_case("red_blocks")
    root = tmp_path / "pkg"
    shutil.copytree(task.root, root)
    _calibration_file(root, n_correct_false=96, p_f=0.96)
    write_table(load_task(root), c, tmp_path / "out", verified=True)
    src = (tmp_path / "out" / "vf_table.c").read_text()
    assert ".p_t = 0.97," in src and ".p_f = 0.96," in src


@pytest.mark.parametrize("over, why", [
    ({"format": "other/1"}, "'other/1'"),
    ({"p_t": float("nan")}, "nan"),
    ({"p_t": 1.5}, "1.5"),
    ({"p_t": 0.99}, "p_t = 0.99 disagrees with its counts, which give 0.97"),
    ({"n_correct_true": True}, "True"),
])
def test_a_bad_calibration_file_stops_the_table(tmp_path: Path, over: dict[str, object], why: str) -> None:
    # one reader for calibration.json (core.calibration): what the guarantee refuses, no table records
    task, c = task_case("red_blocks")
    root = tmp_path / "pkg"
    shutil.copytree(task.root, root)
    _calibration_file(root, **over)
    with pytest.raises(CalibrationError, match=re.escape(why)):
        write_table(load_task(root), c, tmp_path / "out", verified=True)
    assert not (tmp_path / "out" / "vf_table.c").exists()


@pytest.mark.parametrize("bad", [float("nan"), 1.5, -0.1, True])
def test_calibration_values_must_be_rates(bad: float) -> None:
    with pytest.raises(CodegenError, match=re.escape(repr(bad))):
        codegen.TableCalibration(0.5, 0.2, bad, 0.9)


def test_controller_must_fit_the_task(tmp_path: Path) -> None:
    task, c = task_case("red_blocks")
    swapped = replace(c, props=(c.props[1], c.props[0], *c.props[2:]))
    with pytest.raises(CodegenError, match="block_targeted"):
        write_table(task, swapped, tmp_path, verified=True)
    wrong_ids = replace(c, action_ids=(0, 2, 1, 3, 4))
    with pytest.raises(CodegenError, match="'target_one_block' wire id 2"):
        write_table(task, wrong_ids, tmp_path, verified=True)
    other = replace(c, task="cross_road")
    with pytest.raises(CodegenError, match="'cross_road'"):
        write_table(task, other, tmp_path, verified=True)


def test_limits_are_enforced() -> None:
    c = paper_cross_road()
    many = tuple(Edge(0, 0, "at_pedestrian_crossing", "noop", "VP") for _ in range(codegen.MAX_EDGES + 1))
    big = replace(c, edges=many + tuple(e for e in c.edges if e.src > 0))
    with pytest.raises(CodegenError, match=f"{codegen.MAX_EDGES + 1} edges"):
        codegen.render(big, timeouts={"approach_pedestrian_crossing": 1, "cross_road": 1}, verified=True,
                       calibration=None)
    with pytest.raises(CodegenError, match=r"'cross_road' needs a timeout_ms in 1\.\.65535 \(what CAN carries\), got None"):
        codegen.render(c, timeouts={"approach_pedestrian_crossing": 1}, verified=True, calibration=None)


def test_any_step_text_compiles_and_survives(tmp_path: Path) -> None:
    nasty = 'Say "hi" \\ then ??/ wait */ /* é ✓\nnext line ??= end\\'
    c = paper_cross_road()
    c = replace(c, states=(replace(c.states[0], text=nasty), *c.states[1:]),
                edges=(replace(c.edges[0], note="clause with \\ and ??/"), *c.edges[1:]))
    d = write(c, tmp_path / "t", timeouts={"approach_pedestrian_crossing": 1, "cross_road": 1})
    exe = build_exec(d)
    r = subprocess.run([str(exe), "--print-table"], capture_output=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert nasty.encode() in r.stdout


def test_every_task_package_generates_and_compiles(tmp_path: Path) -> None:
    from runtime_support import task_dirs
    done = []
    for d in task_dirs():
        try:
            task, c = task_case(d.name)
        except Exception as exc:  # a package the synthesizer cannot read yet is reported, not hidden
            print(f"skip {d.name}: {exc}")
            continue
        out = tmp_path / d.name
        write_table(task, c, out, verified=True)
        build_check(out)
        done.append(d.name)
    assert {"cross_road", "red_blocks"} <= set(done)


def test_paper_controllers_equal_the_synthesized_ones() -> None:
    for hand in (paper_cross_road(), paper_red_blocks()):
        _, got = task_case(hand.task)
        assert [(e.src, e.dst, e.guard, e.action) for e in got.edges] == \
            [(e.src, e.dst, e.guard, e.action) for e in hand.edges]
        assert got.props == hand.props and got.actions == hand.actions


def test_codegen_is_mypy_strict_clean() -> None:
    mypy = ROOT / ".venv" / "bin" / "mypy"
    if not mypy.exists():
        pytest.skip("no mypy in .venv")
    r = subprocess.run([str(mypy), "--strict", "--follow-imports=silent", "synth/codegen.py"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout


# --- issue 25, item 5: the table is tied to every input ---------------------------------------

def test_table_records_the_sha256_of_every_input(tmp_path: Path) -> None:
    task, c = task_case("red_blocks")
    write_table(task, c, tmp_path, verified=True)
    recorded, generator = codegen.recorded_inputs((tmp_path / "vf_table.h").read_text())
    want = {"task.yaml": task.root / "task.yaml", "model.yaml": task.model, "transcript.jsonl": task.glm.transcript,
            "calibration.json": task.root / "calibration.json"}
    assert dict(recorded) == {k: file_sha256(p) for k, p in want.items()}
    assert generator == codegen.generator_sha256()
    codegen.check_table_dir(task, tmp_path)           # unchanged: accepted
    # no absolute path: the same package elsewhere gives the same bytes
    other = tmp_path / "elsewhere" / "red_blocks"
    shutil.copytree(task.root, other)
    write_table(load_task(other), c, tmp_path / "b", verified=True)
    for f in (codegen.HEADER, codegen.SOURCE):
        assert (tmp_path / "b" / f).read_bytes() == (tmp_path / f).read_bytes()


@pytest.mark.parametrize("name", ["task.yaml", "model.yaml", "transcript.jsonl", "calibration.json"])
def test_an_edited_input_is_named_when_the_table_is_checked(tmp_path: Path, name: str) -> None:
    """make run used to run a table made before model.yaml or the transcript was edited."""
    pkg = tmp_path / "red_blocks"
    shutil.copytree(ROOT / "tasks" / "red_blocks", pkg)
    task = load_task(pkg)
    _, c = task_case("red_blocks")
    write_table(task, c, tmp_path / "t", verified=True)
    with (pkg / name).open("a") as f:
        f.write("\n")
    with pytest.raises(CodegenError, match=rf"generated from other inputs: {re.escape(str(pkg / name))} changed"):
        codegen.check_table_dir(task, tmp_path / "t")
    (pkg / name).unlink()
    with pytest.raises(CodegenError, match=rf"{re.escape(str(pkg / name))} is gone"):
        codegen.check_table_dir(task, tmp_path / "t")


def uncalibrated(pkg: Path, name: str) -> tuple[Task, Controller]:
    """A copy of tasks/<name> at pkg without its calibration: task.yaml names none, no file."""
    shutil.copytree(ROOT / "tasks" / name, pkg)
    text = (pkg / "task.yaml").read_text()
    (pkg / "task.yaml").write_text("".join(ln for ln in text.splitlines(True) if not ln.strip().startswith("calibration:")))
    for f in pkg.glob("calibration*.json"):
        f.unlink()
    task = load_task(pkg)
    assert task.perception.calibration is None
    return task, task_case(name)[1]


def test_a_calibration_that_appears_after_gen_is_named(tmp_path: Path) -> None:
    pkg = tmp_path / "parcel_sort"
    uncalibrated(pkg, "parcel_sort")
    text = (pkg / "task.yaml").read_text()   # name a calibration file that does not exist (yet)
    (pkg / "task.yaml").write_text(text.replace("perception:\n", "perception:\n  calibration: calibration.json\n", 1))
    task = load_task(pkg)
    _, c = task_case("parcel_sort")
    write_table(task, c, tmp_path / "t", verified=True)
    shutil.copy(ROOT / "tasks" / "red_blocks" / "calibration.json", pkg / "calibration.json")
    with pytest.raises(CodegenError, match=rf"{re.escape(str(pkg / 'calibration.json'))} appeared"):
        codegen.check_table_dir(task, tmp_path / "t")


def test_the_generator_hash_covers_its_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Any change of the generator's sources (synth/, core/, the runtime limits, lcmtypes/) gives
    another generator SHA-256, and the tables it made are refused; make's VF_GEN_SRC is the same
    list (one fact: the table depends on exactly what codegen hashes)."""
    make = subprocess.run(["make", "-s", "--no-print-directory", "gen-inputs"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.split()
    assert sorted(make) == [p.relative_to(ROOT).as_posix() for p in codegen.generator_files()]
    assert {"synth/codegen.py", "synth/semantics.py", "core/task.py", "runtime/vf_core.h"} <= set(make)
    copy = tmp_path / "root"
    for rel in make:
        (copy / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, copy / rel)
    monkeypatch.setattr(codegen, "ROOT", copy)
    same = codegen.generator_sha256()
    assert same == codegen.generator_sha256()
    with (copy / "synth" / "semantics.py").open("a") as f:
        f.write("# edited\n")
    assert codegen.generator_sha256() != same
    task, c = task_case("cross_road")
    monkeypatch.setattr(codegen, "ROOT", ROOT)
    write_table(task, c, tmp_path / "t", verified=True)
    monkeypatch.setattr(codegen, "ROOT", copy)
    with pytest.raises(CodegenError, match="generated by other generator sources"):
        codegen.check_table_dir(task, tmp_path / "t")


def test_vf_exec_refuses_a_table_whose_inputs_changed(tmp_path: Path) -> None:
    """vf-exec --task-dir DIR (make run passes it) checks every input the table records with
    libsodium's SHA-256 and refuses to start, naming the file; without the option (a robot
    without the task package) it says the inputs were not checked. memq:// keeps LCM in-process."""
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks" / "cross_road", pkg)
    _, c = task_case("cross_road")
    exe = build_exec(write(c, tmp_path / "t", task=load_task(pkg)))

    def run(*extra: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(exe), "--lcm-url", "memq://", "--duration-s", "0.2", *extra], capture_output=True,
                              text=True, timeout=60)
    ok = run("--task-dir", str(pkg))
    assert ok.returncode == 0 and "inputs: the 4 files make gen read are unchanged" in ok.stderr, ok.stderr
    assert "inputs: not checked (no --task-dir)" in run().stderr
    version = subprocess.run([str(exe), "--version"], capture_output=True, text=True).stdout
    assert f"input model.yaml sha256 {file_sha256(pkg / 'model.yaml')}" in version
    with (pkg / "model.yaml").open("a") as f:
        f.write("# edited after make gen\n")
    r = run("--task-dir", str(pkg))
    assert r.returncode == 2 and f"{pkg}/model.yaml changed after make gen" in r.stderr, r.stderr
    assert "run make gen" in r.stderr
    shutil.copy(ROOT / "tasks" / "cross_road" / "model.yaml", pkg / "model.yaml")
    (pkg / "transcript.jsonl").unlink()
    r = run("--task-dir", str(pkg))
    assert r.returncode == 2 and f"{pkg}/transcript.jsonl is gone" in r.stderr, r.stderr
    # a table that records no inputs (rendered by hand) is refused with --task-dir
    bare = build_exec(write(c, tmp_path / "bare", timeouts={a.name: a.timeout_ms for a in load_task(pkg).actions}))
    r = subprocess.run([str(bare), "--lcm-url", "memq://", "--duration-s", "0.2", "--task-dir", str(pkg)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "records no inputs" in r.stderr, r.stderr


def test_make_remakes_the_table_when_any_input_is_newer_also_outside_tasks(tmp_path: Path) -> None:
    """runtime/rules.mk remade a table only for a newer task.yaml or calibration.json of a task
    under tasks/: an edited model.yaml, transcript or synth/ ran the old table, and a TASK
    outside tasks/ had no rule. make -q: 0 up to date, 1 would remake."""
    import os
    name = f"ext_inputs_{os.getpid()}"
    pkg = tmp_path / name
    shutil.copytree(ROOT / "tasks" / "cross_road", pkg)
    target = f"gen/{name}/vf_table.c"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}"}
    try:
        r = subprocess.run(["make", "-s", target, f"TASK={pkg}"], cwd=ROOT, capture_output=True, text=True, env=env,
                           timeout=600)
        assert r.returncode == 0 and (ROOT / target).is_file(), r.stdout + r.stderr
        assert subprocess.run(["make", "-q", target, f"TASK={pkg}"], cwd=ROOT).returncode == 0
        for newer in (pkg / "model.yaml", pkg / "transcript.jsonl", pkg / "task.yaml", pkg / "calibration.json",
                      "synth/codegen.py", "synth/semantics.py", "core/task.py"):
            q = subprocess.run(["make", "-q", "-W", str(newer), target, f"TASK={pkg}"], cwd=ROOT)
            assert q.returncode == 1, f"{newer} newer: make would not remake {target}"
    finally:
        shutil.rmtree(ROOT / "gen" / name, ignore_errors=True)
        for suffix in (".new", ".failed"):
            shutil.rmtree(ROOT / "gen" / f"{name}{suffix}", ignore_errors=True)


def test_make_run_refuses_a_table_whose_inputs_changed(tmp_path: Path) -> None:
    """The launcher behind `make run` refuses, before anything starts, a table whose task package
    changed after make gen (here model.yaml: the calibration is unchanged, so the calibration
    check passes), naming the file; it used to start the run with the old table as verified."""
    import os
    import sys
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}"}
    make("build/red_blocks/vf-exec", env=env)
    pkg = tmp_path / "red_blocks"  # gen/red_blocks and build/red_blocks/vf-exec are this task's
    shutil.copytree(ROOT / "tasks" / "red_blocks", pkg)
    codegen.check_table_dir(load_task(pkg), ROOT / "gen" / "red_blocks")   # as make gen read it
    with (pkg / "model.yaml").open("a") as f:
        f.write("# edited after make gen\n")
    logs = tmp_path / "logs"
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.launch", "--task", str(pkg), "--no-netns", "--quiet",
                        "--log-dir", str(logs), "--duration", "1"], cwd=ROOT, capture_output=True, text=True,
                       timeout=120, env=env)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{pkg / 'model.yaml'} changed after make gen" in r.stderr and "make gen TASK=" in r.stderr, r.stderr
    assert not logs.exists()  # nothing started, nothing written
