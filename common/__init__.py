"""The bottom layer: small helpers that more than one of the three packages needs.

Imports flow ``handwriting`` -> ``planners`` -> ``robots`` -> ``common``: every package may import
``common``; ``common`` imports none of them (only the standard library and NumPy), so a helper
that the learning side and the robot side share has one home and no arrow runs back up.

Modules: :mod:`common.files` (the atomic file writer), :mod:`common.polyline` (arc length and
resampling by arc length), :mod:`common.dtw` (dynamic time warping over anti-diagonals).
"""

import logging

# The package's logger stays silent unless the application configures logging (library convention).
logging.getLogger(__name__).addHandler(logging.NullHandler())
