"""Every parameter class's stub in `_core.pyi` lists exactly the fields the Rust type has, in
order. `mypy.stubtest` (run by `make lint`, part of `make test`) checks the rest of the stub
against the compiled module, but cannot see these: they are served by `__getattr__` from the
serde walk."""

from __future__ import annotations

import ast
from importlib.resources import files

import hydrus_pivot as hp

PACKAGE = files("hydrus_pivot")
STUB = PACKAGE / "_core.pyi"


def _stub_fields() -> dict[str, list[str]]:
    tree = ast.parse(STUB.read_text())
    fields: dict[str, list[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and any(
            isinstance(b, ast.Name) and b.id == "_Params" for b in node.bases
        ):
            fields[node.name] = [
                item.target.id
                for item in node.body
                if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
            ]
    return fields


def test_parameter_stubs_list_every_field_in_order() -> None:
    stubs = _stub_fields()
    assert set(stubs) == {
        "RobotParams",
        "BoxParams",
        "SimParams",
        "FlightParams",
        "MissionParams",
        "InteractionParams",
        "ApproachParams",
        "TumbleParams",
    }
    for name, declared in stubs.items():
        runtime = list(getattr(hp._core, name)().to_dict())
        assert declared == runtime, name
