"""jaxseep benchmark suites: ``python -m benchmarks [--quick] [--only NAME]``.

Each suite is a module ``benchmarks/<name>.py`` exposing ``run(quick: bool) -> dict``; the
registry ``SUITES`` in :mod:`benchmarks.__main__` lists them in run order. A suite writes its
JSON (and PNG) to ``benchmarks/results/<name>.json`` with :func:`benchmarks._common.write_json`,
which adds the machine description. Not part of the installed package.
"""
