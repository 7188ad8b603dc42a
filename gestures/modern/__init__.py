"""Strong modern time-series recognisers under the shared contract.

* :class:`MiniRocketRecogniser`: MiniRocket random convolution features (aeon) and a ridge
  classifier; needs the optional ``bench`` extra (``pip install therblig[bench]``).
"""

from gestures.modern.minirocket import MiniRocketRecogniser

__all__ = ["MiniRocketRecogniser"]
