"""Factor names: what a campaign can vary, and how one row's values become the run's keywords.

A factor is named by a dotted path:

- ``box.<field>`` — the true box (:class:`~hydrus_pivot.BoxParams`: ``mass`` kg, ``length``,
  ``width``, ``height`` m, ``mu``, ``grasp_from_end`` m);
- ``believed.<field>`` — the box the planner and controller believe (``box_model`` of the pivot
  mission): the true box with these fields changed; ``believed.pivot_offset`` (m) is the pivot
  experiment's ``believed_pivot_offset`` argument, where it has one;
- ``robot.n_links`` and ``robot.end_effectors`` — the HYDRUS preset
  (:meth:`RobotParams.hydrus`); any other ``robot.<field>`` replaces that field of it;
- ``push.force`` (N, a number along ``push.direction``, default world +y, or a 3-vector),
  ``push.start`` (s, default 10) and ``push.duration`` (s, default 2): one scripted push on
  ``push.body`` (default ``"box"``);
- ``fault.kind``, ``fault.severity`` (``mild``, ``realistic``, ``severe``) and ``fault.onset``
  (``hover``, ``early_pivot``, ``late_pivot`` or s): one injected fault
  (:func:`hydrus_pivot.faults.fault_spec`); any other ``fault.<field>`` replaces that
  setting of the severity (``fault.rotor``, ``fault.efficiency``, ``fault.duration``, …);
- ``sim.<field>``, ``flight.<field>``, ``mission.<field>`` — any field of
  :class:`SimParams`, :class:`FlightParams` or :class:`MissionParams`, nested fields by further
  dots (``flight.lqi.z``, ``mission.admittance_params.stiffness``);
- any other keyword of the experiment's ``run`` (``downwash_gain``, ``noise``,
  ``compensation``, ``admittance``, ``squeeze_safety``, ``payload_mass``, ...), by its name.

:func:`build_kwargs` turns the fixed overrides and one row's factor values into the keywords
of ``run``, validating every parameter object on the way; it runs in the parent before any row
(so a bad name or value is an error naming the factor before anything runs) and again in the
worker.
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from .. import _core
from ..errors import HydrusError, InvalidParamsError
from ..faults import fault_spec

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "build_kwargs",
    "experiment_function",
    "experiment_name",
    "known_factors",
]

#: The registered experiments a campaign spec may name (modules of
#: :mod:`hydrus_pivot.experiments`, each with a ``run``). A spec is data: any other function
#: runs only when given from Python (``CampaignSpec(experiment=fn)``) or when its module is
#: allowed explicitly (``CampaignSpec.allow_import``, ``hydrus-pivot sweep --allow-import``).
EXPERIMENTS = ("pivot", "compensation", "admittance", "hover", "lift", "cooperative", "robust")

#: What a campaign runs: a registered experiment's name, ``"module:function"`` (with its module
#: allowed) or a function (taking keywords and a ``seed``, returning a ``RunResult`` or a dict
#: of metrics).
Experiment = str | Callable[..., Any]

#: ``run`` keywords that factors reach through a prefix, never by their own name.
_STRUCTURED = {
    "robot",
    "box",
    "box_model",
    "sim",
    "flight",
    "mission",
    "disturbances",
    "faults",
    "seed",
    "spawn",
}

#: Parameter fields an experiment sets from one of its own keywords (which would silently win
#: over a factor): the factor is that keyword instead. None: the experiment sets the field
#: itself (e.g. per mode), so it cannot be a factor.
_SHADOWED: dict[str, dict[str, str | None]] = {
    "pivot": {
        "sim.downwash_gain": "downwash_gain",
        "sim.noise": "noise",
        "flight.compensation": "compensation",
        "mission.admittance": "admittance",
    },
    "compensation": {"flight.compensation": None},
}

#: The experiments whose default flight parameters are ``FlightParams.contact()`` (the others
#: fly the lab's free-flight defaults); ``flight.*`` factors change fields of that default.
_CONTACT_FLIGHT = ("pivot", "admittance")

#: Defaults of a push (``push.*``) that names only its force.
PUSH_DEFAULTS: dict[str, Any] = {"start": 10.0, "duration": 2.0, "direction": [0.0, 1.0, 0.0]}
_PUSH_FIELDS = ("force", "start", "duration", "direction", "body")

#: The ``run`` keyword the ``believed.pivot_offset`` factor maps to.
PIVOT_OFFSET_KEYWORD = "believed_pivot_offset"


def experiment_function(
    experiment: Experiment, allow_import: Sequence[str] = ()
) -> Callable[..., Any]:
    """The function a campaign runs for ``experiment``: a registered experiment's ``run``, the
    function itself, or ``"module:function"`` when ``module`` is in ``allow_import``.

    Nothing named by text is imported unless it is a registered experiment or its module is
    allowed: a spec file is data and never runs code of its own choosing.

    Raises:
        InvalidParamsError: Naming ``experiment`` when it is none of these, or names a module
            that is not allowed (the message says how to allow it).
    """
    if callable(experiment):
        return experiment
    allowed = ", ".join(f'"{e}"' for e in EXPERIMENTS)
    if not isinstance(experiment, str):
        raise InvalidParamsError(
            f"invalid `experiment` = {experiment!r}: one of {allowed} or a function"
        )
    if experiment in EXPERIMENTS:
        module = importlib.import_module(f"hydrus_pivot.experiments.{experiment}")
        fn: Callable[..., Any] = module.run
        return fn
    if ":" in experiment:
        mod, _, name = experiment.partition(":")
        if mod not in allow_import:
            raise InvalidParamsError(
                f"invalid `experiment` = {experiment!r}: a campaign spec names one of the "
                f"registered experiments ({allowed}); to run a function of your own, pass it "
                f"from Python (CampaignSpec(experiment=fn)) or allow its module explicitly "
                f"(CampaignSpec(allow_import=({mod!r},)), hydrus-pivot sweep --allow-import {mod})"
            )
        try:
            found: object = getattr(importlib.import_module(mod), name)
        except (ImportError, AttributeError) as e:
            raise InvalidParamsError(f"invalid `experiment` = {experiment!r}: {e}") from None
        if callable(found):
            return found
        raise InvalidParamsError(f"invalid `experiment` = {experiment!r}: not a function")
    raise InvalidParamsError(
        f"invalid `experiment` = {experiment!r}: one of {allowed} or 'module:function' with "
        "its module allowed"
    )


def experiment_name(experiment: Experiment) -> str:
    """How ``experiment`` is written in a spec: its registered name, or ``module:function``."""
    if callable(experiment):
        return f"{experiment.__module__}:{experiment.__qualname__}"
    return experiment


def _keywords(fn: Callable[..., Any]) -> dict[str, inspect.Parameter]:
    return {
        name: p
        for name, p in inspect.signature(fn).parameters.items()
        if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    }


def known_factors(experiment: Experiment) -> list[str]:
    """The factor names (or prefixes, ending in ``.``) an experiment takes, for messages."""
    kw = _keywords(experiment_function(experiment))
    names = [k for k in kw if k not in _STRUCTURED]
    prefixes = [
        p for p, key in (("robot.", "robot"), ("sim.", "sim"), ("flight.", "flight")) if key in kw
    ]
    if "box" in kw:
        prefixes.append("box.")
    if "box_model" in kw:
        prefixes.append("believed.")
    if "mission" in kw:
        prefixes.append("mission.")
    if "disturbances" in kw:
        prefixes.append("push.")
    if "faults" in kw:
        prefixes.append("fault.")
    return prefixes + names


def _factor_error(name: str, value: Any, why: str) -> InvalidParamsError:
    return InvalidParamsError(f"invalid factor `{name}` = {value!r}: {why}")


def _nest(path: list[str], value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {path[-1]: value}
    for key in reversed(path[:-1]):
        out = {key: out}
    return out


def _merge(into: dict[str, Any], new: Mapping[str, Any]) -> None:
    for k, v in new.items():
        if isinstance(v, Mapping) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = dict(v) if isinstance(v, Mapping) else v


def _check_plain(name: str, value: Any, param: inspect.Parameter) -> Any:
    """A plain keyword's value, checked against its default's type (bool, int, float)."""
    default = param.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise _factor_error(name, value, "must be true or false")
        return value
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _factor_error(name, value, "must be a number")
        if not math.isfinite(value):
            raise _factor_error(name, value, "must be finite")
        if isinstance(default, int) and not isinstance(value, int):
            if not float(value).is_integer():
                raise _factor_error(name, value, "must be an integer")
            return int(value)
        return value
    return value


def build_kwargs(experiment: Experiment, values: Mapping[str, Any]) -> dict[str, Any]:
    """The keywords of the experiment's ``run`` for the factor values ``values`` (fixed
    overrides and one row's factors together; the run seed is added by the caller as ``seed``).

    Every parameter object is built here, so a bad value fails now.

    Raises:
        InvalidParamsError: Naming the factor and its value for an unknown name, a wrong type or
            a value out of range.
    """
    fn = experiment_function(experiment)
    kw = _keywords(fn)
    groups: dict[str, dict[str, Any]] = {
        "box": {},
        "believed": {},
        "robot": {},
        "sim": {},
        "flight": {},
        "mission": {},
        "push": {},
        "fault": {},
    }
    plain: dict[str, Any] = {}
    shadowed = _SHADOWED.get(experiment, {}) if isinstance(experiment, str) else {}
    values = {shadowed.get(name) or name: value for name, value in values.items()}
    for name, value in values.items():
        if name in shadowed or name == "sim.seed":
            why = (
                "the run seed derives from the campaign seed and the row (set `seed` and "
                "`replicates` of the campaign)"
                if name == "sim.seed"
                else f"the {experiment} experiment sets it itself"
            )
            raise _factor_error(name, value, why)
        head, _, rest = name.partition(".")
        if rest and head in groups:
            needs = {"believed": "box_model", "push": "disturbances", "fault": "faults"}.get(
                head, head
            )
            if needs not in kw:
                raise _factor_error(name, value, f"the {experiment} experiment takes no `{needs}`")
            if head == "believed" and rest == "pivot_offset":
                if PIVOT_OFFSET_KEYWORD not in kw:
                    raise _factor_error(
                        name,
                        value,
                        f"this version of the {experiment} experiment has no "
                        f"`{PIVOT_OFFSET_KEYWORD}` argument",
                    )
                plain[PIVOT_OFFSET_KEYWORD] = _check_plain(name, value, kw[PIVOT_OFFSET_KEYWORD])
                continue
            if head == "push" and rest not in _PUSH_FIELDS:
                raise _factor_error(name, value, f"a push has {', '.join(_PUSH_FIELDS)}")
            _merge(groups[head], _nest(rest.split("."), value))
        elif name in kw and name not in _STRUCTURED:
            plain[name] = _check_plain(name, value, kw[name])
        else:
            known = ", ".join(known_factors(experiment))
            raise _factor_error(
                name, value, f"unknown factor of {experiment_name(experiment)} (known: {known})"
            )
    for name, field in (("downwash_gain", "downwash_gain"),):
        if name in plain and name in shadowed.values():
            try:
                _core.SimParams(**{field: plain[name]})
            except HydrusError as e:
                raise _factor_error(name, plain[name], str(e)) from None
    out: dict[str, Any] = dict(plain)
    names = {head: [n for n in values if n.startswith(head + ".")] for head in groups}

    def build(head: str, make: Callable[[], Any]) -> Any:
        try:
            return make()
        except HydrusError as e:
            listed = ", ".join(f"`{n}` = {values[n]!r}" for n in names[head])
            raise InvalidParamsError(f"invalid factor {listed}: {e}") from None
        except (TypeError, ValueError) as e:
            listed = ", ".join(f"`{n}` = {values[n]!r}" for n in names[head])
            raise InvalidParamsError(f"invalid factor {listed}: {e}") from None

    if groups["robot"]:
        r = dict(groups["robot"])
        n_links, ee = r.pop("n_links", None), r.pop("end_effectors", None)
        if n_links is not None and (isinstance(n_links, bool) or not isinstance(n_links, int)):
            raise _factor_error("robot.n_links", n_links, "must be an integer")
        if ee is not None and not isinstance(ee, bool):
            raise _factor_error("robot.end_effectors", ee, "must be true or false")
        out["robot"] = build("robot", lambda: _core.RobotParams.hydrus(n_links, ee).replace(**r))
    box = None
    if groups["box"] or groups["believed"]:
        box = build("box", lambda: _core.BoxParams.paper().replace(**groups["box"]))
        if "box" in kw:
            out["box"] = box
    if groups["believed"]:
        assert box is not None
        out["box_model"] = build("believed", lambda: box.replace(**groups["believed"]))
    if groups["sim"]:
        out["sim"] = build("sim", lambda: _core.SimParams(**groups["sim"]))
    if groups["flight"]:
        contact = experiment in _CONTACT_FLIGHT
        base = _core.FlightParams.contact() if contact else _core.FlightParams()
        out["flight"] = build("flight", lambda: base.replace(**groups["flight"]))
    if groups["mission"]:
        build("mission", lambda: _core.MissionParams(**groups["mission"]))
        out["mission"] = groups["mission"]
    if groups["push"]:
        out["disturbances"] = [build("push", lambda: _push(groups["push"]))]
    if groups["fault"]:
        f = groups["fault"]
        if "kind" not in f:
            raise _factor_error("fault", f, "a fault needs `fault.kind`")
        out["faults"] = [build("fault", lambda: fault_spec(**f))]
    return out


def _push(p: dict[str, Any]) -> dict[str, Any]:
    """One scripted push (``Sim.add_disturbance`` keywords) from the ``push.*`` values."""
    if "force" not in p:
        raise InvalidParamsError("a push needs `push.force`")
    q = {**PUSH_DEFAULTS, **p}
    for key in ("start", "duration"):
        v = q[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InvalidParamsError(f"`push.{key}` must be a finite number >= 0, s")
    force = q["force"]
    if isinstance(force, (int, float)) and not isinstance(force, bool):
        direction = [float(x) for x in q["direction"]]
        norm = math.sqrt(sum(x * x for x in direction))
        if len(direction) != 3 or not norm > 0 or not math.isfinite(norm):
            raise InvalidParamsError("`push.direction` must be a non-zero 3-vector")
        vector = [float(force) * x / norm for x in direction]
    else:
        vector = [float(x) for x in force]
        if len(vector) != 3:
            raise InvalidParamsError("`push.force` must be a number or a 3-vector, N")
    if not all(math.isfinite(x) for x in vector):
        raise InvalidParamsError("`push.force` must be finite")
    return {
        "body": q.get("body", "box"),
        "force": vector,
        "start": float(q["start"]),
        "end": float(q["start"]) + float(q["duration"]),
    }
