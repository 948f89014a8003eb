"""The DVC pipeline, generated: ``python stages/dag.py [--lab] [--foreach] [--check]``.

Every stage is written the same way from what its module declares (``SCOPE``, ``inputs``,
``outputs``, ``PARAMS``; stages/common.py) and the path helper ``pipeline.paths``; its code
deps are not listed anywhere but derived (stages/deps.py): the import closure of its command
and the packaged data files those modules declare they read. Tests regenerate the files and
require them to equal the committed ones, each stage's tracked params to be exactly the keys
it reads, and its deps to hold every project file it imports or opens. Iterating over the
participants of ``subjects/participants.tsv`` (stages.common.participant_ids), the
per-subject stages (ingest, solve, stability, lift) are written one pipeline file per subject,
``pipelines/sub-XX/dvc.yaml`` (stages run from the project root, ``wdir: ../..``), and the
cohort-wide stages (synth, scale, cohort, validate, uncertainty, report) in ``dvc.yaml``. Why
not one ``foreach`` in ``dvc.yaml``: DVC re-reads and re-writes the whole ``dvc.lock`` after every
stage, so with 120 per-subject stages in one lock file its own bookkeeping grows
quadratically (measured by ``benchmarks/bench_pipeline.py``, which also times the
``--foreach`` layout this script can still write: the same stages, one file).

``--lab``: for a lab's own recordings: no synth stage (``subjects/sub-XX`` are plain inputs).
Re-run this after changing ``participants.tsv``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from stages import common, deps  # noqa: E402
from stages.common import COHORT, SUBJECT, Target  # noqa: E402
from stages.run import STAGES  # noqa: E402

ITEM = "${item}"
MODULES = {name: importlib.import_module(f"stages.{name}") for name in STAGES}
for _name, _module in MODULES.items():
    _missing = [a for a in ("SCOPE", "PARAMS", "inputs", "outputs", "run", "main")
                if not hasattr(_module, a)]
    if _missing:  # a stage added to stages/run.py STAGES without the protocol
        raise SystemExit(f"stages/{_name}.py lacks {', '.join(_missing)}: every stage has the "
                         "shape of stages/common.py (docs/pipeline.md, one stage protocol)")
PER_SUBJECT = tuple(n for n, m in MODULES.items() if m.SCOPE == SUBJECT)
COHORT_STAGES = tuple(n for n, m in MODULES.items() if m.SCOPE == COHORT)


def _p(path) -> str:
    return Path(path).as_posix()


def _out(path, **opts) -> dict:
    return {_p(path): {"cache": False, **opts}}


def code_deps(stage: str) -> list[str]:
    """The stage's code deps, derived (stages/deps.py): its command's import closure and
    the packaged data files those modules declare."""
    return deps.code_deps(f"stages.{stage}", ROOT)


def stage_body(stage: str, target: Target, code: list[str] | None = None) -> dict:
    """One stage of a pipeline file, the same for every stage: what its module declares
    (``code``: its code deps, when already derived)."""
    module = MODULES[stage]
    args = [target.participant_id] if module.SCOPE == SUBJECT else []
    body: dict = {"cmd": " ".join(["python stages/run.py", stage, *args]),
                  "deps": [_p(d) for d in module.inputs(target)]
                  + (code_deps(stage) if code is None else code)}
    if module.PARAMS:
        body["params"] = list(module.PARAMS)
    opts = getattr(module, "OUT_OPTIONS", {})
    body["outs"] = [_out(p, **opts) for p in module.outputs(target)]
    if hasattr(module, "metrics"):
        body["metrics"] = [_out(p) for p in module.metrics(target)]
    if hasattr(module, "plots"):
        body["plots"] = [_out(p, **props) for p, props in module.plots(target).items()]
    return body


def _in_layout(stage: str, lab: bool) -> bool:
    return not (lab and getattr(MODULES[stage], "DEMO_ONLY", False))


def files(participant_ids: list[str], *, lab: bool = False, foreach: bool = False
          ) -> dict[str, dict]:
    """``{relative path: {"stages": ...}}`` of every pipeline file."""
    target = Target(tuple(participant_ids), lab=lab)
    code = {stage: code_deps(stage) for stage in MODULES}
    top: dict = {}
    out: dict[str, dict] = {}
    if foreach:
        top.update({stage: {"foreach": list(participant_ids),
                            "do": stage_body(stage, target.subject(ITEM), code[stage])}
                    for stage in PER_SUBJECT})
    else:
        for pid in participant_ids:
            out[subject_pipeline(pid)] = {"stages": {
                stage: {**stage_body(stage, target.subject(pid), code[stage]), "wdir": "../.."}
                for stage in PER_SUBJECT}}
    top.update({stage: stage_body(stage, target, code[stage]) for stage in COHORT_STAGES
                if _in_layout(stage, lab)})
    return {"dvc.yaml": {"stages": dict(sorted(top.items(), key=lambda kv: STAGES.index(
        kv[0])))}, **out}


def subject_pipeline(pid: str) -> str:
    return f"pipelines/{pid}/dvc.yaml"


def render(data: dict, *, flags: str) -> str:
    head = (f"# Generated by `python stages/dag.py{flags}` from subjects/participants.tsv and "
            "the stage modules;\n# do not edit by hand.\n")
    return head + yaml.safe_dump(data, sort_keys=False, width=100)


def participant_ids(root: Path = ROOT) -> list[str]:
    return list(common.participant_ids(root))


def rendered(*, lab: bool = False, foreach: bool = False, root: Path = ROOT) -> dict[str, str]:
    flags = (" --lab" if lab else "") + (" --foreach" if foreach else "")
    return {path: render(data, flags=flags)
            for path, data in files(participant_ids(root), lab=lab, foreach=foreach).items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lab", action="store_true", help="no synth stage (own recordings)")
    ap.add_argument("--foreach", action="store_true",
                    help="all stages in dvc.yaml (per-subject ones by foreach)")
    ap.add_argument("--check", action="store_true", help="exit 1 if the files are out of date")
    args = ap.parse_args()
    texts = rendered(lab=args.lab, foreach=args.foreach)
    existing = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "pipelines").glob("*/dvc.yaml"))
    stale = [p for p in existing if p not in texts]
    if args.check:
        bad = [p for p, t in texts.items() if not (ROOT / p).exists()
               or (ROOT / p).read_text() != t] + stale
        print("pipeline files are up to date" if not bad else
              f"out of date: {', '.join(bad[:5])}...: run python stages/dag.py")
        return 1 if bad else 0
    for p in stale:
        (ROOT / p).unlink()
        lock = (ROOT / p).with_name("dvc.lock")
        lock.unlink(missing_ok=True)
    for p, t in texts.items():
        (ROOT / p).parent.mkdir(parents=True, exist_ok=True)
        (ROOT / p).write_text(t)
    print(f"wrote {len(texts)} pipeline file(s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
