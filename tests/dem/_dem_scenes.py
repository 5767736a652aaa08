"""Small scenes shared by the DEM tests (a plain module with a unique name: importable from any
test file, unlike ``conftest``, of which the suite has several)."""

import math

import numpy as np

from jaxseep import dem


def mini_cell(n_ring=24, seed=0, spacing=1.1, jitter=0.02, dim=2):
    """A small cell: ``n_ring`` membrane particles (r = 0.5) on a ring joined by the tensile law,
    cytoplasm particles (r = 0.6) hex-packed inside with a small overlap."""
    rng = np.random.default_rng(seed)
    pts = []
    for j in range(-6, 7):
        for i in range(-6, 7):
            pts.append((spacing * (i + 0.5 * (j % 2)), spacing * j * math.sqrt(3) / 2))
    pts = np.array(pts)
    ring_r = n_ring * 1.0 / (2 * math.pi)  # membrane particles touching along the ring
    pts = pts[np.hypot(*pts.T) < ring_r - 0.5 - 0.6 + 0.05]
    pts = pts + rng.normal(scale=jitter, size=pts.shape)
    th = 2 * np.pi * np.arange(n_ring) / n_ring
    x = np.concatenate([ring_r * np.cos(th), pts[:, 0]])
    y = np.concatenate([ring_r * np.sin(th), pts[:, 1]])
    r = np.concatenate([np.full(n_ring, 0.5), np.full(len(pts), 0.6)])
    t = np.concatenate([np.zeros(n_ring, int), np.ones(len(pts), int)])
    k = np.arange(n_ring)
    partner = np.stack([(k - 1) % n_ring, (k + 1) % n_ring], axis=1)
    rest = np.full(partner.shape, 0.97 * 2 * ring_r * math.sin(math.pi / n_ring))
    return dem.make_state((x, y), r, t, bond_partner=partner, bond_rest=rest)


def cell_params(**kw):
    base = dict(kmp=20.0, kmm=50.0, k_membrane=50.0, k_cytoplasm=20.0, k_wall=50.0, density=1.0,
                dt=1.0)
    base.update(kw)
    return dem.Params(**base)


def with_safe_dt(scene, params, state, fraction=0.3):
    return params.replace(dt=fraction * float(dem.critical_dt(scene, params, state)))
