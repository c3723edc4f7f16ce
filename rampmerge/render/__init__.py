"""Drawing the ramp and its vehicles as pixels (numpy only): the frame the environments return for
``render_mode="rgb_array"`` and ``rampmerge render`` turns into a GIF (:mod:`rampmerge.report.render_run`)."""

from rampmerge.render.frame import draw_frame

__all__ = ["draw_frame"]
