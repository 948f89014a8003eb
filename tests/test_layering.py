"""Import layering: the file readers and writers of pipeline/io/ import no domain module, and
no module outside the command line (pipeline/cli/) imports it.

pipeline/io/ holds formats (C3D, OpenSim, MCAP, frames tables, atomic writes); the domain
(pipeline/ingest.py, pipeline/anatomy/, the analysis, the mechanics...) builds on them, never
the other way round; pipeline/cli/ (and ``python -m pipeline``) builds on the domain. Checked on
the source (every import statement, lazy ones included).
"""

from __future__ import annotations

from pathlib import Path

from stages.deps import imported_modules

ROOT = Path(__file__).resolve().parents[1]
# what pipeline/io/ may import of the project: itself, the path helper and the signal
# containers (pipeline.signals.filters.Channels, the in-memory form of a recording)
ALLOWED = ("pipeline", "pipeline.io", "pipeline.paths", "pipeline.errors", "pipeline.signals",
           "pipeline.signals.filters")
DOMAIN = ("pipeline.ingest", "pipeline.anatomy")


def _io_modules() -> list[str]:
    return sorted("pipeline.io." + p.stem for p in (ROOT / "pipeline" / "io").glob("*.py")
                  if p.stem != "__init__")


def test_io_modules_import_no_domain_module():
    bad = {}
    for name in _io_modules():
        found = imported_modules(name)
        domain = {m for m in found if m.startswith(DOMAIN)}
        other = {m for m in found if not m.startswith("pipeline.io") and m not in ALLOWED}
        if domain or other:
            bad[name] = sorted(domain | other)
    assert not bad, bad


def test_no_domain_module_imports_the_command_line():
    bad = {}
    for path in sorted((ROOT / "pipeline").rglob("*.py")):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        if name in ("pipeline.cli", "pipeline.__main__") or name.startswith("pipeline.cli."):
            continue
        found = {m for m in imported_modules(name)
                 if m == "pipeline.cli" or m.startswith("pipeline.cli.")}
        if found:
            bad[name] = sorted(found)
    assert not bad, bad


def test_the_check_sees_a_violation(tmp_path):
    (tmp_path / "pipeline" / "io").mkdir(parents=True)
    (tmp_path / "pipeline" / "__init__.py").write_text("")
    (tmp_path / "pipeline" / "io" / "__init__.py").write_text("")
    (tmp_path / "pipeline" / "anatomy").mkdir()
    (tmp_path / "pipeline" / "anatomy" / "__init__.py").write_text("")
    (tmp_path / "pipeline" / "io" / "x.py").write_text(
        "def f():\n    from pipeline.anatomy import thing\n")
    assert "pipeline.anatomy" in imported_modules("pipeline.io.x", tmp_path)
