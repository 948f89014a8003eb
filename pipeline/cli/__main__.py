"""``python -m pipeline.cli``: the ``trunkstab`` command (the same as ``python -m pipeline``)."""

from pipeline.cli import main

raise SystemExit(main())
