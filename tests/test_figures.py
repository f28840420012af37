"""Every figure the project writes, drawn by the commands that write it and checked against the
figure style (:func:`hydrus_pivot.figstyle.layout_problems`): no text cut off, no text over
text, no legend over a data point, a unit on every axis, and a size that can be read.

Every PNG goes through :func:`hydrus_pivot.figstyle.save`; the fixture wraps it to check each
figure just before it is written, so a writer that bypassed it would be missing from the list
(the test names the files it expects)."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text

from hydrus_pivot import figstyle, validate
from hydrus_pivot.campaign import CampaignSpec, run_campaign
from hydrus_pivot.cli import main

#: The smallest figure that can be read, px (a figure of one or two panels).
MIN_WIDTH_PX, MIN_HEIGHT_PX = 700, 350

#: Each command line and the figures it writes (the commands on short settings).
COMMANDS: dict[str, tuple[list[str], list[str]]] = {
    "plan": (["plan"], ["plan.png"]),
    "optimize-6": (["optimize", "--n-links", "6"], ["grasp.png"]),
    "hover": (["hover", "--duration", "2"], ["hover.png"]),
    "compensation": (["compensation"], ["compensation.png"]),
    "admittance": (["admittance"], ["admittance.png"]),
    "pivot": (["pivot"], ["grasp.png", "pivot.png"]),
    "lift": (["lift"], ["lift.png"]),
    "grasp": (["grasp"], ["grasp_approach.png", "frames.png"]),
    "cooperative": (["cooperative"], ["cooperative.png", "frames.png"]),
    "cooperative-air": (["cooperative", "--mode", "air"], ["cooperative.png", "frames.png"]),
    "capability": (["capability", "--quick"], ["capability.png"]),
    "validate": (
        ["validate", "--quick"],
        [
            "aero.png",
            "free_flight.png",
            "grasp_friction.png",
            "pivot_statics.png",
            "sliding_onset.png",
            "tipping.png",
        ],
    ),
    "robust": (
        [
            *("robust", "--seeds", "1", "--workers", "1", "--case", "exact", "--case", "mass+20%"),
            *("--controller", "position", "--controller", "default"),
        ],
        [
            *("ablation.png", "line_case.png", "line_controller.png"),
            *("map_case__controller.png", "report.png"),
        ],
    ),
}


@pytest.fixture
def checked(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, list[str]]]:
    """{PNG name: its style problems} of every figure saved while the fixture is active."""
    seen: dict[str, list[str]] = {}
    save = figstyle.save

    def checking_save(fig: Figure, path: str | Path, dpi: int = figstyle.DPI) -> Path:
        problems = figstyle.layout_problems(fig)
        w, h = fig.get_size_inches() * dpi
        if w < MIN_WIDTH_PX or h < MIN_HEIGHT_PX:
            problems.append(f"too small to read: {w:.0f} x {h:.0f} px")
        seen[Path(path).name] = problems
        return save(fig, path, dpi)

    monkeypatch.setattr(figstyle, "save", checking_save)
    yield seen


def _assert_clean(seen: dict[str, list[str]], expected: list[str]) -> None:
    assert sorted(seen) == sorted(expected), "a figure was not written through figstyle.save"
    bad = {name: p for name, p in seen.items() if p}
    assert not bad, "\n".join(f"{n}: {line}" for n, p in bad.items() for line in p)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_figure_of_a_command_keeps_the_style(
    name: str, checked: dict[str, list[str]], tmp_path: Path
) -> None:
    argv, expected = COMMANDS[name]
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = main([*argv, "--out", str(tmp_path / name)])
    assert code == 0, name
    _assert_clean(checked, expected)


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        # Two grid factors and replicates: the success map, a line per factor, the report.
        (
            CampaignSpec(
                name="two",
                experiment="hover",
                fixed={"duration": 1.0, "settle": 0.5},
                grid={"height": [0.8, 1.2], "sim.downwash_gain": [0.0, 1.0]},
                replicates=2,
            ),
            [
                *("line_height.png", "line_sim.downwash_gain.png"),
                *("map_height__sim.downwash_gain.png", "report.png"),
            ],
        ),
        # One factor, every row a success: the report without a failure panel to fill.
        (
            CampaignSpec(
                name="one",
                experiment="hover",
                fixed={"duration": 1.0, "settle": 0.5},
                grid={"height": [0.8, 1.0, 1.2]},
            ),
            ["line_height.png", "report.png"],
        ),
    ],
    ids=["two-factors", "one-factor"],
)
def test_every_figure_of_a_campaign_report_keeps_the_style(
    spec: CampaignSpec, expected: list[str], checked: dict[str, list[str]], tmp_path: Path
) -> None:
    result: Any = run_campaign(spec, tmp_path / spec.name, workers=1)
    assert all(r["status"] == "success" for r in result.rows)
    _assert_clean(checked, expected)


def test_without_mujoco_no_validation_figure_names_it(
    checked: dict[str, list[str]], tmp_path: Path
) -> None:
    # The engine that did not run is in no legend and no label of the report's figures.
    texts: dict[str, list[str]] = {}
    save = figstyle.save

    def reading_save(fig: Figure, path: str | Path, dpi: int = figstyle.DPI) -> Path:
        texts[Path(path).name] = [t.get_text() for t in fig.findobj(Text) if t.get_visible()]
        return save(fig, path, dpi)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figstyle, "save", reading_save)
        v = validate.run(validate.Setup(use_mujoco=False), quick=True)
        validate.write(v, tmp_path / "report")
    assert len(texts) >= 5 and not any(checked.values()), checked
    named = {name: [t for t in ts if "MuJoCo" in t] for name, ts in texts.items()}
    assert not any(named.values()), named


def test_the_style_check_sees_each_kind_of_problem() -> None:
    import matplotlib.pyplot as plt

    fig, (a, _) = figstyle.subplots(2, 1, width=8.0)
    a.plot([0, 1, 2], [0, 1, 2], label="a line")
    a.legend(loc="center")  # over the line's middle point
    a.set_ylabel("y [m]")
    fig.text(0.98, 0.5, "a note running off the right edge of the figure")
    problems = figstyle.layout_problems(fig)
    assert any("legend covers 1 data points" in p for p in problems), problems
    assert any("cut off" in p and "a note" in p for p in problems), problems
    assert any(p.startswith("an empty panel") for p in problems), problems  # the second
    plt.close(fig)
    # What keeps to the style: a legend beside the axes, a twin axes, and tick labels the
    # locator keeps beyond the limits (never drawn) are no problem.
    fig, ax = figstyle.subplots(1, 1, width=8.0)
    ax.plot([0.0, 1.0], [0.0, 2.3], label="a line")
    ax.set_ylabel(figstyle.label("force", "N"))
    ax.twinx().set_ylabel("PWM [%]")
    figstyle.legend_outside(ax)
    assert figstyle.layout_problems(fig) == []
    plt.close(fig)
