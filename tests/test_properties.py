"""Property tests over the public API: every call returns a valid result or raises one of the
project's errors, and an ``InvalidParamsError`` names the field.

Inputs are both valid and invalid: values near the defaults, NaN, ±inf, negative, huge, ints
where floats are expected, numpy scalars and arrays, and wrong types (str, None, lists of the
wrong length, dicts where numbers belong). Any other exception type fails the test; sizes are
kept small so that nothing can hang. Every call under test goes through :func:`call`, which
counts it; :func:`test_zz_at_least_ten_thousand_calls` checks the total at the end.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import hydrus_pivot as hp
from conftest import PARAM_CLASSES

CALLS = {"n": 0}
"""Calls made to the API under test in this session (checked by the last test)."""

MIN_CALLS = 10_000


FIELD_IN_BACKTICKS = re.compile(r"`([^`]+)`")

# A fast profile for the many cheap calls; the slower APIs set their own example counts.
FAST = settings(
    max_examples=300,
    deadline=2000,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


def call(fn: Callable[..., Any], *args: Any, fields: tuple[str, ...] = (), **kw: Any) -> Any:
    """Calls ``fn``; returns its result, or the project's error it raised.

    Any exception that is not a :class:`hydrus_pivot.HydrusError` propagates (and fails the
    test). An :class:`InvalidParamsError` must name one of ``fields`` when they are given, else
    some field in backticks.
    """
    CALLS["n"] += 1
    try:
        return fn(*args, **kw)
    except hp.InvalidParamsError as e:
        msg = str(e)
        if fields:
            assert any(f in msg for f in fields), f"none of {fields} in {msg!r}"
        else:
            assert FIELD_IN_BACKTICKS.search(msg), f"no field named in {msg!r}"
        return e
    except hp.HydrusError as e:
        return e


def failed(r: Any) -> bool:
    return isinstance(r, hp.HydrusError)


def refused(fn: Callable[..., Any], *args: Any, field: str, **kw: Any) -> None:
    """Asserts that ``fn(*args, **kw)`` raises an ``InvalidParamsError`` naming ``field``."""
    r = call(fn, *args, **kw)
    assert isinstance(r, hp.InvalidParamsError), f"accepted: {r!r}"
    assert f"`{field}`" in str(r), str(r)


def all_finite(x: Any) -> bool:
    """Whether every number in a nested structure of dicts, lists and arrays is finite."""
    if isinstance(x, dict):
        return all(all_finite(v) for v in x.values())
    if isinstance(x, list | tuple):
        return all(all_finite(v) for v in x)
    if isinstance(x, np.ndarray):
        return x.dtype.kind not in "fc" or bool(np.isfinite(x).all())
    if isinstance(x, float):
        return math.isfinite(x)
    return True


# --- value strategies --------------------------------------------------------------------------

FINITE_SPECIALS = [
    0.0,
    -0.0,
    -1.0,
    5e-324,
    1e-300,
    1e-9,
    1e9,
    1e300,
    -1e300,
    1.7976931348623157e308,
]
SPECIAL_FLOATS = st.sampled_from([*FINITE_SPECIALS, math.nan, math.inf, -math.inf])
# Joint angles: every special value, the largest float included (two joints near it used to
# overflow the summed yaw and hang the model; angles beyond ±2π are now refused).
ANGLE_SPECIALS = st.sampled_from([*FINITE_SPECIALS, math.nan, math.inf, -math.inf])
JUNK_FLOATS = st.one_of(st.floats(-1e300, 1e300), st.sampled_from([math.nan, math.inf]))


def floats_like(x: float) -> st.SearchStrategy[Any]:
    """Floats near ``x`` (scaled, shifted), special values, ints and numpy scalars."""
    scale = abs(x) if x != 0 else 1.0
    near = st.floats(-3.0, 3.0).map(lambda f: x + f * scale)
    plain = st.one_of(near, near, SPECIAL_FLOATS, st.floats(), st.integers(-1000, 1000))
    return st.one_of(
        plain,
        plain.map(np.float64),
        near.map(np.float32),
        st.integers(-100, 100).map(np.int32),
        st.integers(-(2**80), 2**80),
    )


JUNK = st.one_of(
    st.none(),
    st.text(max_size=4),
    st.binary(max_size=3),
    st.booleans(),
    st.just(1j),
    st.just(object()),
    st.lists(JUNK_FLOATS, max_size=4),
    st.dictionaries(st.text(max_size=3), st.floats(), max_size=2),
    hnp.arrays(np.float64, st.integers(0, 3), elements=st.floats(-10, 10)),
)


#: Strategies built by :func:`values_like`, by the value's repr, type and depth: a strategy is
#: built once per template, not once per example (hypothesis re-validates every new one).
_STRATEGIES: dict[tuple[str, str, int], st.SearchStrategy[Any]] = {}


def values_like(v: Any, depth: int = 0) -> st.SearchStrategy[Any]:
    """Values of the kind of ``v`` (valid and invalid), or junk of another type."""
    key = (repr(v), type(v).__name__, depth)
    if key not in _STRATEGIES:
        _STRATEGIES[key] = _values_like(v, depth)
    return _STRATEGIES[key]


def _values_like(v: Any, depth: int) -> st.SearchStrategy[Any]:
    if isinstance(v, bool):
        good: st.SearchStrategy[Any] = st.one_of(st.booleans(), st.just(np.bool_(True)))
    elif isinstance(v, int):
        good = st.one_of(
            st.integers(-5, 2 * v + 10), st.integers(-(2**70), 2**70), floats_like(float(v))
        )
    elif isinstance(v, float):
        good = floats_like(v)
    elif isinstance(v, str):
        good = st.one_of(st.just(v), st.text(max_size=6))
    elif isinstance(v, list) and v and depth < 3:
        same_len = st.tuples(*[values_like(x, depth + 1) for x in v]).map(list)
        resized = st.lists(values_like(v[0], depth + 1), max_size=len(v) + 2)
        good = st.one_of(same_len, same_len, resized)
        if all(isinstance(x, float) for x in v):
            good = st.one_of(good, same_len.map(lambda xs: np.array(xs, dtype=object)))
            good = st.one_of(good, st.just(np.array(v)), st.just(np.array(v, dtype=np.float32)))
    elif isinstance(v, dict) and depth < 3:
        good = st.fixed_dictionaries(
            {}, optional={k: values_like(x, depth + 1) for k, x in v.items()}
        )
    else:
        good = st.nothing()
    return st.one_of(good, good, good, JUNK)


EYE3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
TEMPLATES: dict[str, Any] = {
    # Fields that default to None: what a value of them looks like.
    "impedance": {"stiffness": EYE3, "damping": EYE3},
    "admittance": hp.MissionParams().to_dict()["admittance_params"],
}


def defaults(cls: Any) -> dict[str, Any]:
    d: dict[str, Any] = cls().to_dict()
    return d


@st.composite
def any_changes_for(draw: st.DrawFn, cls: Any) -> dict[str, Any]:
    """A dict of field changes for ``cls``: one to three fields, valid or not."""
    base = defaults(cls)
    names = draw(st.lists(st.sampled_from(sorted(base)), min_size=1, max_size=3, unique=True))
    out = {}
    for name in names:
        template = base[name] if base[name] is not None else TEMPLATES.get(name)
        out[name] = draw(values_like(template)) if template is not None else draw(JUNK)
    return out


@st.composite
def changes_for(draw: st.DrawFn, cls: Any) -> dict[str, Any]:
    """Changes for ``cls`` (:func:`any_changes_for`), empty impedance matrices included."""
    changes = draw(any_changes_for(cls))
    return changes


def check_only_named_changed(before: Any, after: Any, changes: dict[str, Any]) -> None:
    """Every field not in ``changes`` is equal; a named dict merged into a dict recurses."""
    assert set(after) == set(before)
    for k, old in before.items():
        if k not in changes:
            assert after[k] == old, k
            continue
        new = changes[k]
        if isinstance(new, dict) and isinstance(old, dict) and isinstance(after[k], dict):
            check_only_named_changed(old, after[k], new)
        elif isinstance(new, float) and not isinstance(new, bool):
            assert after[k] == new, k


def check_valid_params(cls: Any, p: Any) -> None:
    """A valid parameter object: finite, and it round-trips through dicts and TOML."""
    assert isinstance(p, cls)
    d = p.to_dict()
    assert all_finite(d), d
    assert call(cls.from_dict, d) == p
    assert call(cls.from_toml_str, p.to_toml()) == p


# --- parameter classes -------------------------------------------------------------------------


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
@FAST
@given(data=st.data())
def test_params_constructor_and_replace(cls: Any, data: st.DataObject) -> None:
    changes = data.draw(changes_for(cls))
    fields = tuple(changes)
    base = cls()
    built = call(cls, fields=fields, **changes)
    replaced = call(base.replace, fields=fields, **changes)
    # The constructor is the defaults with the fields replaced: the same answer either way.
    assert failed(built) == failed(replaced), (built, replaced)
    if failed(built):
        return
    assert built == replaced
    check_valid_params(cls, built)
    check_only_named_changed(base.to_dict(), built.to_dict(), changes)


PRESETS: list[tuple[str, Callable[[], Any]]] = [
    ("hexa_bare", lambda: hp.RobotParams.hydrus(6, end_effectors=False)),
    ("quad", hp.RobotParams.hydrus),
    ("contact", hp.FlightParams.contact),
    ("paper_box", hp.BoxParams.paper),
    ("interaction", lambda: hp.InteractionParams(**TEMPLATES)),
]


@pytest.mark.parametrize(("name", "preset"), PRESETS, ids=[n for n, _ in PRESETS])
@settings(FAST, max_examples=200)
@given(data=st.data())
def test_replace_changes_only_what_it_names(
    name: str, preset: Callable[[], Any], data: st.DataObject
) -> None:
    base = preset()
    cls = type(base)
    before = base.to_dict()
    changes = data.draw(changes_for(cls))
    r = call(base.replace, fields=tuple(changes), **changes)
    if failed(r):
        assert base.to_dict() == before  # immutable: a refused replace leaves it as it was
        return
    check_valid_params(cls, r)
    check_only_named_changed(before, r.to_dict(), changes)


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
@settings(FAST, max_examples=60)
@given(name=st.text(min_size=1, max_size=8), value=st.one_of(st.floats(), JUNK))
def test_params_unknown_field_is_named(cls: Any, name: str, value: Any) -> None:
    assume(name not in defaults(cls))
    r = call(cls, fields=(name,), **{name: value})
    assert isinstance(r, hp.InvalidParamsError)


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
@settings(FAST, max_examples=150)
@given(data=st.data())
def test_params_from_dict(cls: Any, data: st.DataObject) -> None:
    d = defaults(cls)
    changes = data.draw(changes_for(cls))
    drop = data.draw(st.lists(st.sampled_from(sorted(d)), max_size=2))
    d.update(changes)
    for k in drop:
        d.pop(k, None)
    r = call(cls.from_dict, d, fields=(*changes, *drop))
    if not failed(r):
        check_valid_params(cls, r)


@settings(FAST, max_examples=100)
@given(
    n_links=st.one_of(st.integers(3, 12), st.integers(-5, 3)),
    end_effectors=st.booleans(),
)
def test_robot_preset(n_links: int, end_effectors: bool) -> None:
    r = call(hp.RobotParams.hydrus, n_links, end_effectors, fields=("n_links",))
    if n_links < 3:
        assert isinstance(r, hp.InvalidParamsError)
        return
    check_valid_params(hp.RobotParams, r)
    assert r.n_links == n_links
    assert r.has_end_effectors == end_effectors


def test_robot_preset_negative_links() -> None:
    refused(hp.RobotParams.hydrus, -1, field="n_links")


def test_robot_preset_wrong_type() -> None:
    refused(hp.RobotParams.hydrus, 4.0, field="n_links")


def test_interaction_empty_impedance() -> None:
    empty = {"stiffness": [], "damping": []}
    refused(hp.InteractionParams, impedance=empty, field="impedance.stiffness")


# --- TOML loaders ------------------------------------------------------------------------------

TOML_VALUES = st.sampled_from(
    [
        "nan",
        "inf",
        "-inf",
        "1e400",
        "-1e400",
        "0",
        "-0.0",
        "1",
        "-1",
        "1e-320",
        "99999999999999999999",
        "0x10",
        "'x'",
        '"1.0"',
        "true",
        "[]",
        "[1, 2]",
        "[1.0, 'a', 3]",
        "[[1.0]]",
        "{a = 1}",
        "{}",
        "1979-05-27",
        "07:32:00",
        "",
        "=",
        "[",
        '"\\u0000"',
    ]
)


@st.composite
def toml_texts(draw: st.DrawFn, cls: Any) -> str:
    """A default TOML document with some lines' values replaced, lines dropped or added."""
    lines = cls().to_toml().splitlines() or [""]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["value", "drop", "dup", "junk", "key"]))
        line = lines[i]
        if op == "value" and "=" in line:
            lines[i] = line.split("=", 1)[0] + "= " + draw(TOML_VALUES)
        elif op == "drop":
            lines.pop(i)
        elif op == "dup":
            lines.insert(i, line)
        elif op == "junk":
            lines.insert(i, draw(st.text(max_size=12)))
        else:
            lines.insert(i, draw(st.from_regex(r"[a-z_]{1,8}", fullmatch=True)) + " = 1.0")
        if not lines:
            lines = [""]
    return "\n".join(lines)


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
@settings(FAST, max_examples=250)
@given(data=st.data())
def test_from_toml_str(cls: Any, data: st.DataObject) -> None:
    text = data.draw(st.one_of(toml_texts(cls), toml_texts(cls), st.text(max_size=40)))
    r = call(cls.from_toml_str, text)
    if not failed(r):
        check_valid_params(cls, r)


# InteractionParams' defaults are empty TOML (both parts None): no line to drop.
@pytest.mark.parametrize(
    "cls", [c for c in PARAM_CLASSES if c is not hp.InteractionParams], ids=lambda c: c.__name__
)
@settings(FAST, max_examples=60)
@given(data=st.data())
def test_toml_missing_keys_take_their_defaults(cls: Any, data: st.DataObject) -> None:
    """The defaults' TOML with one line dropped loads as the defaults, or is refused."""
    lines = cls().to_toml().splitlines()
    keyed = [i for i, line in enumerate(lines) if "=" in line]
    assume(keyed)
    i = data.draw(st.sampled_from(keyed))
    text = "\n".join(lines[:i] + lines[i + 1 :])
    r = call(cls.from_toml_str, text)
    if not failed(r):
        assert r == cls(), lines[i]


def test_mission_toml_admittance_nan() -> None:
    r = call(hp.MissionParams.from_toml_str, "[admittance_params]\nft_time_constant = nan\n")
    assert isinstance(r, hp.InvalidParamsError)


def test_mission_toml_admittance_partial_table() -> None:
    text = "[admittance_params]\nmax_speed = 0.4\n"
    r = call(hp.MissionParams.from_toml_str, text)
    assert r == hp.MissionParams(admittance_params={"max_speed": 0.4})


@settings(FAST, max_examples=60)
@given(text=st.one_of(toml_texts(hp.BoxParams), st.text(max_size=20)), exists=st.just(True))
def test_from_toml_file(text: str, exists: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "box.toml"
        if exists:
            path.write_text(text, encoding="utf-8")
        r = call(hp.BoxParams.from_toml, path)
        if not exists:
            assert isinstance(r, hp.InvalidParamsError)
            assert "box.toml" in str(r)
        elif not failed(r):
            assert r == hp.BoxParams.from_toml_str(text)


def test_from_toml_missing_file() -> None:
    # A missing file is the OSError Python's own open raises, naming the file (documented
    # exception to "project errors only": it is the caller's file system, not a bad value).
    with tempfile.TemporaryDirectory() as tmp:
        with pytest.raises(FileNotFoundError, match=r"missing\.toml"):
            hp.BoxParams.from_toml(Path(tmp) / "missing.toml")


def test_from_toml_str_not_a_string() -> None:
    refused(hp.BoxParams.from_toml_str, 5, field="text")


def test_from_toml_str_lone_surrogate() -> None:
    refused(hp.BoxParams.from_toml_str, "length = '\ud800'", field="text")


# --- RobotModel --------------------------------------------------------------------------------

MODELS = {
    "quad": hp.RobotModel(hp.RobotParams.hydrus()),
    "quad_bare": hp.RobotModel(hp.RobotParams.hydrus(end_effectors=False)),
    "hexa": hp.RobotModel(hp.RobotParams.hydrus(6)),
}
REASON_KINDS = {"joint limit", "self-collision", "singular allocation", "thrust out of limits"}


def joint_vectors(nj: int, bound: float = 1e6) -> st.SearchStrategy[Any]:
    """Joint vectors: mostly the right length and finite, sometimes not."""
    angle = st.one_of(st.floats(-3.2, 3.2), st.floats(-bound, bound))
    good = st.lists(angle, min_size=nj, max_size=nj)
    bad = st.one_of(
        st.lists(st.one_of(angle, ANGLE_SPECIALS), min_size=nj, max_size=nj),
        st.lists(angle, max_size=nj + 2),
        JUNK,
    )
    arrays = good.map(np.array)
    return st.one_of(good, good, arrays, good.map(tuple), arrays.map(np.float32), bad)


def wrenches() -> st.SearchStrategy[Any]:
    small = st.lists(st.floats(-50.0, 50.0), min_size=3, max_size=3)
    return st.one_of(st.none(), small, small.map(np.array), floats_like(1.0), JUNK)


def check_configuration(model: hp.RobotModel, c: hp.Configuration, q: Any) -> None:
    n = model.n_links
    assert np.array_equal(c.q, np.asarray(q, dtype=np.float64))
    lo, hi = model.params.thrust_min, model.params.thrust_max
    assert c.total_mass > 0
    for name in ("cog", "inertia", "link_origins", "link_yaws", "rotor_positions", "allocation"):
        assert np.isfinite(getattr(c, name)).all(), name
    assert c.hover_thrust.shape == (n,)
    assert c.authority.shape == (3,)
    if c.is_feasible:
        assert c.infeasible_reason is None and c.infeasible_kind is None
        assert np.isfinite(c.hover_thrust).all()
        assert (c.hover_thrust >= lo - 1e-9).all() and (c.hover_thrust <= hi + 1e-9).all()
        assert np.isfinite(c.authority).all() and (c.authority >= 0).all()
        assert np.isfinite(c.joint_torque).all()
    else:
        assert isinstance(c.infeasible_reason, str)
        assert c.infeasible_kind in REASON_KINDS


@pytest.mark.parametrize("name", sorted(MODELS))
@settings(FAST, max_examples=400)
@given(data=st.data())
def test_model_at(name: str, data: st.DataObject) -> None:
    model = MODELS[name]
    q = data.draw(joint_vectors(model.n_links - 1))
    force, torque = data.draw(wrenches()), data.draw(wrenches())
    r = call(model.at, q, force, torque, fields=("q", "external_force", "external_torque"))
    if not failed(r):
        check_configuration(model, r, q)


@pytest.mark.parametrize("name", sorted(MODELS))
@settings(FAST, max_examples=150)
@given(data=st.data())
def test_model_evaluate_grid(name: str, data: st.DataObject) -> None:
    model = MODELS[name]
    nj, n = model.n_links - 1, model.n_links
    rows = data.draw(st.integers(0, 24))
    angle = st.one_of(st.floats(-3.2, 3.2), st.floats(-1e6, 1e6), ANGLE_SPECIALS)
    q = data.draw(
        st.one_of(
            hnp.arrays(np.float64, (rows, nj), elements=st.floats(-3.2, 3.2)),
            hnp.arrays(np.float64, (rows, nj), elements=angle),
            hnp.arrays(
                np.float64, st.tuples(st.integers(0, 3), st.integers(0, nj + 1)), elements=angle
            ),
            st.lists(st.lists(st.floats(-3.2, 3.2), min_size=nj, max_size=nj), max_size=4),
            JUNK,
        )
    )
    joint_torque = data.draw(st.booleans())
    g = call(model.evaluate_grid, q, joint_torque=joint_torque, fields=("q_batch",))
    if failed(g):
        return
    m = len(g["feasible"])
    assert g["hover_thrust"].shape == (m, n)
    assert g["authority"].shape == (m, 3)
    assert g["thrust_variance"].shape == (m,)
    assert ("joint_torque" in g) == joint_torque
    assert (g["reason_code"] < len(g["reason_names"])).all()
    assert np.array_equal(g["feasible"], g["reason_code"] == 0)
    feasible = g["feasible"]
    assert np.isfinite(g["hover_thrust"][feasible]).all()
    assert np.isfinite(g["authority"][feasible]).all()
    assert (g["authority"][~feasible] == 0).all()
    # The same values as `at`, row by row (a few rows).
    qa = np.asarray(q, dtype=np.float64)
    for i in range(min(m, 3)):
        c = model.at(qa[i])
        assert bool(feasible[i]) == c.is_feasible
        kind = g["reason_names"][g["reason_code"][i]]
        assert kind == (c.infeasible_kind or "")
        np.testing.assert_allclose(g["hover_thrust"][i], c.hover_thrust, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(g["authority"][i], c.authority, rtol=1e-9, atol=1e-9)
    # Reusing the result as `out` gives the same values.
    again = call(model.evaluate_grid, qa, out=g, joint_torque=joint_torque)
    assert again is g


@pytest.mark.parametrize("name", sorted(MODELS))
@settings(FAST, max_examples=80)
@given(data=st.data())
def test_model_evaluate_grid_bad_out(name: str, data: st.DataObject) -> None:
    model = MODELS[name]
    q = np.full((2, model.n_links - 1), 2.0)
    good = model.evaluate_grid(q)
    out = data.draw(
        st.one_of(
            st.fixed_dictionaries({}, optional={k: JUNK for k in good}),
            st.just({k: np.zeros(3) for k in good}),
            st.just({**good, "hover_thrust": good["hover_thrust"].T}),
            st.just({**good, "feasible": good["feasible"].astype(np.uint8)}),
            JUNK,
        )
    )
    flag = data.draw(st.one_of(st.booleans(), st.integers(0, 1), JUNK))
    r = call(model.evaluate_grid, q, out=out, joint_torque=flag, fields=("out", "joint_torque"))
    if not failed(r):
        assert np.array_equal(r["hover_thrust"], good["hover_thrust"])


def test_model_at_long_non_ascii_repr() -> None:
    """A bad value whose repr is cut inside a multi-byte character (it used to panic)."""
    q = {"é" * 40: 1.0}  # byte 57 of its repr is the second byte of an "é"
    with pytest.raises(UnicodeDecodeError):
        repr(q).encode()[:57].decode()
    r = call(MODELS["quad"].at, q, fields=("q",))
    assert isinstance(r, hp.InvalidParamsError)


@settings(FAST, max_examples=60)
@given(robot=st.one_of(JUNK, st.just(hp.BoxParams()), st.just(hp.SimParams())))
def test_model_from_wrong_type(robot: Any) -> None:
    r = call(hp.RobotModel, robot, fields=("robot",))
    assert isinstance(r, hp.InvalidParamsError)


HANG = (
    "import hydrus_pivot as hp\n"
    "try:\n"
    "    hp.RobotModel(hp.RobotParams.hydrus()).at({q})\n"
    "except hp.InvalidParamsError as e:\n"
    "    print('refused:', e)\n"
)


def test_model_at_overflowing_joint_sum_hangs() -> None:
    # In a child process with a timeout (it used to hang): it must refuse the angle, not hang,
    # panic or raise anything else.
    q = [0.0, 1e300, 1.7976931348623157e308]
    try:
        out = subprocess.run(
            [sys.executable, "-c", HANG.format(q=q)],
            timeout=10,
            check=False,
            capture_output=True,
            text=True,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("hung")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("refused: invalid `q[1]`"), out.stdout


# --- the force planner -------------------------------------------------------------------------

STEPS = [1.0, 2.0, 3.0, 5.0, 6.0, 9.0, 10.0, 15.0, 18.0, 30.0, 45.0, 90.0]
# Every μ >= 0 but the known failures below: 0 < μ < 1e-6 with clarabel (the ground pulls)
# and μ >= 1e200 with the exact solver (infinite residuals).
MUS = st.one_of(
    st.just(0.0),
    st.floats(0.0, 1e-6),
    st.floats(1e-6, 2.0),
    st.floats(1e-6, 1e150),
    st.sampled_from([0.0, 5e-324, 1e-300, 1e-12, 1e-6, 1e-3, 1.0, 1e6, 1e12, 1e100, 1e150]),
)
TINY_MUS = [5e-324, 1e-300, 1e-100, 1e-16, 1e-12]
# A box on which mu = 1e-9 also gives a pulling ground (-5.13 N at 0 deg).
TALL_BOX = {"height": 0.52, "length": 0.284765625, "grasp_from_end": 0.14375}
HUGE_MUS = [1e200, 1e300, 1.7976931348623157e308]


def boxes() -> st.SearchStrategy[Any]:
    """Boxes near the paper's (some invalid: their constructor refuses them)."""
    d = hp.BoxParams.paper().to_dict()
    return st.fixed_dictionaries(
        {}, optional={k: st.floats(0.2, 3.0).map(lambda f, v=v: f * v) for k, v in d.items()}
    )


@settings(FAST, max_examples=500)
@given(
    mu=MUS,
    step=st.sampled_from(STEPS),
    solver=st.sampled_from(["clarabel", "exact"]),
    warm_start=st.sampled_from(["zero", "solve"]),
    min_normal=st.one_of(st.just(0.0), st.floats(0.0, 20.0)),
    min_margin=st.one_of(st.just(0.0), st.floats(-5.0, 5.0)),
    box=boxes(),
)
def test_plan_pivot_ground_only_pushes(
    mu: float,
    step: float,
    solver: str,
    warm_start: str,
    min_normal: float,
    min_margin: float,
    box: dict[str, float],
) -> None:
    b = call(hp.BoxParams, fields=tuple(box), **box)
    if failed(b):
        return
    plan = call(
        hp.plan_pivot,
        b,
        mu=mu,
        step_deg=step,
        solver=solver,
        warm_start=warm_start,
        min_normal=min_normal,
        min_margin=min_margin,
    )
    if failed(plan):
        return
    n = round(90.0 / step) + 1
    assert len(plan) == n
    np.testing.assert_allclose(plan.angle_deg, np.linspace(0.0, 90.0, n), atol=1e-9)
    for name in hp.PivotPlan._ARRAYS:
        assert np.isfinite(getattr(plan, name)).all(), name
    # >= -1e-9 N scaled by the box weight: the interior point leaves -7.9e-9 N at the upright
    # step at mu = 0 (test_plan_pivot_mu0_upright_rounding keeps the absolute bound).
    tol = 1e-9 * max(1.0, b.mass * hp.RobotParams.hydrus().gravity)
    assert (plan.ground_force[:, 1] >= -tol).all(), plan.ground_force[:, 1].min()
    assert (plan.ground_force[:, 1] >= min_normal - 1e-6).all()
    assert (plan.squeeze_force >= 0).all()
    assert len(plan.status) == n


@pytest.mark.parametrize("mu", TINY_MUS)
def test_plan_pivot_tiny_mu_ground_only_pushes(mu: float) -> None:
    plan = call(hp.plan_pivot, mu=mu, solver="clarabel")
    assert failed(plan) or (plan.ground_force[:, 1] >= -1e-9).all()


def test_plan_pivot_tiny_mu_tall_box() -> None:
    plan = call(hp.plan_pivot, hp.BoxParams(**TALL_BOX), mu=1e-9, solver="clarabel")
    assert failed(plan) or (plan.ground_force[:, 1] >= -1e-9).all()


def test_plan_pivot_mu0_upright_rounding() -> None:
    # With μ = 0 and ε ≥ 1e-9 the cone rows contradict by 2e-9 N, inside the solver's
    # tolerance; the plan keeps the ground normal within 1e-9 of the box weight of >= 0.
    plan = call(hp.plan_pivot, mu=0.0, step_deg=9.0, min_margin=1e-9)
    tol = 1e-9 * hp.BoxParams.paper().mass * hp.RobotParams.hydrus().gravity
    assert failed(plan) or (plan.ground_force[:, 1] >= -tol).all()


@pytest.mark.parametrize("mu", HUGE_MUS)
def test_plan_pivot_huge_mu_finite(mu: float) -> None:
    plan = call(hp.plan_pivot, mu=mu, solver="exact")
    assert failed(plan) or all(np.isfinite(getattr(plan, k)).all() for k in plan._ARRAYS)


@settings(FAST, max_examples=200)
@given(
    mu=st.one_of(
        st.sampled_from([-0.0, -1.0, -1e-300, -1e300, math.nan, math.inf, -math.inf]),
        st.floats(max_value=-1e-12),
    ),
    step=st.one_of(SPECIAL_FLOATS, st.floats(1.0, 90.0), st.sampled_from(STEPS)),
    squeeze_safety=st.one_of(st.just(1.5), SPECIAL_FLOATS, st.floats(-2, 5)),
    grasp_from_end=st.one_of(st.none(), SPECIAL_FLOATS, st.floats(-1, 2)),
)
def test_plan_pivot_bad_numbers(
    mu: float, step: float, squeeze_safety: float, grasp_from_end: float | None
) -> None:
    assume(not (math.isfinite(step) and 0 < step < 0.5))  # fine grids are slow, not wrong
    r = call(
        hp.plan_pivot,
        mu=mu,
        step_deg=step,
        squeeze_safety=squeeze_safety,
        grasp_from_end=grasp_from_end,
        fields=("mu", "step_deg", "squeeze_safety", "grasp_from_end"),
    )
    if mu < 0 or not math.isfinite(mu):
        assert isinstance(r, hp.InvalidParamsError), r
    if not failed(r):
        assert (r.ground_force[:, 1] >= -1e-9).all()


def test_plan_pivot_mu_str() -> None:
    refused(hp.plan_pivot, mu="a", field="mu")


def test_plan_pivot_solver_not_str() -> None:
    refused(hp.plan_pivot, solver=1, field="solver")


def test_plan_pivot_box_wrong_type() -> None:
    refused(hp.plan_pivot, 1, field="box")


# --- the grasp optimizer -----------------------------------------------------------------------

PLAN = hp.plan_pivot(step_deg=10.0)


@settings(FAST, max_examples=150)
@given(
    robot=st.sampled_from(["quad", "quad_bare", "hexa"]),
    box=boxes(),
    symmetric=st.booleans(),
    resolution=st.one_of(st.floats(10.0, 60.0), st.sampled_from([1e300, 0.0, -1.0, math.nan])),
    weights=st.tuples(*[st.one_of(st.floats(0, 10), SPECIAL_FLOATS)] * 4),
    thrust_margin=st.one_of(st.floats(-1, 5), SPECIAL_FLOATS),
    beam_radius=st.one_of(st.floats(0, 0.1), SPECIAL_FLOATS),
    load_case=st.sampled_from(["worst", "all", "nope", 1, None]),
    combine=st.sampled_from(["mean", "min", "max", 0.5, None]),
    # Numeric only: other junk fails in Python (test_optimize_grasp_reference_q_junk).
    reference_q=st.one_of(
        st.none(),
        st.lists(st.one_of(st.floats(-4, 4), ANGLE_SPECIALS), max_size=4),
        hnp.arrays(np.float64, st.integers(0, 4), elements=st.floats(-4, 4)),
    ),
)
def test_optimize_grasp(
    robot: str,
    box: dict[str, float],
    symmetric: bool,
    resolution: float,
    weights: tuple[float, float, float, float],
    thrust_margin: float,
    beam_radius: float,
    load_case: Any,
    combine: Any,
    reference_q: Any,
) -> None:
    model = MODELS[robot]
    if model.n_links == 6 and not symmetric:
        resolution = max(resolution, 30.0)  # four free joints: keep the grid small
    b = call(hp.BoxParams, fields=tuple(box), **box)
    if failed(b):
        return
    r = call(
        hp.optimize_grasp,
        model,
        b,
        PLAN,
        symmetric=symmetric,
        resolution_deg=resolution,
        weights=hp.GraspWeights(*weights),
        thrust_margin=thrust_margin,
        beam_radius=beam_radius,
        load_case=load_case,
        authority_combine=combine,
        reference_q=reference_q,
    )
    if failed(r):
        return
    q = np.asarray(r.q_best)
    assert q.shape == (model.n_links - 1,) and np.isfinite(q).all()
    assert math.isfinite(r.score_best)
    c = model.at(q)
    assert c.ee_positions is not None


def test_optimize_grasp_reference_q_junk() -> None:
    model = MODELS["quad"]
    refused(
        hp.optimize_grasp,
        model,
        plan=PLAN,
        resolution_deg=30.0,
        reference_q="",
        field="reference_q",
    )


def test_optimize_grasp_resolution_str() -> None:
    refused(
        hp.optimize_grasp, MODELS["quad"], plan=PLAN, resolution_deg="a", field="resolution_deg"
    )


# --- the simulator -----------------------------------------------------------------------------

ROBOT = hp.RobotParams.hydrus()


def poses(z: float) -> st.SearchStrategy[Any]:
    pos = st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(z, z + 2)).map(list)
    quat = st.lists(st.floats(-1, 1), min_size=4, max_size=4)
    unit = st.tuples(st.floats(-math.pi, math.pi)).map(
        lambda a: [0.0, 0.0, math.sin(a[0] / 2), math.cos(a[0] / 2)]
    )
    return st.one_of(
        st.none(),
        pos,
        st.tuples(pos, unit).map(lambda p: p[0] + p[1]),
        st.tuples(pos, quat).map(lambda p: p[0] + p[1]),
        st.lists(st.one_of(st.floats(-5, 5), SPECIAL_FLOATS), min_size=3, max_size=7),
        JUNK,
    )


def sim_params() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.none(),
        st.fixed_dictionaries(
            {},
            optional={
                "dt": st.one_of(st.just(0.001), st.floats(1e-4, 0.02), SPECIAL_FLOATS),
                "seed": st.one_of(st.integers(0, 2**64 - 1), st.integers(-5, 5)),
                "solver_iterations": st.integers(-1, 70),
                "noise": st.booleans(),
                "downwash_gain": floats_like(1.0),
            },
        ),
        st.just(hp.SimParams(noise=False)),
        JUNK,
    )


@settings(FAST, max_examples=200)
@given(
    with_box=st.booleans(),
    sim=sim_params(),
    q0=st.one_of(st.none(), joint_vectors(3, bound=4.0)),
    robot_pose=poses(0.05),
    box_pose=poses(0.1),
)
def test_sim_construction(
    with_box: bool, sim: Any, q0: Any, robot_pose: Any, box_pose: Any
) -> None:
    box = hp.BoxParams() if with_box else None
    r = call(
        hp.Sim,
        ROBOT,
        box,
        sim,
        q0,
        robot_pose,
        box_pose,
        fields=("sim", "q0", "robot_pose", "box_pose", "initial state", "dt", "seed", "solver"),
    )
    if not failed(r):
        assert r.time == 0.0 and r.steps == 0
        assert all_finite(r.state())


@settings(FAST, max_examples=200)
@given(
    steps=st.integers(0, 8),
    thrust=st.one_of(st.floats(0, 30), st.floats(-1e300, 1e300), SPECIAL_FLOATS),
    joints=st.one_of(st.floats(-3, 3), st.floats(-1e300, 1e300), SPECIAL_FLOATS),
    per_step=st.booleans(),
    wrong=st.sampled_from([None, "thrust", "joints", "junk"]),
    junk=JUNK,
    record_every=st.integers(1, 4),
)
def test_sim_run_open_loop(
    steps: int,
    thrust: float,
    joints: float,
    per_step: bool,
    wrong: str | None,
    junk: Any,
    record_every: int,
) -> None:
    sim = hp.Sim(ROBOT, sim=hp.SimParams(noise=False))
    thrust_cmd: Any = np.full((steps, 4), thrust)
    joint_target: Any = np.full((steps, 3) if per_step else (3,), joints)
    if wrong == "thrust":
        thrust_cmd = np.full((steps, 3), 5.0)
    elif wrong == "joints":
        joint_target = np.zeros(4)
    elif wrong == "junk":
        thrust_cmd = junk
    r = call(
        sim.run_open_loop,
        thrust_cmd,
        joint_target,
        record_every,
        fields=("thrust_cmd", "joint_target", "record_every"),
    )
    finite_in = math.isfinite(thrust) and math.isfinite(joints) and wrong is None
    if finite_in:
        assert not failed(r), r
    if failed(r):
        assert sim.steps == 0  # nothing is run
        return
    assert sim.steps == steps
    # One sample after every record_every-th step: steps // record_every of them.
    n = steps // record_every
    assert len(r["time"]) == n
    dt = hp.SimParams().dt
    np.testing.assert_allclose(r["time"], dt * record_every * np.arange(1, n + 1), rtol=1e-12)
    assert all_finite(r)


def test_sim_run_open_loop_negative_record_every() -> None:
    sim = hp.Sim(ROBOT)
    refused(sim.run_open_loop, np.zeros((2, 4)), np.zeros(3), -1, field="record_every")
    assert sim.steps == 0


def test_sim_robot_wrong_type() -> None:
    # None is the documented default robot (the quad); a wrong type is refused naming it.
    default, none = hp.Sim(), call(hp.Sim, None)
    assert not failed(none)
    a, b = none.state(), default.state()
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    refused(hp.Sim, 4, field="robot")
    refused(hp.Sim, hp.BoxParams(), field="robot")


# --- the count ---------------------------------------------------------------------------------


def test_zz_at_least_ten_thousand_calls(request: pytest.FixtureRequest) -> None:
    """The property tests above made at least 10^4 calls (when the whole file ran in this
    process: serially, or with pytest-xdist's ``--dist loadfile``, as ``make test`` runs it)."""
    worker = getattr(request.config, "workerinput", None)
    if worker is not None:
        argv = " ".join(worker.get("mainargv", []))
        if not re.search(r"--dist[= ]loadfile", argv):
            pytest.skip("pytest-xdist may split this file across workers; use --dist loadfile")
    here = request.node.path
    others = [i for i in request.session.items if i.path == here and i.name != request.node.name]
    if len(others) < 40:
        pytest.skip("only part of the property tests ran")
    assert CALLS["n"] >= MIN_CALLS, CALLS["n"]
    print(f"property tests: {CALLS['n']} calls")
