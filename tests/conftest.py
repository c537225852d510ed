"""Test-suite configuration: Hypothesis profiles, and one worker per module-fixture module.

Two profiles are registered, and one is loaded before any test module is imported:

- ``ci``: derandomized (the examples follow from each test's code alone, so a red CI run fails
  the same way on every machine and every rerun), no deadline (shared CI runners are slow),
  ``max_examples=100`` where a test does not set its own, no example database, and
  ``print_blob=True`` (a failure prints the ``@reproduce_failure`` line to paste).
- ``dev``: Hypothesis' defaults (random examples, which explore further between runs), no deadline.

``ci`` is loaded when the environment variable ``CI`` is set to anything but ``""``, ``0``,
``false`` or ``no`` (CI services set ``CI=true``; ``.ci/run`` does too), ``dev`` otherwise;
``HYPOTHESIS_PROFILE=ci`` or ``=dev`` chooses explicitly and wins over ``CI``. A test's own
``@settings(max_examples=...)`` overrides the profile's example count, not its derandomization.

With ``-n auto`` (pytest-xdist, ``--dist loadgroup`` in ``pyproject.toml``) the tests of a module
that defines a module-scoped fixture (a rendered descent, a simulated landing, a deck flight) run
on one worker, so that fixture is built once, not once per worker that draws one of its tests;
every other test is distributed one by one (``pytest_collection_modifyitems`` below marks each
such test ``xdist_group(<module>)``).
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=100,
    database=None,
    print_blob=True,
)
settings.register_profile("dev", deadline=None)


def _profile() -> str:
    explicit = os.environ.get("HYPOTHESIS_PROFILE", "").strip()
    if explicit:
        return explicit
    ci = os.environ.get("CI", "").strip().lower()
    return "ci" if ci not in ("", "0", "false", "no") else "dev"


settings.load_profile(_profile())


def _module_fixture_modules(items: list[pytest.Item]) -> set[str]:
    """Node ids of the modules that define a module-scoped fixture one of their tests uses."""
    out: set[str] = set()
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        module = item.nodeid.split("::", 1)[0]
        for defs in info.name2fixturedefs.values():
            if any(d.scope == "module" and d.baseid == module for d in defs):
                out.add(module)
                break
    return out


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group the tests of each module-fixture module on one xdist worker, and hand those groups
    and the ``slow`` tests out first (module docstring)."""
    grouped = _module_fixture_modules(items)
    for item in items:
        module = item.nodeid.split("::", 1)[0]
        if module in grouped:
            item.add_marker(pytest.mark.xdist_group(module))
    # Longest first: the workers then finish together on the many short tests, instead of one
    # of them starting a 60 s group while the other has nothing left (a stable sort: within
    # each class the collection order stays).
    items.sort(
        key=lambda it: (
            0 if it.get_closest_marker("xdist_group") or it.get_closest_marker("slow") else 1
        )
    )
