"""The campaign spec: the experiment, fixed overrides, factors, replicates and the campaign seed.

A spec is written as TOML or built in Python; both give a :class:`CampaignSpec`::

    name = "mass-mu"
    experiment = "pivot"      # or another registered experiment (factors.EXPERIMENTS)
    seed = 0                  # the campaign seed
    replicates = 3            # runs per factor combination (factor column `replicate`)

    [fixed]                   # the same for every row
    "mission.hover_time" = 1.0

    [grid]                    # crossed with each other
    "box.mass" = [0.6, 0.8, 1.0]
    "box.mu" = { start = 0.3, stop = 1.0, num = 8 }    # evenly spaced, both ends included

    [draws]                   # random draws, crossed with the grid
    samples = 20
    method = "lhs"            # "random" (independent) or "lhs" (Latin hypercube)
    "believed.length" = { uniform = [1.0, 1.2] }     # low, high
    downwash_gain = { normal = [1.0, 0.1] }           # mean, standard deviation

Factor names are those of :mod:`hydrus_pivot.campaign.factors`; nested tables
(``[grid.box] mass = [...]``) are the same as dotted keys.

Each row gets a run seed from the campaign seed and a canonical encoding of the row's factor
values (:func:`run_seed`), so adding a factor level leaves every other row, and its result,
unchanged.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidParamsError
from .factors import EXPERIMENTS, Experiment, build_kwargs, experiment_function, experiment_name

__all__ = ["CampaignSpec", "Draw", "Row", "canonical", "run_seed"]

#: The sampling methods of ``[draws]``.
METHODS = ("random", "lhs")
#: The distributions of a draw and the meaning of their two numbers.
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
#: The factor column holding the replicate index (0, 1, ... ``replicates - 1``).
REPLICATE = "replicate"
_RANGE_KEYS = {"start", "stop", "num", "step"}
#: What a campaign name may hold (it names folders and recording ids).
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@dataclass(frozen=True)
class Draw:
    """A randomly drawn factor.

    Attributes:
        dist: ``"uniform"`` (``a`` low, ``b`` high) or ``"normal"`` (``a`` mean, ``b`` standard
            deviation), in the factor's unit.
        a: Low or mean.
        b: High or standard deviation.
    """

    dist: str
    a: float
    b: float


@dataclass(frozen=True)
class Row:
    """One run of a campaign.

    Attributes:
        index: Position in the campaign (grid order, then draw sample, then replicate).
        row_id: 12 hex digits of the SHA-256 of the canonical factor values: the row's key
            in ``results.parquet`` and across ``--resume``.
        factors: The row's factor values (grid and draws) and its ``replicate``.
        run_seed: The seed the run is flown with (:func:`run_seed`).
    """

    index: int
    row_id: str
    factors: dict[str, Any]
    run_seed: int


def _norm(value: Any) -> Any:
    """Numbers as floats (``1`` and ``1.0`` are the same level), recursively; bools, text kept."""
    if isinstance(value, bool) or isinstance(value, str):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_norm(v) for v in value]
    return value


def canonical(factors: Mapping[str, Any]) -> str:
    """The canonical encoding of a row's factor values: sorted keys, numbers as float reprs."""
    return json.dumps({k: _norm(v) for k, v in sorted(factors.items())}, separators=(",", ":"))


def run_seed(campaign_seed: int, factors: Mapping[str, Any]) -> int:
    """The row's run seed: numpy's ``SeedSequence`` over the campaign seed and the SHA-256 of
    :func:`canonical` (stable across processes, machines and Python versions, unlike
    ``hash()``), as a 32-bit unsigned integer."""
    digest = hashlib.sha256(canonical(factors).encode()).digest()
    words = np.frombuffer(digest, dtype="<u4").tolist()
    state = np.random.SeedSequence([int(campaign_seed), *words]).generate_state(1, np.uint32)
    return int(state[0])


def _flatten(table: Mapping[str, Any], prefix: str = "", *, leaf: Any = None) -> dict[str, Any]:
    """Nested tables as dotted keys; ``leaf(dict)`` says whether a dict is a value itself."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and not (leaf is not None and leaf(value)):
            out.update(_flatten(value, f"{name}.", leaf=leaf))
        else:
            out[name] = value
    return out


def _int_field(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise InvalidParamsError(f"invalid `{name}` = {value!r}: must be an integer >= {lo}")
    return int(value)


def _levels(name: str, value: Any) -> list[Any]:
    """A grid factor's levels: a list, or ``{start, stop, num}`` / ``{start, stop, step}``."""
    if isinstance(value, Mapping):
        extra = set(value) - _RANGE_KEYS
        if extra or "start" not in value or "stop" not in value:
            raise InvalidParamsError(
                f"invalid grid `{name}` = {dict(value)!r}: a range is {{start, stop, num}} or "
                "{start, stop, step}"
            )
        start, stop = value["start"], value["stop"]
        for key in ("start", "stop", "num", "step"):
            v = value.get(key)
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            ):
                raise InvalidParamsError(f"invalid grid `{name}`: `{key}` = {v!r} is no number")
        if "num" in value:
            num = _int_field(f"{name}.num", value["num"], 1)
            grid = np.linspace(start, stop, num)
        elif "step" in value and value["step"] > 0 and stop >= start:
            n = math.floor((stop - start) / value["step"] + 1e-9) + 1
            grid = start + value["step"] * np.arange(n)
        else:
            raise InvalidParamsError(
                f"invalid grid `{name}` = {dict(value)!r}: needs num >= 1, or step > 0 and "
                "stop >= start"
            )
        # Rounded to 12 significant digits: 0.30000000000000004 is the level 0.3.
        return [float(f"{x:.12g}") for x in grid]
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidParamsError(
            f"invalid grid `{name}` = {value!r}: must be a list of levels or a range"
        )
    levels = list(value)
    if not levels:
        raise InvalidParamsError(f"invalid grid `{name}` = []: an empty grid has no rows")
    if len({canonical({"v": v}) for v in levels}) != len(levels):
        raise InvalidParamsError(f"invalid grid `{name}` = {levels!r}: a level is repeated")
    return levels


def _draw(name: str, value: Any) -> Draw:
    if isinstance(value, Draw):
        return value
    if not isinstance(value, Mapping) or len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
        raise InvalidParamsError(
            f"invalid draw `{name}` = {value!r}: must be {{uniform = [low, high]}} or "
            "{normal = [mean, std]}"
        )
    dist, ab = next(iter(value.items()))
    ok = (
        isinstance(ab, Sequence)
        and len(ab) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in ab)
        and all(math.isfinite(x) for x in ab)
    )
    if not ok:
        a, b = DISTRIBUTIONS[dist]
        raise InvalidParamsError(f"invalid draw `{name}` = {value!r}: needs [{a}, {b}], finite")
    d = Draw(dist, float(ab[0]), float(ab[1]))
    if d.b <= (d.a if dist == "uniform" else 0.0):
        why = "high must exceed low" if dist == "uniform" else "std must be > 0"
        raise InvalidParamsError(f"invalid draw `{name}` = {value!r}: {why}")
    return d


@dataclass(frozen=True)
class CampaignSpec:
    """A campaign: what to run, over which factors, how often, with which seed.

    Attributes:
        experiment: A registered experiment (:data:`~hydrus_pivot.campaign.factors.EXPERIMENTS`:
            ``"pivot"``, ``"compensation"``, ...), a function (taking keywords and a ``seed``,
            returning a :class:`~hydrus_pivot.result.RunResult` or a dict of metrics; it must be
            importable by the worker processes: defined at a module's top level), or
            ``"module:function"`` with ``module`` in ``allow_import``. A spec file names only
            registered experiments unless its module is allowed.
        fixed: Factor values shared by every row (factor names as in the grid).
        grid: Grid factors, name -> levels, crossed (the first name varies slowest).
        draws: Randomly drawn factors, name -> :class:`Draw` (or ``{uniform = [lo, hi]}``).
        samples: Number of draws (crossed with the grid); needed when ``draws`` is set.
        method: ``"random"`` (independent draws) or ``"lhs"`` (a Latin hypercube: each factor's
            range cut in ``samples`` equally likely strata, each used once).
        replicates: Runs per factor combination, the ``replicate`` column 0..n-1.
        seed: The campaign seed (the draws and every run seed derive from it).
        name: A label (folder names, titles).
        allow_import: Modules whose functions ``experiment`` may name as
            ``"module:function"``: the caller's explicit trust (``--allow-import``), not part of
            the spec's data (never written to ``spec.toml``).
    """

    experiment: Experiment = "pivot"
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    draws: dict[str, Draw] = field(default_factory=dict)
    samples: int = 0
    method: str = "random"
    replicates: int = 1
    seed: int = 0
    name: str = "campaign"
    allow_import: tuple[str, ...] = ()

    # --- construction --------------------------------------------------------------------

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], allow_import: Sequence[str] = ()) -> CampaignSpec:
        """From the TOML layout (nested tables or dotted keys); checks the layout, not the
        values (:meth:`rows` does). ``allow_import`` is :attr:`allow_import`.

        Raises:
            InvalidParamsError: For unknown keys, an empty spec (no factor and no replicates,
                which would run one default row) or a malformed grid, draw or range.
        """
        if not d:
            raise InvalidParamsError(
                "invalid campaign spec: it is empty; name the `experiment` and its factors "
                "([fixed], [grid], [draws]) or `replicates`"
            )
        known = {"experiment", "fixed", "grid", "draws", "replicates", "seed", "name"}
        extra = sorted(set(d) - known)
        if extra:
            raise InvalidParamsError(
                f"invalid campaign key `{extra[0]}`: known are {', '.join(sorted(known))}"
            )
        for key in ("fixed", "grid", "draws"):
            if key in d and not isinstance(d[key], Mapping):
                raise InvalidParamsError(f"invalid `{key}` = {d[key]!r}: must be a table")
        fixed = _flatten(d.get("fixed", {}))
        grid = {
            k: _levels(k, v)
            for k, v in _flatten(d.get("grid", {}), leaf=lambda t: set(t) <= _RANGE_KEYS).items()
        }
        raw_draws = dict(d.get("draws", {}))
        samples = raw_draws.pop("samples", 0)
        method = raw_draws.pop("method", "random")
        draws = {
            k: _draw(k, v)
            for k, v in _flatten(raw_draws, leaf=lambda t: set(t) <= set(DISTRIBUTIONS)).items()
        }
        experiment = d.get("experiment", "pivot")
        name = d.get("name", "campaign")
        for key, value in (("experiment", experiment), ("name", name), ("draws.method", method)):
            if not isinstance(value, str):
                raise InvalidParamsError(f"invalid `{key}` = {value!r}: must be text")
        return cls(
            experiment=experiment,
            fixed=fixed,
            grid=grid,
            draws=draws,
            samples=_int_field("draws.samples", samples, 0),
            method=method,
            replicates=_int_field("replicates", d.get("replicates", 1), 1),
            seed=_int_field("seed", d.get("seed", 0), 0),
            name=name,
            allow_import=tuple(allow_import),
        )

    @classmethod
    def from_toml_str(cls, text: str, allow_import: Sequence[str] = ()) -> CampaignSpec:
        """From TOML text (:meth:`from_dict`).

        Raises:
            InvalidParamsError: For TOML that does not parse (with the line) or a bad layout.
        """
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise InvalidParamsError(f"invalid campaign spec: {e}") from None
        return cls.from_dict(data, allow_import)

    @classmethod
    def from_toml(cls, path: str | Path, allow_import: Sequence[str] = ()) -> CampaignSpec:
        """From a TOML file (:meth:`from_dict`).

        Raises:
            InvalidParamsError: Naming ``path`` when it cannot be read or holds a bad spec.
        """
        try:
            text = Path(path).read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise InvalidParamsError(f"cannot read the campaign spec {path}: {e}") from None
        try:
            return cls.from_toml_str(text, allow_import)
        except InvalidParamsError as e:
            raise InvalidParamsError(f"{path}: {e}") from None

    # --- output --------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The resolved spec in the TOML layout (grid ranges as explicit levels)."""
        draws: dict[str, Any] = {}
        if self.draws or self.samples:
            draws = {"samples": self.samples, "method": self.method}
            draws.update({k: {d.dist: [d.a, d.b]} for k, d in self.draws.items()})
        return {
            "name": self.name,
            "experiment": experiment_name(self.experiment),
            "seed": self.seed,
            "replicates": self.replicates,
            "fixed": dict(self.fixed),
            "grid": {k: list(v) for k, v in self.grid.items()},
            "draws": draws,
        }

    def to_toml(self) -> str:
        """TOML text that :meth:`from_toml_str` reads back into an equal spec."""
        d = self.to_dict()
        lines = [f"{k} = {_toml_value(d[k])}" for k in ("name", "experiment", "seed", "replicates")]
        for table in ("fixed", "grid", "draws"):
            lines += ["", f"[{table}]"]
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d[table].items()]
        return "\n".join(lines) + "\n"

    # --- rows ----------------------------------------------------------------------------

    @property
    def factor_names(self) -> list[str]:
        """The factor columns of the results: grid, then draws, then ``replicate``."""
        return [*self.grid, *self.draws, REPLICATE]

    def _draw_values(self) -> list[dict[str, float]]:
        if not self.draws:
            return [{}]
        n = self.samples
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x64726177]))  # "draw"
        columns: dict[str, Any] = {}
        for name, d in self.draws.items():
            if self.method == "lhs":
                u = (rng.permutation(n) + rng.random(n)) / n
            else:
                u = rng.random(n)
            if d.dist == "uniform":
                x = d.a + (d.b - d.a) * u
            else:
                from statistics import NormalDist

                dist = NormalDist(d.a, d.b)
                x = np.array([dist.inv_cdf(min(max(v, 1e-12), 1 - 1e-12)) for v in u])
            columns[name] = x
        return [{k: float(v[i]) for k, v in columns.items()} for i in range(n)]

    def runnable(self) -> Experiment:
        """What the rows run: a registered experiment's name, or the function (also for an
        allowed ``"module:function"``, imported here, in the process that trusts it).

        Raises:
            InvalidParamsError: For an experiment that is neither registered nor allowed.
        """
        if isinstance(self.experiment, str) and self.experiment in EXPERIMENTS:
            return self.experiment
        return experiment_function(self.experiment, self.allow_import)

    def check(self) -> None:
        """Checks the layout: the experiment, the method, a factor given twice, draws without
        samples (values are checked by :meth:`rows`).

        Raises:
            InvalidParamsError: Naming the field or factor.
        """
        self.runnable()
        if self.method not in METHODS:
            raise InvalidParamsError(
                f'invalid `draws.method` = {self.method!r}: must be "random" or "lhs"'
            )
        if self.draws and self.samples < 1:
            raise InvalidParamsError(
                f"invalid `draws.samples` = {self.samples}: draws need samples >= 1"
            )
        if not _NAME.fullmatch(self.name):
            raise InvalidParamsError(
                f"invalid `name` = {self.name!r}: letters, digits, '_', '-' and '.' only (it "
                "names folders and recordings)"
            )
        seen: dict[str, str] = {}
        for where, names in (("fixed", self.fixed), ("grid", self.grid), ("draws", self.draws)):
            for name in names:
                if name in seen:
                    raise InvalidParamsError(
                        f"invalid factor `{name}`: given in both [{seen[name]}] and [{where}]"
                    )
                if name == REPLICATE or name == "seed":
                    raise InvalidParamsError(
                        f"invalid factor `{name}`: the run seed derives from the campaign seed "
                        "and the row; set `replicates` and `seed` instead"
                    )
                seen[name] = where
        for name, levels in self.grid.items():
            if not levels:
                raise InvalidParamsError(f"invalid grid `{name}` = []: an empty grid has no rows")

    def rows(self) -> list[Row]:
        """Every row, each checked: its run keywords are built (:func:`build_kwargs`), so a bad
        name or value fails here, before anything runs.

        Raises:
            InvalidParamsError: Naming the factor and the value.
        """
        self.check()
        rows: list[Row] = []
        grid_rows = itertools.product(*self.grid.values()) if self.grid else [()]
        draws = self._draw_values()
        checked: set[str] = set()
        for levels in grid_rows:
            for drawn in draws:
                values = {**dict(zip(self.grid, levels, strict=True)), **drawn}
                key = canonical(values)
                if key not in checked:
                    build_kwargs(self.runnable(), {**self.fixed, **values})
                    checked.add(key)
                for rep in range(self.replicates):
                    factors = {**values, REPLICATE: rep}
                    row_id = hashlib.sha256(canonical(factors).encode()).hexdigest()[:12]
                    seed = run_seed(self.seed, factors)
                    rows.append(Row(len(rows), row_id, factors, seed))
        return rows


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise InvalidParamsError(f"invalid value {value!r}: TOML holds finite numbers only")
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Mapping):
        return (
            "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
        )
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise InvalidParamsError(f"invalid value {value!r}: not representable in TOML")
