"""Test-suite configuration: Hypothesis profiles.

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
"""

from __future__ import annotations

import os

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
