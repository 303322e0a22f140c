"""Seeing what was learned and reproduced: meshcat playback (:class:`Playback`) and the paper's
figures (:mod:`pbdqp.viz.figures`)."""

from . import figures
from .playback import Playback

__all__ = ["Playback", "figures"]
