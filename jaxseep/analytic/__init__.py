"""The characteristic three-particle seepage event (docs/theory.md §1, paper Section 2).

Two membrane particles (radius ``Rm``) joined by the tensile law (5), a probe (radius ``Rp``)
pushed into the gap between them; the contact law is linear (15), Hertzian (17) or a power law.
Everything is jittable, vectorised over batched :class:`Params`, and exactly differentiable.
"""

from jaxseep.analytic._curve import (
    SeepageCurve,
    first_contact_height,
    rigid_contact_curve,
    rigid_membrane_curve,
    sample_branch,
    seepage_curve,
)
from jaxseep.analytic._energy import energy_difference, force_difference, seepage_energy
from jaxseep.analytic._equilibrium import Pore, get_pore
from jaxseep.analytic._mesh_pore import MeshPoreSeepage, max_seepage_mesh_pore
from jaxseep.analytic._params import Params, check_law, check_params
from jaxseep.analytic._pretension import (PretensionedSeepage, PretensionParams,
                                          check_pretension_params, max_seepage_pretensioned,
                                          passes_untouched, tension_from_spacing)
from jaxseep.analytic._sensitivity import (
    Advice,
    RadiusOptimum,
    Sensitivity,
    advise,
    best_radius,
    max_gain,
    sensitivity,
)
from jaxseep.analytic._solve import (
    MaxSeepage,
    SeepageWarning,
    branch_end,
    max_seepage,
    max_seepage_rigid_contact,
    max_seepage_rigid_membrane,
)
from jaxseep.contact import HERTZ, LINEAR, PowerLaw

__all__ = [
    "Params",
    "PowerLaw",
    "LINEAR",
    "HERTZ",
    "MaxSeepage",
    "SeepageCurve",
    "SeepageWarning",
    "max_seepage",
    "max_seepage_rigid_contact",
    "max_seepage_rigid_membrane",
    "seepage_curve",
    "sample_branch",
    "branch_end",
    "first_contact_height",
    "rigid_contact_curve",
    "rigid_membrane_curve",
    "seepage_energy",
    "force_difference",
    "energy_difference",
    "Sensitivity",
    "RadiusOptimum",
    "sensitivity",
    "best_radius",
    "max_gain",
    "Advice",
    "advise",
    "Pore",
    "get_pore",
    "check_law",
    "check_params",
    "PretensionParams",
    "PretensionedSeepage",
    "max_seepage_pretensioned",
    "passes_untouched",
    "tension_from_spacing",
    "check_pretension_params",
    "MeshPoreSeepage",
    "max_seepage_mesh_pore",
]
