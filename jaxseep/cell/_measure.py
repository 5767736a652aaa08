"""Measurements of a cell state (numpy, concrete values): its geometry and stress signs, the
contact load of the paper's Fig. 11, and the stable time step of its dynamics."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from jaxseep.cell._config import CellConfig, cell_params
from jaxseep.cell._detect import seepage_test
from jaxseep.contact import get_law

__all__ = ["measure", "contact_load", "stability_dt", "check_dt"]


def stability_dt(config: CellConfig, params, state, *, near: float = 0.1) -> float:
    """Largest stable time step [s] of a cell state under velocity Verlet with drag.

    Velocity Verlet with a global drag: Gershgorin bound ``omega^2 <= max_i 2 sum_j k_ij / m_i``
    on ``M^-1 K``, ``dt_c = 2/omega (sqrt(1 + z^2) - z)`` with ``z`` the damping ratio; row ``i``
    of the stiffness matrix ``K``
    sums to at most ``2 sum_j k_ij`` over its contacts closer than ``near (r_i + r_j)`` to
    touching (linear tangent ``k Reff``; Hertzian at the current overlap), its ring springs
    (``kmm Rm / 2`` per unit change of length, law (5)) and, for membrane particles, the wall
    and the plate (cytoplasm reaches them only after seeping). Unlike :func:`jaxseep.dem.critical_dt` it accounts for the mass scaling of the membrane
    (``State.mobile`` = 1/s scales the acceleration of a particle like a mass s times larger).
    """
    from scipy.spatial import cKDTree

    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    t = np.asarray(state.ptype)
    alive = np.flatnonzero(np.asarray(state.alive))
    pts = np.stack([x[alive], y[alive]], axis=1)
    pairs = cKDTree(pts).query_pairs(2.0 * float(np.max(r[alive])) * (1 + near),
                                     output_type="ndarray")
    i, j = alive[pairs[:, 0]], alive[pairs[:, 1]]
    gap = np.hypot(x[j] - x[i], y[j] - y[i]) - (r[i] + r[j])
    on = gap < near * (r[i] + r[j])
    i, j, gap = i[on], j[on], gap[on]
    kind = t[i] + t[j]
    k = np.where(kind == 1, float(params.kmp),
                 np.where(kind == 0, float(params.k_membrane), float(params.k_cytoplasm)))
    reff = r[i] * r[j] / (r[i] + r[j])
    if config.law in ("hertz", "hertzian"):
        a = np.maximum(-gap, 0.1 * reff)
        kt = 1.5 * k * np.sqrt(reff) * np.sqrt(a)
    else:
        kt = k * reff
    row = np.zeros(len(r))
    np.add.at(row, i, kt)
    np.add.at(row, j, kt)
    nm = config.n_membrane
    row[:nm] += 2 * 0.5 * float(params.kmm) * r[:nm]
    row[:nm] += 2 * float(params.k_wall) * r[:nm]  # wall and plate touch the membrane only
    mob = np.asarray(state.mobile[0])
    m = float(params.density) * np.pi * r * r / mob  # mass scaling: mobility 1/s -> mass s m
    omega = math.sqrt(np.max((2.0 * row / m)[alive]))
    zeta = np.max((float(params.drag) / m)[alive]) / (2.0 * omega)
    return float(2.0 / omega * (math.sqrt(1.0 + zeta * zeta) - zeta))


def measure(config: CellConfig, state) -> dict:
    """Geometry and stress signs of a cell state (numpy; see :class:`Cell`)."""
    from scipy.spatial import cKDTree

    nm = config.n_membrane
    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    alive = np.asarray(state.alive)
    mx, my = x[:nm], y[:nm]
    height = float(np.max(my + r[:nm]))  # wall at y = 0
    width = float(np.max(mx + r[:nm]) - np.min(mx - r[:nm]))
    d = np.hypot(np.roll(mx, -1) - mx, np.roll(my, -1) - my)
    a_mm = 0.5 * (d - config.bond_rest)
    bond = config.kmm * 0.5 * (r[:nm] + np.roll(r[:nm], -1)) * np.maximum(a_mm, 0.0)
    cyt = np.flatnonzero(alive & (np.arange(len(r)) >= nm))
    pts = np.stack([x[cyt], y[cyt]], axis=1)
    pairs = cKDTree(pts).query_pairs(2.0 * float(np.max(r[cyt])), output_type="ndarray")
    i, j = cyt[pairs[:, 0]], cyt[pairs[:, 1]]
    dist = np.hypot(x[j] - x[i], y[j] - y[i])
    overlap = r[i] + r[j] - dist
    on = overlap > 0
    reff = r[i] * r[j] / (r[i] + r[j])
    n_law = {"linear": 1.0, "hertz": 1.5, "hertzian": 1.5}.get(config.law, 1.0)
    f = config.k_cytoplasm * reff ** (2.0 - n_law) * np.where(on, overlap, 0.0) ** n_law
    area = 0.5 * abs(np.dot(mx, np.roll(my, -1)) - np.dot(my, np.roll(mx, -1)))
    pressure = float(np.sum(f * dist) / (2.0 * area))
    test = seepage_test(state, nm)
    return {"diameter": height, "width": width, "membrane_tension": float(np.mean(bond)),
            "min_bond_force": float(np.min(bond)), "cytoplasm_pressure": pressure,
            "mean_cc_overlap": float(np.mean(overlap[on])) if on.any() else 0.0,
            "leaked": int(test.n_outside)}


def contact_load(cell_or_state, params=None, config: Optional[CellConfig] = None, law=None):
    """Per particle, the sum of the magnitudes of its particle contact forces [nN] (numpy;
    laws (15)/(17), ``law`` defaulting to the config's): the paper's Fig. 11 colour ("net contact
    force on each particle", darker for higher forces). At equilibrium the vector sum is about
    zero, so the load carried, not the resultant, is what shows the stress pattern."""
    from scipy.spatial import cKDTree

    state = getattr(cell_or_state, "state", cell_or_state)
    x, y = (np.asarray(p) for p in state.pos)
    r = np.asarray(state.radius)
    t = np.asarray(state.ptype)
    alive = np.flatnonzero(np.asarray(state.alive))
    cfg = config or getattr(cell_or_state, "config", None)
    if params is None:
        params = cell_params(cfg)
    law = get_law(law if law is not None else (cfg.law if cfg is not None else "linear"))
    pts = np.stack([x[alive], y[alive]], axis=1)
    pairs = cKDTree(pts).query_pairs(2.0 * float(np.max(r[alive])), output_type="ndarray")
    i, j = alive[pairs[:, 0]], alive[pairs[:, 1]]
    dist = np.hypot(x[j] - x[i], y[j] - y[i])
    overlap = r[i] + r[j] - dist
    kind = t[i] + t[j]
    k = np.where(kind == 1, float(params.kmp),
                 np.where(kind == 0, float(params.k_membrane), float(params.k_cytoplasm)))
    reff = r[i] * r[j] / (r[i] + r[j])
    f = np.asarray(law.force(k, reff, np.maximum(overlap, 0.0)))
    load = np.zeros(len(r))
    np.add.at(load, i, f)
    np.add.at(load, j, f)
    return load


def check_dt(config: CellConfig, params, state) -> None:
    """Refuse ``params.dt`` at or above :func:`stability_dt` of ``state`` (``ValueError``
    naming ``dt``, the limit and what to change)."""
    dt_c = stability_dt(config, params, state)
    if not float(params.dt) < dt_c:
        raise ValueError(f"dt: {float(params.dt)} s exceeds the stability limit {dt_c:.4g} s of "
                         "this cell's velocity-Verlet dynamics; lower dt or raise drag")
