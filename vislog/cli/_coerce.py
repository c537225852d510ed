"""Parameter coercion without pydantic for the plain options (flags, strings, numbers, paths).

typer (0.2x) coerces every parameter of the invoked command, given or not, ``--help`` included,
through a pydantic ``TypeAdapter`` built when the command runs: importing pydantic and building
the adapters costs about 0.1 s CPU in every ``vislog`` process, a fifteenth of a whole
``vislog simulate``. For the values a user types most (a decimal integer or number, a string, a
path) and for absent options the result is known without pydantic, so :func:`install` gives
those parameters a coercer that returns it directly and hands every other value to typer's own
adapter, built only then: an unusual spelling (``1_000``, `` 2``, ``1.0`` for an integer), a
value out of the option's ``min``/``max``, a value that is not a string, or one that typer
rejects. The results are typer's (compared with its adapters on valid and invalid values in
``tests/cli/test_cli_coerce.py``), and so are the error messages, which only the adapter
produces. List, tuple, choice and file parameters keep typer's coercion.

Depends on typer's parameter objects (``_runtime_param``, ``type_descriptor``); with a typer
that lacks them :func:`install` changes nothing.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

__all__ = ["install", "plain_coercer"]

#: Decimal integers in ASCII (``int()`` alone would accept ``1_0``, spaces and other digits).
_INT = re.compile(r"[+-]?[0-9]{1,18}")
#: Decimal numbers in ASCII with an optional exponent (``float()`` alone would accept
#: ``inf``, ``nan``, ``1_0`` and spaces, which go to typer's adapter).
_FLOAT = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]{1,3})?")


class _Plain:
    """A typer runtime parameter (its ``coerce(value, param, ctx)``) for one plain annotation;
    ``fallback()`` is typer's own, built on first use."""

    __slots__ = ("_fallback", "descriptor", "kind")

    def __init__(self, kind: type, descriptor: Any) -> None:
        self.kind = kind
        self.descriptor = descriptor
        self._fallback: Any = None

    def fallback(self) -> Any:
        if self._fallback is None:
            from typer._coercion import build_runtime_param

            self._fallback = build_runtime_param(self.descriptor)
        return self._fallback

    def coerce(self, value: Any, param: Any, ctx: Any) -> Any:
        if value is None:  # typer's RuntimeParam.coerce: no value, no validation
            return None
        if type(value) is str and self.kind is not bool:
            try:
                out = self._from_str(value, param, ctx)
            except Exception:  # typer's adapter decides, and words the error
                out = None
            if out is not None:
                return out
        elif type(value) is self.kind and self.kind is not Path and self._in_range(value):
            return value
        return self.fallback().coerce(value, param=param, ctx=ctx)

    def _from_str(self, text: str, param: Any, ctx: Any) -> Any:
        """The coerced value, or None where typer's adapter must decide."""
        kind = self.kind
        if kind is str:
            return text
        if kind is int:
            return int(text) if _INT.fullmatch(text) and self._in_range(int(text)) else None
        if kind is float:
            if _FLOAT.fullmatch(text) is None:
                return None
            x = float(text)
            return x if self._in_range(x) else None
        from typer._param_types import coerce_cli_path

        # pydantic's Path from a string is Path(text); typer's checks (exists, file_okay,
        # dir_okay, resolve_path, ...) then run as in its adapter.
        info = self.descriptor.parameter_info
        return coerce_cli_path(Path(text), info, path_type=Path, param=param, ctx=ctx)

    def _in_range(self, x: Any) -> bool:
        info = self.descriptor.parameter_info
        if isinstance(x, float) and math.isnan(x):
            return False
        lo, hi = info.min, info.max
        return (lo is None or x >= lo) and (hi is None or x <= hi)


def plain_coercer(param: Any) -> _Plain | None:
    """The pydantic-free coercer of one typer parameter, or None where typer's own must run:
    anything but a single ``bool``, ``str``, ``int``, ``float`` or ``pathlib.Path`` value
    without a custom parser, choices, file opening or clamping."""
    d = getattr(param, "type_descriptor", None)
    if d is None or not hasattr(param, "_runtime_param"):
        return None
    info = d.parameter_info
    kind = d.annotation
    if kind not in (bool, str, int, float, Path) or d.validation_annotation is not kind:
        return None
    if d.file_annotation is not None or getattr(param, "nargs", 1) != 1:
        return None
    if getattr(param, "multiple", False) or getattr(info, "parser", None) is not None:
        return None
    if getattr(info, "click_type", None) is not None or getattr(info, "clamp", False):
        return None
    if kind is Path and getattr(info, "path_type", None) not in (None, Path):
        return None
    try:
        if d.choices is not None:
            return None
    except Exception:
        return None
    return _Plain(kind, d)


def install(command: Any) -> None:
    """Give every plain parameter of ``command`` and its subcommands a pydantic-free coercer
    (:func:`plain_coercer`); the others keep typer's. The ``--help`` option, which click makes
    for each context, gets one when the command's context is created (its context class)."""
    for param in getattr(command, "params", ()):
        _cover(param)
    base = getattr(command, "context_class", None)
    if isinstance(base, type):
        command.context_class = _context_class(base)
    for sub in getattr(command, "commands", {}).values():
        install(sub)


def _cover(param: Any) -> None:
    """Give ``param`` its pydantic-free coercer when it has none yet and qualifies."""
    if param is not None and getattr(param, "_runtime_param", "absent") is None:
        fast = plain_coercer(param)
        if fast is not None:
            param._runtime_param = fast


_CONTEXTS: dict[type, type] = {}


def _context_class(base: Any) -> Any:
    """``base`` (a click context class) whose contexts cover their command's ``--help`` option
    (:meth:`get_help_option` makes and caches it; parsing then finds the same object)."""
    if getattr(base, "_vislog_plain", False):
        return base
    if base not in _CONTEXTS:

        def __init__(self: Any, command: Any, *args: Any, **kwargs: Any) -> None:
            base.__init__(self, command, *args, **kwargs)
            get = getattr(command, "get_help_option", None)
            if get is not None:
                _cover(get(self))

        _CONTEXTS[base] = type(
            base.__name__, (base,), {"__init__": __init__, "_vislog_plain": True}
        )
    return _CONTEXTS[base]
