"""``trunkstab view``: a subject's MCAP log as a rerun recording (docs/viewer.md).

:mod:`pipeline.viewer.read` reads the MCAP, :mod:`pipeline.viewer.geometry` places the
subject-scaled anatomy with the logged poses, :mod:`pipeline.viewer.text` writes the results and
about text, :mod:`pipeline.viewer.log` logs it all (entity paths, values),
:mod:`pipeline.viewer.blueprint` holds the default layout, :mod:`pipeline.viewer.style` the
timelines and shared display choices, :mod:`pipeline.viewer.recording` the stream and the .rrd
file; :mod:`pipeline.viewer.frames` and :mod:`pipeline.viewer.wbv` do the same for a frames and
a whole-body-vibration MCAP; :mod:`pipeline.cli.view` registers the ``view`` subcommand.
"""
