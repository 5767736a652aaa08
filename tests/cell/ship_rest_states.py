"""Write the rest states the package ships (``python -m tests.cell.ship_rest_states``): one
relaxation of each default cell (seeds :data:`jaxseep.cell.DEFAULT_SEEDS`) at kmp/kmm 0.0762
under the default protocol, the rest that ``jaxseep advise --cell SEED`` reads (docs/theory.md
§7), into ``jaxseep/data/rest-<key>.npz`` (:func:`jaxseep.cell.predict.rest_key`). Rerun it
whenever a shipped cell or the relaxation changes; ``tests/cell/test_predict.py`` checks the
files against a fresh relaxation."""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

from jaxseep import cell  # noqa: E402
from jaxseep.cell import _predict  # noqa: E402
from jaxseep.cell import predict as P  # noqa: E402

REST_RATIO = 0.0762


def main():
    for seed in cell.DEFAULT_SEEDS:
        c = cell.load_cell(seed)
        key = P.rest_key(c, REST_RATIO)
        path = cell.store.data_dir() / _predict._rest_name(key)
        P.save_rest(path, P.rest_state(c, REST_RATIO, cache=False), key)
        print(f"seed {seed}: {path.name}")


if __name__ == "__main__":
    main()
