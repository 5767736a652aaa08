"""LAMMPS as a peer of the DEM engine in ``benchmarks/dem_speed.py``: the same system,
the same physics, run by the ``lmp`` executable in a subprocess.

LAMMPS is not a dependency (not even of the test extra): it is found, in this order, as

* ``$LAMMPS_VENV``: a virtual environment with PyPI's ``lammps[mpi]`` installed (the recipe:
  ``python3 -m venv /tmp/lmp-venv && /tmp/lmp-venv/bin/pip install 'lammps[mpi]'``); its
  binary ``lib/python3.*/site-packages/lammps/lmp`` runs with ``LD_LIBRARY_PATH=<venv>/lib``
  (MPICH's ``libmpi.so``), and ``<venv>/bin/mpirun`` starts the MPI ranks;
* ``$LAMMPS_LMP``: the path of an ``lmp`` executable (and ``mpirun`` on ``$PATH``);
* the ``lammps`` Python package importable here, or ``lmp`` on ``$PATH``.

It needs the GRANULAR and MOLECULE packages (PyPI's build has both). The peer writes a data file
(``atom_style hybrid sphere bond``, 2D, one atom type per particle type) and an input script, and
reads back the ``Loop time`` (the timed loop only: no start-up, no reading of the input) and a
dump of the final positions. The physics, term by term against
:func:`benchmarks.dem_speed.numpy_dense_steps`:

* contacts, two ways, both exactly the engine's linear law (each type has one radius and one
  mass, so the engine's ``k_pair Reff overlap`` is a per-type-pair constant ``kn`` times the
  overlap, and its dashpot ``dashpot v_n`` a per-type-pair constant times ``v_n``):

  - ``contact="hybrid"`` (the default, the faster): ``pair_style hybrid`` of three classic
    ``gran/hooke`` styles, one per type pair, each with its ``kn = k_pair Reff`` and
    ``gamman = dashpot / meff`` (gran/hooke damps by ``meff gamman v_n``, ``meff`` the pair's
    reduced mass), friction ``xmu = 0`` (no tangential force, as the engine);
  - ``contact="granular"``: ``pair_style granular`` with per type pair ``hooke kn damp``,
    ``damping velocity`` (``F = -damp v_n``), ``tangential linear_nohistory 0 0``;
* ring bonds: ``bond_style harmonic`` with ``K = kmm (r_i + r_j)/2 / 4`` and ``r0`` the engine's
  rest length (LAMMPS ``E = K (r - r0)^2``, so ``F = kmm Rm (r - r0)/2``: the engine's tensile
  law while the bond is stretched; the engine's law is tension only, so the peer reports the
  smallest bond extension at the start and at the end, ``min_bond_extension``, which should
  stay positive, and the trajectory check against the engine covers the steps between); bonded
  pairs keep their contact (``special_bonds lj/coul 1 1 1``), as in the engine;
* drag: ``fix viscous``; wall and plate: ``fix wall/harmonic`` per type with ``eps = k_wall r/2``
  and cutoff ``r`` (``F = k_wall r overlap``), the plate at ``plate_y0 - plate_speed t``;
* masses ``density pi r^2`` (``set type .. mass``), ``fix nve`` (velocity Verlet: the
  velocity-dependent forces are evaluated at the half-step velocity, as in the engine),
  ``fix enforce2d``; the engine's ``dt`` and skin, ``neigh_modify delay 0 every 1 check yes``.

Units are LAMMPS ``lj``: the engine's µm, s and nN are taken as plain numbers.
"""

from __future__ import annotations

import glob
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

import numpy as np


# --------------------------------------------------------------------------- finding LAMMPS
def _find():
    """``(lmp, mpirun_or_None, env)`` or None."""
    env = dict(os.environ, OMP_NUM_THREADS="1")

    def in_venv(venv):
        # PyPI's wheel: the binary inside the package, MPICH's libmpi.so in <venv>/lib
        exe = sorted(glob.glob(os.path.join(venv, "lib", "python3*", "site-packages", "lammps",
                                            "lmp")))
        if not exe or not os.access(exe[-1], os.X_OK):
            return None
        lib = os.path.join(venv, "lib")
        env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"]
                                        if env.get("LD_LIBRARY_PATH") else "")
        mpirun = os.path.join(venv, "bin", "mpirun")
        return exe[-1], (mpirun if os.access(mpirun, os.X_OK) else shutil.which("mpirun")), env

    if os.environ.get("LAMMPS_VENV"):
        found = in_venv(os.environ["LAMMPS_VENV"])
        if found:
            return found
    lmp = os.environ.get("LAMMPS_LMP")
    if lmp and os.access(lmp, os.X_OK):
        return lmp, shutil.which("mpirun"), env
    try:
        import importlib.util

        if importlib.util.find_spec("lammps") is not None:  # installed in this environment
            found = in_venv(sys.prefix)
            if found:
                return found
    except (ImportError, ValueError):
        pass
    lmp = shutil.which("lmp")
    if lmp:
        return lmp, shutil.which("mpirun"), env
    return None


_INFO = {}


def lammps_info():
    """``{"lmp", "mpirun", "version", "packages_ok"}`` of the LAMMPS found, or None."""
    if "info" in _INFO:
        return _INFO["info"]
    found = _find()
    info = None
    if found is not None:
        lmp, mpirun, env = found
        try:
            out = subprocess.run([lmp, "-h"], capture_output=True, text=True, env=env,
                                 timeout=60).stdout
        except (OSError, subprocess.SubprocessError):
            out = ""
        m = re.search(r"Large-scale Atomic/Molecular Massively Parallel Simulator - (.+)", out)
        pk = out.split("Installed packages:", 1)[-1].split("List of individual", 1)[0].split()
        if m:
            info = {"lmp": lmp, "mpirun": mpirun, "version": m.group(1).strip(),
                    "packages_ok": {"GRANULAR", "MOLECULE"} <= set(pk)}
    _INFO["info"] = info
    return info


def lammps_available() -> bool:
    """Whether a LAMMPS with the GRANULAR and MOLECULE packages was found."""
    info = lammps_info()
    return bool(info and info["packages_ok"])


# --------------------------------------------------------------------------- input files
def _g(v) -> str:
    return repr(float(v))  # round-trip exact


def write_inputs(folder, state, pk, n_steps, skin, dump=True, contact="hybrid"):
    """Write ``data.cell`` and ``in.cell`` for ``n_steps`` of the engine's physics from ``state``
    (:func:`benchmarks.dem_speed.cell_like_system`'s kind: types MEMBRANE = 0, CYTOPLASM = 1,
    one radius per type) with the parameters ``pk`` (``dt`` included). Returns the path of the
    input script and the smallest bond extension at the start. ``contact`` picks the pair style
    of the contacts, both the engine's law (see the module's docstring): ``"hybrid"`` (one
    ``gran/hooke`` per type pair, the faster) or ``"granular"``."""
    x = np.asarray(state.pos[0], float)
    y = np.asarray(state.pos[1], float)
    vx = np.asarray(state.vel[0], float)
    vy = np.asarray(state.vel[1], float)
    r = np.asarray(state.radius, float)
    typ = np.asarray(state.ptype).astype(int)
    partner = np.asarray(state.bond_partner)
    rest = np.asarray(state.bond_rest, float)
    n = len(r)
    radius_of = {}
    for t in (0, 1):
        rs = np.unique(r[typ == t])
        if len(rs) != 1:
            raise ValueError(f"the LAMMPS peer needs one radius per particle type (type {t}: {rs})")
        radius_of[t] = float(rs[0])
    # bonds: each ring bond appears once from each end in the engine's (nb, 2) partner table
    bonds = {}
    for i in range(partner.shape[0]):
        for k in range(partner.shape[1]):
            j = int(partner[i, k])
            if j < 0 or j == i:
                continue
            key = (min(i, j), max(i, j))
            if key in bonds and bonds[key] != rest[i, k]:
                raise ValueError(f"bond {key}: rest lengths differ at its two ends")
            bonds[key] = float(rest[i, k])
    btypes = {}
    blist = []
    for (i, j), r0 in sorted(bonds.items()):
        kb = pk["kmm"] * 0.5 * (r[i] + r[j]) / 4.0
        bt = btypes.setdefault((kb, r0), len(btypes) + 1)
        blist.append((bt, i, j))
    ext = min(math.hypot(x[j] - x[i], y[j] - y[i]) - r0 for (i, j), r0 in bonds.items())

    t0 = float(np.asarray(state.time)) if getattr(state, "time", None) is not None else 0.0
    lo_x, hi_x = x.min() - 5.0, x.max() + 5.0
    lo_y, hi_y = min(pk["wall_y"], y.min()) - 5.0, max(pk["plate_y0"], y.max()) + 5.0
    data = ["jaxseep cell_like_system (benchmarks/_lammps_peer.py)", "",
            f"{n} atoms", "2 atom types", f"{len(blist)} bonds", f"{len(btypes)} bond types", "",
            f"{_g(lo_x)} {_g(hi_x)} xlo xhi", f"{_g(lo_y)} {_g(hi_y)} ylo yhi",
            "-0.5 0.5 zlo zhi", "", "Atoms # hybrid", ""]
    for i in range(n):
        # id type x y z diameter density molecule-ID (density is replaced by set ... mass)
        data.append(f"{i + 1} {typ[i] + 1} {_g(x[i])} {_g(y[i])} 0.0 {_g(2 * r[i])} 1.0 "
                    f"{1 if typ[i] == 0 else 0}")
    data += ["", "Velocities", ""]
    data += [f"{i + 1} {_g(vx[i])} {_g(vy[i])} 0.0 0.0 0.0 0.0" for i in range(n)]
    data += ["", "Bonds", ""]
    data += [f"{b + 1} {bt} {i + 1} {j + 1}" for b, (bt, i, j) in enumerate(blist)]
    with open(os.path.join(folder, "data.cell"), "w") as fh:
        fh.write("\n".join(data) + "\n")

    def reff(a, b):
        return a * b / (a + b)

    kpair = {(1, 1): pk["k_membrane"], (1, 2): pk["kmp"], (2, 2): pk["k_cytoplasm"]}
    rad = {1: radius_of[0], 2: radius_of[1]}
    lines = [
        "units lj", "dimension 2", "boundary f f p", "atom_style hybrid sphere bond",
        "atom_modify map array", "newton on", "comm_modify vel yes",
        "read_data data.cell", "",
    ]
    for t in (1, 2):
        m = pk["density"] * math.pi * rad[t] * rad[t]
        lines.append(f"set type {t} mass {_g(m)}")
    lines += ["group memb type 1", "group cyto type 2", ""]
    if contact == "granular":
        lines.append("pair_style granular")
        for (a, b), k in kpair.items():
            kn = k * reff(rad[a], rad[b])
            lines.append(f"pair_coeff {a} {b} hooke {_g(kn)} {_g(pk['dashpot'])} damping "
                         "velocity tangential linear_nohistory 0.0 0.0")
    elif contact == "hybrid":
        # one gran/hooke per type pair: its kn = k_pair Reff, its gamman = dashpot / meff
        # (gran/hooke damps by meff gamman v_n, and each type pair has one reduced mass)
        subs = []
        for (a, b), k in kpair.items():
            ma = pk["density"] * math.pi * rad[a] ** 2
            mb = pk["density"] * math.pi * rad[b] ** 2
            meff = ma * mb / (ma + mb)
            subs.append(f"gran/hooke {_g(k * reff(rad[a], rad[b]))} NULL "
                        f"{_g(pk['dashpot'] / meff)} NULL 0.0 0")
        lines.append("pair_style hybrid " + " ".join(subs))
        for n_sub, (a, b) in enumerate(kpair, 1):
            lines.append(f"pair_coeff {a} {b} gran/hooke {n_sub}")
    else:
        raise ValueError(f"contact: 'hybrid' or 'granular', not {contact!r}")
    lines += ["bond_style harmonic"]
    for (kb, r0), bt in btypes.items():
        lines.append(f"bond_coeff {bt} {_g(kb)} {_g(r0)}")
    lines += ["special_bonds lj/coul 1.0 1.0 1.0", "",
              f"neighbor {_g(skin)} bin", "neigh_modify delay 0 every 1 check yes", "",
              f"timestep {_g(pk['dt'])}",
              f"variable plate equal {_g(pk['plate_y0'])}-{_g(pk['plate_speed'])}*"
              f"({_g(t0)}+elaplong*{_g(pk['dt'])})",
              "fix integrate all nve", f"fix drag all viscous {_g(pk['drag'])}"]
    for t, g in ((1, "memb"), (2, "cyto")):
        eps = pk["k_wall"] * rad[t] / 2.0
        lines.append(f"fix wall_{g} {g} wall/harmonic ylo {_g(pk['wall_y'])} {_g(eps)} 1.0 "
                     f"{_g(rad[t])} yhi v_plate {_g(eps)} 1.0 {_g(rad[t])} units box")
    lines += ["fix flat all enforce2d", "thermo 0", "thermo_style custom step atoms",
              f"run {int(n_steps)}"]
    if dump:
        lines.append('write_dump all custom final.txt id x y vx vy modify sort id '
                     'format float %.17g')
    path = os.path.join(folder, "in.cell")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return path, ext


def _run(folder, ranks=1, timeout=600):
    info = lammps_info()
    if not info:
        raise RuntimeError("LAMMPS not found (set LAMMPS_VENV, see benchmarks/_lammps_peer.py)")
    _, _, env = _find()
    cmd = [info["lmp"], "-in", "in.cell", "-log", "log.lammps", "-screen", "none", "-nocite"]
    if ranks > 1:
        if not info["mpirun"]:
            raise RuntimeError("no mpirun for LAMMPS found")
        cmd = [info["mpirun"], "-np", str(int(ranks))] + cmd
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, env=env,
                         timeout=timeout)
    log = ""
    if os.path.exists(os.path.join(folder, "log.lammps")):
        with open(os.path.join(folder, "log.lammps")) as fh:
            log = fh.read()
    if out.returncode != 0:
        tail = (log + out.stdout + out.stderr)[-2000:]
        raise RuntimeError(f"LAMMPS failed (rc {out.returncode}):\n{tail}")
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", log)
    if not m:
        raise RuntimeError(f"no Loop time in the LAMMPS log:\n{log[-2000:]}")
    nb = re.search(r"Neighbor list builds\s*=\s*(\d+)", log)
    cpu = re.search(r"([0-9.]+)% CPU use", log)
    return {"loop_s": float(m.group(1)), "procs": int(m.group(2)), "steps": int(m.group(3)),
            "neighbor_builds": int(nb.group(1)) if nb else None,
            # LAMMPS's "% CPU use": CPU seconds per loop second, averaged over the ranks
            "cpu_use": float(cpu.group(1)) / 100 if cpu else None, "log": log}


def _read_dump(path, n):
    with open(path) as fh:
        lines = fh.read().splitlines()
    k = next(i for i, s in enumerate(lines) if s.startswith("ITEM: ATOMS"))
    arr = np.array([[float(v) for v in s.split()] for s in lines[k + 1:k + 1 + n]])
    order = np.argsort(arr[:, 0])
    return arr[order, 1], arr[order, 2], arr[order, 3], arr[order, 4]


def lammps_trajectory(state, pk, n_steps, skin, ranks=1, contact="hybrid"):
    """``(x, y, info)``: positions after ``n_steps`` of LAMMPS from ``state``; ``info`` has the
    loop time, the neighbour builds and ``min_bond_extension`` (at the start and at the end:
    positive means every bond stretched, where the harmonic bond equals the engine's law)."""
    with tempfile.TemporaryDirectory(prefix="jaxseep-lmp-") as folder:
        _, ext0 = write_inputs(folder, state, pk, n_steps, skin, dump=True, contact=contact)
        res = _run(folder, ranks=ranks)
        x, y, vx, vy = _read_dump(os.path.join(folder, "final.txt"), len(state.radius))
    partner = np.asarray(state.bond_partner)
    rest = np.asarray(state.bond_rest, float)
    nb = partner.shape[0]
    ext1 = float(np.min(np.hypot(x[partner] - x[:nb, None], y[partner] - y[:nb, None]) - rest))
    res.pop("log")
    res["min_bond_extension"] = [float(ext0), ext1]
    return x, y, res


class Timer:
    """Repeated timed runs of ``n_steps`` with ``ranks`` MPI ranks, the inputs written once;
    ``__call__`` runs once and returns the loop seconds (LAMMPS's ``Loop time``)."""

    def __init__(self, state, pk, n_steps, skin, ranks=1, contact="hybrid"):
        self.folder = tempfile.mkdtemp(prefix="jaxseep-lmp-")
        write_inputs(self.folder, state, pk, n_steps, skin, dump=False, contact=contact)
        self.ranks = ranks
        self.n_steps = n_steps
        self.last = None

    def __call__(self) -> float:
        self.last = _run(self.folder, ranks=self.ranks)
        self.last.pop("log")
        return self.last["loop_s"]

    def close(self):
        shutil.rmtree(self.folder, ignore_errors=True)


def lammps_steps_per_s(state, pk, n_steps, skin, ranks=1, repeats=5, contact="hybrid"):
    """``{"steps_per_s_best", "steps_per_s_median", ...}`` of LAMMPS on this system."""
    timer = Timer(state, pk, n_steps, skin, ranks=ranks, contact=contact)
    try:
        ts = [timer() for _ in range(repeats)]
    finally:
        timer.close()
    return {"steps_per_s_best": n_steps / min(ts),
            "steps_per_s_median": n_steps / statistics.median(ts),
            "neighbor_builds": timer.last["neighbor_builds"], "ranks": ranks}
