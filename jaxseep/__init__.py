"""jaxseep: keep particles from seeping through particle membranes, and design against it.

``jaxseep.analytic`` solves the paper's three-particle seepage problem (docs/theory.md §1)
exactly and differentiably; ``jaxseep.dem`` is the DEM engine; ``jaxseep.cell`` is the paper's
cell under compression (docs/theory.md §2), a user of the engine; ``jaxseep.contact`` holds the
contact laws both halves use. Subpackages load on first use, so ``import jaxseep`` is light.
"""

import importlib

__version__ = "0.1.0"

_SUBPACKAGES = ("analytic", "calibrate", "cell", "contact", "dem", "distribute", "plots",
                "sweep")

__all__ = ["__version__", *_SUBPACKAGES]


def __getattr__(name):
    if name in _SUBPACKAGES:
        return importlib.import_module(f"jaxseep.{name}")
    raise AttributeError(f"module 'jaxseep' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_SUBPACKAGES))
