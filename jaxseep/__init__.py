"""jaxseep: keep particles from seeping through particle membranes, and design against it.

``jaxseep.analytic`` solves the paper's three-particle seepage problem (SPEC §1) exactly and
differentiably; ``jaxseep.dem`` simulates the 2D cell (SPEC §2). ``jaxseep.contact`` holds the
contact laws both use.
"""

__version__ = "0.1.0"

from jaxseep import contact  # noqa: E402,F401  (light: no compilation at import)
from jaxseep import analytic  # noqa: E402,F401


def __getattr__(name):  # dem is imported lazily: it is larger and not needed by the analytic half
    if name == "dem":
        import importlib

        return importlib.import_module("jaxseep.dem")
    raise AttributeError(f"module 'jaxseep' has no attribute {name!r}")
