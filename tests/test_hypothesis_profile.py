"""tests/conftest.py loads the documented Hypothesis profile for the environment."""

from __future__ import annotations

import os

from hypothesis import settings


def test_profile_follows_the_environment() -> None:
    explicit = os.environ.get("HYPOTHESIS_PROFILE", "").strip()
    ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    want = explicit or ("ci" if ci else "dev")
    assert settings.default == settings.get_profile(want)
    if want == "ci":
        assert settings.default.derandomize and settings.default.database is None
        assert settings.default.print_blob and settings.default.max_examples == 100
