"""The figures and the Rerun recording a person reads: distinguishable lines, legends off the
data, mathtext labels, curves inside their axes, times on the recording grid, phase by name."""

from __future__ import annotations

import re
from collections.abc import Iterator
from itertools import combinations
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import Bbox

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.experiments import RunResult, pivot
from hydrus_pivot.grasp import GraspResult, optimize_grasp
from hydrus_pivot.planning import plan_pivot
from hydrus_pivot.plots import grasp_figure, pivot_figure, plot_grasp, plot_pivot
from hydrus_pivot.recording import record_pivot


@pytest.fixture(scope="module")
def run() -> RunResult:
    """One whole pivot mission (about 0.5 s), shared by every test here."""
    return pivot.run(seed=0)


@pytest.fixture(scope="module")
def grasp_result() -> GraspResult:
    """The grasp landscape of the default mission (symmetric quad, one free joint)."""
    robot, box = hp.RobotParams.hydrus(), hp.BoxParams.paper()
    plan = plan_pivot(box, robot=robot, squeeze_safety=3.0)
    return optimize_grasp(robot, box, plan, load_case="all")


@pytest.fixture(scope="module")
def rrd(run: RunResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    assert run.plan is not None
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    traj = run.trajectories["mission"]
    written = record_pivot(path, traj, run.inputs["robot"], run.inputs["box"], run.plan.grasp_point)
    assert written == path and path.stat().st_size > 0
    return path


def _drawn(fig: Figure) -> Figure:
    fig.canvas.draw()  # runs the constrained layout; mathtext errors would raise here
    return fig


@pytest.fixture(scope="module")
def pivot_fig(run: RunResult) -> Iterator[Figure]:
    fig = _drawn(pivot_figure(run.trajectories["mission"], "a title"))
    yield fig
    plt.close(fig)


@pytest.fixture(scope="module")
def grasp_fig(grasp_result: GraspResult) -> Iterator[Figure]:
    fig = _drawn(grasp_figure(grasp_result))
    yield fig
    plt.close(fig)


def _rotor_lines(fig: Figure) -> list[Line2D]:
    return [ln for ln in fig.axes[0].get_lines() if str(ln.get_label()).startswith("rotor")]


def test_pivot_draws_four_distinguishable_rotor_lines(run: RunResult, pivot_fig: Figure) -> None:
    traj = run.trajectories["mission"]
    fig = pivot_fig
    lines = _rotor_lines(fig)
    assert len(lines) == traj["thrust"].shape[1] == 4
    styles = [(ln.get_linestyle(), to_hex(ln.get_color()), ln.get_marker()) for ln in lines]
    assert len(set(styles)) == 4, styles
    # Rotors 1/4 and 2/3 carry nearly the same thrust, so the colour of the line drawn
    # first is hidden: line style and marker must differ on their own, and the markers must
    # sit on different samples.
    assert len({s[0] for s in styles}) == 4 and len({s[2] for s in styles}) == 4
    n = len(traj["time"])
    marked = []
    for ln in lines:
        offset, every = ln.get_markevery()
        assert 1 < every < n
        marked.append(set(range(offset, n, every)))
    for a, b in combinations(marked, 2):
        assert not a & b
    for i, ln in enumerate(lines):
        np.testing.assert_array_equal(ln.get_ydata(), traj["thrust"][:, i])
    # The overlap is real here and the legend says so.
    title = fig.axes[0].get_legend().get_title().get_text()
    assert "rotors 1 & 4" in title and "rotors 2 & 3" in title


def _legends(fig: Figure) -> list[Any]:
    return [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)


def test_pivot_legends_do_not_cover_the_data(pivot_fig: Figure) -> None:
    fig = pivot_fig
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    legends = _legends(fig)
    panels = [a for a in fig.axes if a.get_ylabel().startswith("(")]
    assert len(panels) == 4  # (a)-(c) and (d), the pivot estimate: the default run estimates
    without = pivot.run(seed=0, mission={"estimation": False}).trajectories["mission"]
    fig3 = _drawn(pivot_figure(without, "without the estimation"))
    assert len([a for a in fig3.axes if a.get_ylabel().startswith("(")]) == 3
    plt.close(fig3)
    assert len(legends) == len(panels) + 1  # each panel's and the phases'
    figure_box = fig.bbox
    for leg in legends:
        box = leg.get_window_extent(renderer)
        assert box.width > 0 and box.height > 0
        # Inside the figure (not cut off), outside every axes' data area.
        assert Bbox.intersection(box, figure_box) is not None
        assert box.x0 >= figure_box.x0 - 1 and box.x1 <= figure_box.x1 + 1
        assert box.y0 >= figure_box.y0 - 1 and box.y1 <= figure_box.y1 + 1
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), leg
            for ln in ax.get_lines():
                xy = np.c_[ln.get_xdata(), ln.get_ydata()].astype(float)
                xy = xy[np.isfinite(xy).all(axis=1)]
                if len(xy):
                    assert not box.count_contains(ax.transData.transform(xy))


def test_plot_pivot_writes_the_png(run: RunResult, tmp_path: Path) -> None:
    open_figures = len(plt.get_fignums())
    out = plot_pivot(run.trajectories["mission"], tmp_path / "pivot.png", "t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(plt.get_fignums()) == open_figures  # closed after saving


def _outside_math(text: str) -> str:
    return re.sub(r"\$[^$]*\$", "", text)


def test_grasp_labels_are_mathtext_or_words(grasp_result: GraspResult, grasp_fig: Figure) -> None:
    fig = grasp_fig
    texts = [t.get_text() for t in fig.findobj(Text) if t.get_text()]
    assert texts
    raw = re.compile(r"λ|τ|ᵀ|_|var\(|mt_n")
    for text in texts:
        assert not raw.search(_outside_math(text)), text
    # The four weighted terms are in mathtext, each with words saying what it is.
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert len(labels) == 5
    for label in labels[:4]:
        words, tex = label.split("\n")
        assert tex.startswith("$") and tex.endswith("$") and words.strip()
    assert r"\mathrm{var}(F_T)" in labels[0] and r"\lambda_{mt}" in labels[1]


def test_grasp_branches_are_explained(grasp_result: GraspResult, grasp_fig: Figure) -> None:
    fig = grasp_fig
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    dep = f"q{grasp_result.dependent_joints[0] + 1}"
    branches = [lab for lab in labels if lab.startswith("branch")]
    assert len(branches) == 2
    assert "smaller" in branches[0] and "larger" in branches[1]
    assert all(dep in lab and "D = 0" in lab for lab in branches)
    assert "contact constraint D = 0" in legend.get_title().get_text()
    ax = fig.axes[0]
    solid = [ln for ln in ax.get_lines() if str(ln.get_label()).startswith("branch")]
    dotted = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    assert len(solid) == len(dotted) == 2
    # Branch b is the b-th smallest root: the total-J panel's solid line b passes through the
    # score of that candidate at each grid point where it is feasible.
    c = grasp_result.candidates
    free, dep = grasp_result.free_joints[0], grasp_result.dependent_joints[0]
    q = np.degrees(np.asarray(c["q"]))
    gp, feasible = np.asarray(c["grid_point"]), np.asarray(c["feasible"])
    score = np.asarray(c["score"])
    lines = [ln for ln in fig.axes[-1].get_lines() if str(ln.get_label()).startswith("branch")]
    checked = 0
    for b, ln in enumerate(lines):
        x, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        for k in np.unique(gp):
            rows = np.flatnonzero(gp == k)
            rows = rows[np.argsort(q[rows, dep])]
            if len(rows) == 2 and feasible[rows[b]]:
                at = np.flatnonzero(x == q[rows[b], free])
                assert at.size == 1
                assert y[at[0]] == score[rows[b]]
                checked += 1
    assert checked >= 50


def test_grasp_curves_stay_inside_their_axes(grasp_result: GraspResult, grasp_fig: Figure) -> None:
    fig = grasp_fig
    c = grasp_result.candidates
    feasible = np.asarray(c["feasible"])
    w = grasp_result.inputs["weights"]
    truth = [
        w["thrust_var"] * np.asarray(c["term_var"]),
        -w["authority"] * np.asarray(c["term_mt"]),
        w["torque_sum"] * np.asarray(c["term_sum"]),
        w["torque_var"] * np.asarray(c["term_tau"]),
        np.asarray(c["score"]),
    ]
    assert len(fig.axes) == len(truth)
    for ax, values in zip(fig.axes, truth, strict=True):
        lo, hi = ax.get_ylim()
        assert lo < hi
        drawn = 0
        for ln in ax.get_lines():
            y = np.asarray(ln.get_ydata(), dtype=float)
            y = y[np.isfinite(y)]
            drawn += y.size
            assert np.all((y >= lo) & (y <= hi)), (ax.get_ylabel(), y.min(), y.max())
        assert drawn > 0
        # Every feasible value is inside the range, so none of them was clipped.
        good = values[feasible]
        assert np.all((good >= lo) & (good <= hi)), ax.get_ylabel()
    # The best candidate's star sits at its true score on the last panel.
    star = [ln for ln in fig.axes[-1].get_lines() if ln.get_marker() == "*"]
    assert len(star) == 1
    assert star[0].get_ydata()[0] == pytest.approx(grasp_result.score_best)


def test_plot_grasp_writes_the_png(grasp_result: GraspResult, tmp_path: Path) -> None:
    open_figures = len(plt.get_fignums())
    out = plot_grasp(grasp_result, tmp_path / "grasp.png")
    assert out.stat().st_size > 10_000
    assert len(plt.get_fignums()) == open_figures  # closed after saving


def _time_columns(path: Path) -> dict[str, list[np.ndarray]]:
    from rerun.chunk import RrdReader

    times: dict[str, list[np.ndarray]] = {}
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        assert str(batch.schema.field("sim_time").type) == "duration[ns]"
        t = np.asarray(batch.column("sim_time").cast("int64").to_numpy(), dtype=np.int64)
        times.setdefault(chunk.entity_path, []).append(t)
    return times


def test_every_logged_time_is_on_the_recording_grid(run: RunResult, rrd: Path) -> None:
    traj = run.trajectories["mission"]
    dt_ns = round(run.inputs["sim"]["dt"] * 1e9)
    period_ns = round(float(np.median(np.diff(traj["time"]))) * 1e9)
    assert period_ns > dt_ns and period_ns % dt_ns == 0
    # The last sample is the step the mission finished at (on the physics grid only).
    end_ns = round(run.metrics["sim_duration_s"] * 1e9)
    assert end_ns % dt_ns == 0
    times = _time_columns(rrd)
    assert len(times) > 20 and "/plots/thrust/rotor_1" in times
    total = 0
    for entity, parts in times.items():
        t = np.concatenate(parts)
        total += t.size
        assert np.all(t % dt_ns == 0), entity
        off = t[t % period_ns != 0]
        assert np.all(off == end_ns), (entity, off[:5])
        assert t.max() <= end_ns
    assert total > 30 * len(traj["time"])
    # Each full series has one sample per recorded step, at exactly k periods.
    (t,) = times["/plots/thrust/rotor_1"]
    t = np.sort(t)
    assert len(t) == len(traj["time"])
    np.testing.assert_array_equal(t[:-1], period_ns * np.arange(1, len(t)))
    assert t[-1] == end_ns


def test_phase_is_shown_by_name(run: RunResult, rrd: Path) -> None:
    from rerun.chunk import RrdReader

    traj = run.trajectories["mission"]
    phase = traj["ctrl_phase"].astype(int)
    t_ns = np.round(traj["time"] * 1e9).astype(np.int64)
    reader = RrdReader(str(rrd))
    values: dict[str, tuple[np.ndarray, list[Any]]] = {}
    for chunk in reader.store().stream().to_chunks():
        if chunk.is_static or not chunk.entity_path.startswith("/plots/phase"):
            continue
        batch = chunk.to_record_batch()
        t = np.asarray(batch.column("sim_time").cast("int64").to_numpy())
        for col in ("Scalars:scalars", "TextLog:text", "TextDocument:text"):
            if col in batch.schema.names:
                values[f"{chunk.entity_path} {col}"] = (t, batch.column(col).to_pylist())
    t_idx, idx = values["/plots/phase Scalars:scalars"]
    np.testing.assert_array_equal(t_idx, t_ns)
    np.testing.assert_array_equal([v[0] for v in idx], phase)
    t_doc, doc = values["/plots/phase_name TextDocument:text"]
    t_log, log = values["/plots/phase TextLog:text"]
    np.testing.assert_array_equal(t_doc, t_log)
    assert [v[0] for v in doc] == [v[0] for v in log] == list(run.metrics["phase_times_s"])
    # At every recorded step the latest document is the name of the phase the mission was in.
    at = np.searchsorted(t_doc, t_ns, side="right") - 1
    assert np.all(at >= 0)
    assert [doc[k][0] for k in at] == [_core.PHASES[p] for p in phase]
    # The default blueprint has views for both: the name (text) and the index over time.
    bp = reader.store(store=reader.blueprints()[0])
    views = set()
    for chunk in bp.stream().to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            kind = batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
            origin = batch.column("ViewBlueprint:space_origin").to_pylist()[0][0]
            views.add((kind, origin))
    assert ("TextDocument", "/plots/phase_name") in views
    assert ("TimeSeries", "/plots/phase") in views
    assert ("TextLog", "/plots/phase") in views
    assert ("3D", "/world") in views
