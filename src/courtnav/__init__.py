"""courtnav: learn wheelchair tennis navigation from broadcast video.

Extraction of ball and near-player tracks from broadcast footage, an image-space motion
planner (diffusion and baselines), transfer to a real court, and closed-loop tests.
"""

__version__ = "0.1.0"
