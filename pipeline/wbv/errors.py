"""The seated model's configuration error (docs/wbv.md section 1).

Raised by the buttocks law (pipeline/wbv/buttocks.py), the seated model's data
(pipeline/wbv/seated.py) and its builder (pipeline/wbv/build.py); in a module of its own so that
the buttocks law, below the seated model, raises the same error without importing it.
"""
from __future__ import annotations

from pipeline.errors import TrunkstabError

__all__ = ["SeatedError"]


class SeatedError(TrunkstabError, ValueError):
    """An invalid seated configuration; the message names the argument."""
