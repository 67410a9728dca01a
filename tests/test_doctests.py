"""Every public module's docstring example runs (modules open with an example)."""

import doctest
import importlib
import pkgutil

import pytest

import penwalk

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(penwalk.__path__, "penwalk.")
    # The Blender add-on imports bpy, which the main test venv does not have.
    if m.name != "penwalk.__main__"
    and (not m.name.startswith("penwalk.blender_addon.") or m.name.endswith(".parse"))
)


@pytest.mark.parametrize("name", MODULES)
def test_module_doctest(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} doctest failures in {name}"


def test_public_modules_have_examples():
    """Public modules (no leading underscore, not CLI verbs) open with a runnable example."""
    missing = []
    for name in MODULES:
        leaf = name.rsplit(".", 1)[-1]
        if leaf.startswith("_") or ".cli." in name or name.endswith(".cli") or ".blender_addon" in name:
            continue
        module = importlib.import_module(name)
        if ">>>" not in (module.__doc__ or ""):
            missing.append(name)
    assert not missing, f"public modules without a docstring example: {missing}"
