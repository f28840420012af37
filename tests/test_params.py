"""Parameters: presets, TOML/dict round trips, shipped data files, validation messages."""

from __future__ import annotations

import copy
import math
import tomllib
from importlib.resources import files
from pathlib import Path
from typing import Any

import pytest

import hydrus_pivot as hp
from conftest import PARAM_CLASSES

DATA = files("hydrus_pivot") / "data"


def test_shipped_toml_files_equal_the_presets() -> None:
    quad = hp.RobotParams.from_toml(Path(str(DATA / "hydrus_quad.toml")))
    assert quad == hp.RobotParams.hydrus()
    hexa = hp.RobotParams.from_toml(Path(str(DATA / "hydrus_hexa.toml")))
    assert hexa == hp.RobotParams.hydrus(n_links=6)
    assert hp.BoxParams.from_toml(str(DATA / "box_paper.toml")) == hp.BoxParams.paper()


def test_lab_link_table_is_the_default() -> None:
    # docs/physics.md §2.2: lumped link masses of default_mode_201907.
    masses = hp.RobotParams.hydrus().link_masses
    assert masses == pytest.approx([1.04512, 0.69665, 0.88773, 1.0951], abs=1e-9)


def test_toml_and_dict_round_trips(tmp_path: Path) -> None:
    for robot in (hp.RobotParams.hydrus(), hp.RobotParams.hydrus(6, end_effectors=False)):
        assert hp.RobotParams.from_toml_str(robot.to_toml()) == robot
        assert hp.RobotParams.from_dict(robot.to_dict()) == robot
        path = tmp_path / "robot.toml"
        path.write_text(robot.to_toml())
        assert hp.RobotParams.from_toml(path) == robot
        as_dict = {k: v for k, v in robot.to_dict().items() if v is not None}
        assert tomllib.loads(robot.to_toml()) == as_dict
    box = hp.BoxParams(mass=2.0, mu=0.7)
    assert hp.BoxParams.from_toml_str(box.to_toml()) == box
    assert hp.BoxParams.from_dict(box.to_dict()) == box


def test_replace_merges_and_validates() -> None:
    robot = hp.RobotParams.hydrus()
    r2 = robot.replace(thrust_max=18.0, end_effector={"arm_angle": 0.2})
    assert r2.thrust_max == 18.0
    assert r2.to_dict()["end_effector"]["arm_angle"] == 0.2
    assert (
        r2.to_dict()["end_effector"]["arm_length"] == robot.to_dict()["end_effector"]["arm_length"]
    )
    assert not robot.replace(end_effector=None).has_end_effectors
    with pytest.raises(hp.InvalidParamsError, match="thrust_min"):
        robot.replace(thrust_max=0.5)


def _broken(mutate: Any) -> dict[str, Any]:
    d = copy.deepcopy(hp.RobotParams.hydrus().to_dict())
    mutate(d)
    return d


@pytest.mark.parametrize(
    ("field", "mutate"),
    [
        ("links[1].mass", lambda d: d["links"][1].__setitem__("mass", -0.5)),
        ("links[2].mass", lambda d: d["links"][2].__setitem__("mass", 0.0)),
        ("links[0].com[1]", lambda d: d["links"][0]["com"].__setitem__(1, math.nan)),
        ("links[3].inertia", lambda d: d["links"][3].__setitem__("inertia", [1, 1, 1, 2, 0, 0])),
        ("links[1].com", lambda d: d["links"][1].__setitem__("com", [0.3, 0.0])),
        ("links[0].inertia", lambda d: d["links"][0].__setitem__("inertia", [1e-3] * 5)),
        ("link_length", lambda d: d.__setitem__("link_length", -0.6)),
        ("link_length", lambda d: d.__setitem__("link_length", math.inf)),
        ("thrust_min", lambda d: d.__setitem__("thrust_min", 25.0)),
        ("gravity", lambda d: d.__setitem__("gravity", math.nan)),
        ("links", lambda d: d.__setitem__("links", d["links"][:2])),
        ("baselink", lambda d: d.__setitem__("baselink", 7)),
        ("end_effector.sphere_radius", lambda d: d["end_effector"].__setitem__("sphere_radius", 0)),
        ("links[0].rotor_direction", lambda d: d["links"][0].__setitem__("rotor_direction", 0.5)),
        ("mass_typo", lambda d: d["links"][0].__setitem__("mass_typo", 1.0)),
    ],
)
def test_robot_validation_names_the_field(field: str, mutate: Any) -> None:
    with pytest.raises(hp.InvalidParamsError, match=field.replace("[", r"\[").replace("]", r"\]")):
        hp.RobotParams.from_dict(_broken(mutate))


def test_invalid_params_error_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="n_links"):
        hp.RobotParams.hydrus(n_links=2)
    assert issubclass(hp.InvalidParamsError, hp.HydrusError)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": -1.0}, "mass"),
        ({"mass": math.nan}, "mass"),
        ({"length": 0.0}, "length"),
        ({"width": -0.2}, "width"),
        ({"mu": -0.1}, "mu"),
        ({"grasp_from_end": 2.0}, "grasp_from_end"),
    ],
)
def test_box_validation_names_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(hp.InvalidParamsError, match=field):
        hp.BoxParams(**kwargs)


def test_missing_file_is_an_os_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        hp.RobotParams.from_toml(tmp_path / "nope.toml")


def test_nested_replace_changes_only_what_it_names() -> None:
    # Regression: a one-level dict update reset lqi.roll_pitch to the free-flight default.
    contact = hp.FlightParams.contact()
    changed = contact.replace(lqi={"z": [10, 20, 10]})
    assert changed.lqi["z"] == [10.0, 20.0, 10.0]
    assert changed.lqi["roll_pitch"] == contact.lqi["roll_pitch"]
    assert changed.lqi["roll_pitch"] != hp.FlightParams().lqi["roll_pitch"]
    assert {k: v for k, v in changed.to_dict().items() if k != "lqi"} == {
        k: v for k, v in contact.to_dict().items() if k != "lqi"
    }
    # Two levels down: the mission's admittance gains.
    m = hp.MissionParams().replace(admittance_params={"stiffness": [5.0, 6.0]})
    assert m.admittance_params["stiffness"] == [5.0, 6.0]
    assert m.admittance_params["damping"] == hp.MissionParams().admittance_params["damping"]


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
def test_every_parameter_class_has_the_same_protocol(cls: Any, tmp_path: Path) -> None:
    p = cls()
    d = p.to_dict()
    assert d, cls
    # Attribute access, the repr and the dict all come from the same fields.
    for key, value in d.items():
        assert getattr(p, key) == value
        assert f"{key}=" in repr(p)
    assert repr(p).startswith(f"{cls.__name__}(")
    with pytest.raises(AttributeError, match="no field"):
        _ = p.no_such_field
    # Round trips, and keyword construction equals replace on the default.
    assert cls.from_dict(d) == p
    path = tmp_path / "p.toml"
    path.write_text(p.to_toml())
    assert cls.from_toml(path) == p == cls.from_toml_str(p.to_toml())
    assert cls(**d) == p.replace(**d) == p
    with pytest.raises(hp.InvalidParamsError, match="no_such_field"):
        cls(no_such_field=1)
    with pytest.raises(hp.InvalidParamsError):
        p.replace(**{next(iter(d)): "not a value"})


def test_non_finite_values_are_refused_naming_the_field() -> None:
    with pytest.raises(hp.InvalidParamsError, match="`mu` = NaN"):
        hp.BoxParams(mu=math.nan)
    with pytest.raises(hp.InvalidParamsError, match=r"lqi\.z\[1\]"):
        hp.FlightParams().replace(lqi={"z": [1.0, math.inf, 1.0]})


def _docs_ranges() -> dict[str, dict[str, tuple[float, float, str]]]:
    """The tables of docs/physics.md §10, by class."""
    text = (Path(__file__).parents[1] / "docs" / "physics.md").read_text()
    section = text[text.index("## §10 Parameter ranges") :]
    section = section[: section.index("\n## ", 1)] if "\n## " in section[1:] else section
    tables: dict[str, dict[str, tuple[float, float, str]]] = {}
    current = ""
    for line in section.splitlines():
        if line.startswith("### `"):
            current = line.strip("#` ")
            tables[current] = {}
        elif current and line.startswith("| `"):
            field, lo, hi, unit = (c.strip() for c in line.strip("|").split("|"))
            num = {"π": math.pi, "-π": -math.pi}
            tables[current][field.strip("`")] = (
                num.get(lo) or float(lo),
                num.get(hi) or float(hi),
                unit,
            )
    return tables


def test_documented_ranges_are_the_enforced_ones() -> None:
    docs = _docs_ranges()
    assert set(docs) == {cls.__name__ for cls in PARAM_CLASSES}
    for cls in PARAM_CLASSES:
        assert docs[cls.__name__] == cls.ranges(), cls.__name__


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
def test_values_outside_a_range_are_refused_with_the_range(cls: Any) -> None:
    for field, (lo, hi, _unit) in cls.ranges().items():
        if "[" in field:
            continue
        *parents, leaf = field.split(".")
        for bad in (lo - abs(lo) - 1.0, hi + abs(hi) + 1.0):
            change: Any = {leaf: bad}
            for key in reversed(parents):
                change = {key: change}
            with pytest.raises(hp.InvalidParamsError, match=rf"`{field}` .* must be in \["):
                cls().replace(**change)


def test_physical_objects_need_complete_files(tmp_path: Path) -> None:
    path = tmp_path / "box.toml"
    path.write_text("length = 1.2\n")
    with pytest.raises(hp.InvalidParamsError, match="missing: width, height, mass"):
        hp.BoxParams.from_toml(path)
    with pytest.raises(hp.InvalidParamsError, match="missing"):
        hp.BoxParams.from_dict({"length": 1.2})
    assert hp.SimParams.from_toml_str("seed = 3\n").seed == 3
