"""Pinocchio, imported once without its import-time deprecation warning.

``import pinocchio`` (3.8) imports the ``hppfcl`` compatibility package, which warns
``DeprecationWarning: Please update your 'hppfcl' imports to 'coal'``; the warning is about
Pinocchio's own import, not about this code, and would be an error under
``filterwarnings = error``. Modules of ``wbc`` import ``pin`` from here.
"""

from __future__ import annotations

import warnings

with warnings.catch_warnings():
    warnings.filterwarnings(
        "ignore", message="Please update your 'hppfcl' imports", category=DeprecationWarning
    )
    import pinocchio as pin

__all__ = ["pin"]
