"""pytest configuration at the repository root: the doctests of ``vislog/`` are collected too.

``vislog/__main__.py`` runs the CLI when imported, so the doctest collector must not import it.
"""

collect_ignore = ["vislog/__main__.py"]
