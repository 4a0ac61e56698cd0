"""Video: clips read and written (:mod:`.io`), optical flow (:mod:`.flow`), noise at advected
coordinates on the GPU (:mod:`.noise`), frames whose strokes follow the motion
(:mod:`.coherent`), whole clips (:mod:`.pipeline`), the video job's description
(:mod:`.jobs`) and synthetic clips of known motion with their warping error
(:mod:`.synthetic`). Import the modules themselves: this package loads
nothing on its own, so the command line stays light."""

__all__ = ["coherent", "flow", "io", "jobs", "noise", "pipeline", "synthetic"]
