"""A pipeline workspace with a sub-cohort: ``python stages/workspace.py DIR --subjects N``.

Copies what ``dvc repro`` needs (pipeline/, stages/, params.yaml, .dvc config, .dvcignore,
the first N rows of subjects/participants.tsv + sidecar) into DIR, makes it a git repository
and generates its dvc.yaml. The end-to-end tests and the pipeline benchmark use it; it is also
a quick way to try a change on two subjects.

A sub-cohort workspace runs the uncertainty stage small (``SUB_COHORT_UNCERTAINTY``: a few
draws, no reference subject-tasks for the sensitivity indices, one worker), so that a cold
``dvc repro`` of two subjects takes a minute, not the demo cohort's quarter of an hour; the
stage and its code path are the same.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPY = ("pipeline", "stages", "params.yaml", ".dvcignore", "pyproject.toml")
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
# params.yaml `uncertainty` lines of a sub-cohort workspace (the key's line -> its new value)
SUB_COHORT_UNCERTAINTY = {"draws": "4", "workers": "1", "subject_tasks": "[]"}


def _small_uncertainty(text: str) -> str:
    """``text`` (a params.yaml) with the ``uncertainty`` section's keys of
    ``SUB_COHORT_UNCERTAINTY`` set (line by line, so the file keeps its comments)."""
    lines, inside, done = text.splitlines(keepends=True), False, set()
    for i, line in enumerate(lines):
        if line.strip() and not line.startswith((" ", "#")):
            inside = line.startswith("uncertainty:")
            continue
        key = line.strip().split(":", 1)[0]
        if inside and key in SUB_COHORT_UNCERTAINTY:
            indent = line[: len(line) - len(line.lstrip())]
            lines[i] = f"{indent}{key}: {SUB_COHORT_UNCERTAINTY[key]}\n"
            done.add(key)
    missing = set(SUB_COHORT_UNCERTAINTY) - done
    if missing:
        raise SystemExit(f"params.yaml: uncertainty section lacks {', '.join(sorted(missing))}")
    return "".join(lines)


def make_workspace(target: Path, *, subjects: int | None = None, lab: bool = False,
                   foreach: bool = False) -> Path:
    target = Path(target)
    target.mkdir(parents=True, exist_ok=True)
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, target / name, ignore=IGNORE, dirs_exist_ok=True)
        else:
            shutil.copy2(src, target / name)
    if subjects is not None:
        params = target / "params.yaml"
        params.write_text(_small_uncertainty(params.read_text()))
    (target / ".dvc").mkdir(exist_ok=True)
    shutil.copy2(ROOT / ".dvc" / "config", target / ".dvc" / "config")
    (target / ".dvc" / ".gitignore").write_text("/config.local\n/tmp\n/cache\n")
    (target / "subjects").mkdir(exist_ok=True)
    rows = (ROOT / "subjects" / "participants.tsv").read_text().splitlines()
    keep = rows if subjects is None else rows[: subjects + 1]
    (target / "subjects" / "participants.tsv").write_text("\n".join(keep) + "\n")
    shutil.copy2(ROOT / "subjects" / "participants.json", target / "subjects")
    (target / ".gitignore").write_text("subjects/sub-*/\nbuild/\nreports/\n")
    args = [sys.executable, str(target / "stages" / "dag.py")] + (["--lab"] if lab else []) \
        + (["--foreach"] if foreach else [])
    subprocess.run(args, check=True, cwd=target, capture_output=True)
    if not (target / ".git").exists():
        subprocess.run(["git", "init", "-q"], check=True, cwd=target)
    return target


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--subjects", type=int)
    ap.add_argument("--lab", action="store_true")
    ap.add_argument("--foreach", action="store_true")
    args = ap.parse_args()
    print(make_workspace(args.dir, subjects=args.subjects, lab=args.lab, foreach=args.foreach))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
