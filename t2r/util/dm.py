"""dm-control's ``composer`` and ``mjcf``, imported without changing the process's warning filters.

``dm_control.composer.environment`` calls ``warnings.simplefilter('always', DeprecationWarning)``
when imported, which turns every library's deprecation notices on for the whole process (torchrl's
then reach the user's terminal from each evaluation worker). Imported here inside
``warnings.catch_warnings()``, the filters stay as they were.
"""

from __future__ import annotations

import warnings

with warnings.catch_warnings():
    from dm_control import composer, mjcf

__all__ = ["composer", "mjcf"]
