"""The grid of a campaign: conditions (``--noise-px`` x ``--set`` values), runs, hashes, chunks.

A *condition* is one combination of the varied values; a *run* is a condition and a seed. Each
run is fully described by a small JSON-able :class:`RunSpec` (scenario keys, seed, options), so a
job on any worker computes the same flight, and its :attr:`RunSpec.run_hash` identifies a stored
result on resume.

``--set`` syntax: ``KEY=V1|V2|...`` (one or more values, ``|``-separated), several pairs per
option separated by commas outside brackets (``--set 'approach_s=2|4,descent_rate_mps=0.3'``: quoted, ``|`` is the shell's pipe), and
the option may be repeated. Each value is a TOML value (``0.4``, ``7``, ``[0.3, 0.2, -0.5]``,
``true``); a bare word that is not TOML is a string (``observer=vision|kalman``). Keys are the
scenario keys (:data:`vislog.sim.scenario.SCENARIO_KEYS`, as in a scenario file, except ``seed``
and ``noise_px``, which have their own options) and the ``vislog simulate`` options
:data:`RUN_OPTIONS` (``observer``, ``feature_dropout``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from vislog.errors import UsageError
from vislog.sim.scenario import SCENARIO_KEYS

#: ``--set`` keys that are ``vislog simulate`` options rather than scenario keys, and defaults.
RUN_OPTIONS: dict[str, Any] = {"observer": "vision", "feature_dropout": 0.0}
OBSERVERS = ("vision", "truth", "imu", "kalman")
#: Largest number of runs in one campaign (a typo guard: ``--seeds 0-1000000``).
MAX_RUNS = 1_000_000


def parse_seeds(text: str) -> list[int]:
    """``"A-B"`` (inclusive), ``"K"`` or a comma list of those, as sorted unique seeds >= 0."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
            else:
                a = b = int(part)
        except ValueError:
            raise UsageError(
                f"--seeds {text!r}: expected A-B, K or a comma list, e.g. 0-99"
            ) from None
        if a < 0 or b < a:
            raise UsageError(f"--seeds {text!r}: need 0 <= A <= B, e.g. 0-99")
        if b - a + len(seeds) >= MAX_RUNS:
            raise UsageError(f"--seeds {text!r}: more than {MAX_RUNS} seeds")
        seeds.update(range(a, b + 1))
    return sorted(seeds)


def parse_noise(text: str | None) -> list[float] | None:
    """``--noise-px 1,2,4`` as finite values >= 0 in the given order (``None``: not varied)."""
    if text is None:
        return None
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise UsageError(f"--noise-px {text!r}: expected numbers, e.g. 1,2,4") from None
    if not values or any(not math.isfinite(v) or v < 0 for v in values):
        raise UsageError(f"--noise-px {text!r}: expected finite numbers >= 0, e.g. 1,2,4")
    return list(dict.fromkeys(values))


def _split_outside_brackets(text: str, sep: str) -> list[str]:
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += (ch == "[") - (ch == "]")
        if ch == sep and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return parts


def _value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_sets(options: Sequence[str]) -> dict[str, list[Any]]:
    """The ``--set`` options as ``{key: [values...]}`` in the order given (see module doc)."""
    out: dict[str, list[Any]] = {}
    allowed = [k for k in SCENARIO_KEYS if k not in ("seed", "noise_px")] + list(RUN_OPTIONS)
    for opt in options:
        for pair in _split_outside_brackets(opt, ","):
            key, eq, rest = pair.partition("=")
            key = key.strip()
            if not eq or not key or not rest.strip():
                raise UsageError(
                    f"--set {pair!r}: expected KEY=VALUE[|VALUE...], e.g. 'approach_s=2|4'"
                )
            if key in ("seed", "noise_px"):
                raise UsageError(f"--set {key}: use --{'seeds' if key == 'seed' else 'noise-px'}")
            if key not in allowed:
                raise UsageError(f"--set {key}: unknown key; allowed: {', '.join(allowed)}")
            if key in out:
                raise UsageError(f"--set {key}: given twice; list its values as {key}=V1|V2")
            values: list[Any] = []
            for text in _split_outside_brackets(rest, "|"):
                v = _value(text.strip())
                if v not in values:
                    values.append(v)
            out[key] = values
    for v in out.get("observer", []):
        if v not in OBSERVERS:
            raise UsageError(f"--set observer={v}: expected one of {', '.join(OBSERVERS)}")
    for v in out.get("feature_dropout", []):
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v < 1.0:
            raise UsageError(f"--set feature_dropout={v}: expected a number in [0, 1)")
    return out


def _canonical(obj: Any) -> Any:
    """JSON-stable form (lists for tuples, floats for ints where the key is a float key)."""
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    return obj


@dataclass(frozen=True)
class Condition:
    """One combination of varied values (``noise_px`` first, then the ``--set`` keys).

    ``values`` maps each column name to its value (``noise_px`` is ``None`` when not varied:
    the scenario's own value).
    """

    index: int
    values: dict[str, Any]

    def label(self) -> str:
        """Short text such as ``noise_px=2, approach_s=4`` (``base`` when nothing varies)."""
        items = [f"{k}={format_value(v)}" for k, v in self.values.items() if v is not None]
        return ", ".join(items) or "base"


@dataclass(frozen=True)
class RunSpec:
    """Everything a job needs to fly one run (small, JSON-able; shipped to the workers).

    ``scenario`` holds scenario TOML keys (the file's, then the condition's ``--set`` keys);
    ``seed`` is the scenario seed (``vislog simulate --seed``), from which the simulator spawns
    its independent noise streams through :class:`numpy.random.SeedSequence`.
    """

    condition: int
    seed: int
    noise_px: float | None
    scenario: dict[str, Any]
    observer: str = "vision"
    feature_dropout: float = 0.0
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def run_hash(self) -> str:
        """SHA-256 (hex, 16 chars) of every input of the flight and the vislog version."""
        from vislog import __version__

        payload = {
            "version": __version__,
            "seed": self.seed,
            "noise_px": self.noise_px,
            "scenario": _canonical(self.scenario),
            "observer": self.observer,
            "feature_dropout": self.feature_dropout,
        }
        text = json.dumps(payload, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def format_value(v: Any) -> str:
    """A parameter value as it goes into the CSV files (``repr`` of floats round-trips)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list | tuple):
        return json.dumps(list(v))
    return str(v)


def conditions(noise: list[float] | None, sets: dict[str, list[Any]]) -> list[Condition]:
    """The product of the ``--noise-px`` values and the ``--set`` values, noise outermost."""
    names = ["noise_px", *sets]
    axes: list[list[Any]] = [noise if noise is not None else [None], *sets.values()]
    return [
        Condition(i, dict(zip(names, combo, strict=True)))
        for i, combo in enumerate(itertools.product(*axes))
    ]


def run_specs(
    conds: list[Condition], seeds: list[int], base: Mapping[str, Any] | None
) -> list[RunSpec]:
    """Every run, condition-major then by seed: the order of ``runs.csv``."""
    specs = []
    for c in conds:
        scenario = dict(base or {})
        opts = dict(RUN_OPTIONS)
        params = {k: v for k, v in c.values.items() if k != "noise_px"}
        for k, v in params.items():
            if k in RUN_OPTIONS:
                opts[k] = v
            else:
                scenario[k] = v
        for s in seeds:
            specs.append(
                RunSpec(
                    condition=c.index,
                    seed=s,
                    noise_px=c.values["noise_px"],
                    scenario=scenario,
                    observer=str(opts["observer"]),
                    feature_dropout=float(opts["feature_dropout"]),
                    params=params,
                )
            )
    return specs


def default_chunk_size(n_runs: int, n_workers: int) -> int:
    """Runs per job: one job per worker, 1..40.

    A job flies its static-pad runs as one ensemble (:mod:`vislog.campaign.jobs`), which
    loads the compiled RK4 once for all of them and so costs less per run the more runs it holds (``docs/performance.md`` sections 3 and 8:
    about 23x real time per CPU second for 10 Fig. 4 landings, 27x for 20, 29x for 40), so
    the runs are split evenly over the workers; a dead worker loses at most 40 runs, and
    rerunning the command resumes from the stored chunks.
    """
    return max(1, min(40, math.ceil(n_runs / max(1, n_workers))))


def chunks(specs: list[RunSpec], size: int) -> list[list[RunSpec]]:
    """Consecutive runs of one condition, at most ``size`` each (``size`` >= 1)."""
    out: list[list[RunSpec]] = []
    for _, group in itertools.groupby(specs, key=lambda s: s.condition):
        runs = list(group)
        out.extend(runs[i : i + size] for i in range(0, len(runs), size))
    return out
