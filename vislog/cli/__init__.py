"""The ``vislog`` command line: a thin typer layer; heavy modules are imported lazily."""
