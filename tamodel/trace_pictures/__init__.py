"""Pictures of one run, drawn from its trace: a PNG of the whole run and a GIF of its course.

Rooms: the typed per-robot view of the trace (tamodel.trace_view) and the motion it
gives (tamodel.motion) say where everything is; the drawing kit (tamodel.pictures)
draws; here `scene` is what both pictures share (map under a caption strip, the
contact ring and inset), `png` the still and `gif` the animation.
"""

from __future__ import annotations

from tamodel.trace_pictures.gif import frame_times, run_gif
from tamodel.trace_pictures.png import run_png

__all__ = ["frame_times", "run_gif", "run_png"]
