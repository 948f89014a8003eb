"""``trunkstab ingest``: one subject's raw EMG/IMU recordings (C3D or TSV) to nEMG per task
and electrode and the T11/S1 rotations (docs/signals.md); ``--out`` writes the Parquet tables,
JSON and MCAP.

Exit codes: 0 done; 2 bad arguments or a bad params file; 5 recordings that cannot be ingested
(one line per problem naming the file and the channel; nothing written).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.cli.parser import EXIT_BAD_RECORDING
from pipeline.config import load_params
from pipeline.vocabulary import ELECTRODES

__all__ = ["add_parser"]


def _ingest(args) -> int:
    from pipeline.ingest import IngestError, ingest_subject
    from pipeline.io.ingest_out import write_ingest

    params = load_params(args.params)
    if args.label_map:
        params["ingest"]["label_map"] = args.label_map
    try:
        result = ingest_subject(args.subject_dir, params=params)
    except IngestError as exc:
        for problem in exc.problems:
            print(f"trunkstab ingest: error: {problem}", file=sys.stderr)
        n = len(exc.problems)
        print(f"trunkstab ingest: {n} problem{'s' if n != 1 else ''} in {args.subject_dir}; "
              "nothing written", file=sys.stderr)
        return EXIT_BAD_RECORDING
    if args.out:
        written = write_ingest(result, args.out, params=params)
        if not args.json:
            print(f"wrote {len(written)} files under {Path(args.out) / result.participant_id}")
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif not args.out:
        _print_ingest(result)
    return 0


def _print_ingest(result) -> None:
    print(f"{result.participant_id}: {len(result.tasks)} hold tasks, "
          f"{len(result.channels)} EMG channels")
    names = list(ELECTRODES)
    print(f"{'task':11s} " + " ".join(f"{n[:9]:>9s}" for n in names) + "  t11 deg  s1 deg")
    for task, d in result.tasks.items():
        print(f"{task:11s} " + " ".join(f"{d['nemg'][n]:9.3f}" for n in names)
              + f"  {d['t11_deg']:7.2f} {d['s1_deg']:7.2f}"
              + (f"  flags: {', '.join(d['flags'])}" if d["flags"] else ""))
    if result.missing_tasks:
        print(f"missing tasks: {', '.join(result.missing_tasks)}")



def add_parser(subparsers, parser_class=None) -> None:
    """Register ``ingest`` on ``subparsers`` (``parser_class`` is only accepted: the
    subparsers' own class is used)."""
    i = subparsers.add_parser("ingest",
                              help="one subject's raw EMG/IMU recordings -> nEMG, rotations")
    i.add_argument("subject_dir", help="directory sub-XX holding the C3D or TSV recordings")
    i.add_argument("--out", metavar="DIR", help="write Parquet tables, JSON and MCAP here")
    i.add_argument("--json", action="store_true", help="print the result as one JSON object")
    i.add_argument("--label-map", metavar="TSV", help="source_label -> channel renaming")
    i.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    i.set_defaults(run=_ingest)
