"""What the arms are and how they behave: URDF models (``robots/models``), the registry of robot
settings (:mod:`robots.registry`), the scene of arm, pen, table and paper (:mod:`robots.scene`).

Imports nothing from :mod:`planners` or :mod:`handwriting`.
"""

import logging

# The package's logger stays silent unless the application configures logging (library convention).
logging.getLogger(__name__).addHandler(logging.NullHandler())
