"""The API reference (docs/cli.md, "The API reference") is generated from the docstrings by
pdoc; building it here keeps it from rotting: every public name of every package is in it."""

import importlib
import re

import pytest

MODULES = ("jaxseep", "jaxseep.analytic", "jaxseep.dem", "jaxseep.cell", "jaxseep.sweep",
           "jaxseep.calibrate", "jaxseep.contact")


@pytest.fixture(scope="module")
def api_docs(tmp_path_factory):
    import pdoc  # in the test extra
    out = tmp_path_factory.mktemp("api")
    pdoc.pdoc("jaxseep", output_directory=out)  # the package and every public submodule
    return out


@pytest.mark.parametrize("name", MODULES)
def test_every_public_name_of_each_package_is_in_the_api_reference(api_docs, name):
    page = api_docs.joinpath(*name.split(".")).with_suffix(".html")
    assert page.is_file(), f"pdoc wrote no page for {name}"
    html = page.read_text()
    module = importlib.import_module(name)
    anchors = set(re.findall(r'id="([^"]+)"', html))
    submodules = set(re.findall(r'href="[^"]*?([A-Za-z_0-9]+)\.html"', html))
    missing = [n for n in module.__all__
               if n not in anchors and n not in submodules and n != "__version__"]
    assert not missing, f"{name}: not in the API reference: {missing}"


def test_the_api_reference_carries_the_docstrings(api_docs):
    html = api_docs.joinpath("jaxseep", "analytic.html").read_text()
    from jaxseep import analytic

    first_line = analytic.max_seepage.__doc__.strip().splitlines()[0]
    words = re.findall(r"[A-Za-z]{4,}", first_line)[:4]
    assert words and all(w in html for w in words)
