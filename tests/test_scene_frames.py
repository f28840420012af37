"""The scene frames (``plots.scene_segments``, ``plots.plot_scene_frames``): the coordinates of
what is drawn against closed forms on a synthetic trajectory, against the robot model's own
kinematics and against what the Rerun recording logs on a real run; the figure draws exactly
those coordinates; bad input is refused naming the field; the PNG is written atomically."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import hydrus_pivot as hp
from hydrus_pivot import _core
from hydrus_pivot.experiments import RunResult, pivot
from hydrus_pivot.geometry import GUARD_SAMPLES, box_pose_on_edge, rotate
from hydrus_pivot.plots import plot_scene_frames, scene_frames_figure, scene_segments
from hydrus_pivot.recording import record_cooperative

T = 5
#: Box angle θ at each synthetic sample, rad (the box on its pivot edge).
THETA = np.linspace(0.0, 1.2, T)


def _yaw(psi: np.ndarray) -> np.ndarray:
    """Quaternions [x, y, z, w] of yaw ψ about world z, shape (..., 4)."""
    psi = np.asarray(psi, dtype=np.float64)
    z = np.zeros_like(psi)
    return np.stack([z, z, np.sin(psi / 2), np.cos(psi / 2)], axis=-1)


def _roll(phi: float) -> np.ndarray:
    return np.array([math.sin(phi / 2), 0.0, 0.0, math.cos(phi / 2)])


@pytest.fixture(scope="module")
def robot_dict() -> dict[str, Any]:
    # A non-zero arm angle, so the spheres' local y is exercised too.
    robot = hp.RobotParams.hydrus().replace(end_effector={"arm_angle": 0.3})
    return robot.to_dict()


@pytest.fixture(scope="module")
def box_dict() -> dict[str, Any]:
    return hp.BoxParams.paper().to_dict()


def _synthetic(box: dict[str, Any]) -> list[dict[str, np.ndarray]]:
    """Two robots, 4 links each, T samples: link i of robot r at (0.7 i + 0.1 r, 0.5 r, 0.3 + 0.1
    k) with yaw ψ = 0.2 i + 0.3 r + 0.1 k, except robot 1's link 2 rolled by 90° about x; the box
    on its pivot edge at θ_k."""
    time = 0.01 * np.arange(1, T + 1)
    assert box == hp.BoxParams.paper().to_dict()
    pose = np.array([box_pose_on_edge(hp.BoxParams.paper(), th) for th in THETA])
    trajs = []
    for r in range(2):
        i, k = np.meshgrid(np.arange(4), np.arange(T))  # (T, 4) each
        pos = np.stack([0.7 * i + 0.1 * r, np.full(i.shape, 0.5 * r), 0.3 + 0.1 * k], axis=-1)
        quat = _yaw(0.2 * i + 0.3 * r + 0.1 * k)
        if r == 1:
            quat[:, 2] = _roll(math.pi / 2)
        trajs.append(
            {
                "time": time,
                "link_position": pos,
                "link_quaternion": quat,
                "box_position": pose[:, :3],
                "box_quaternion": pose[:, 3:],
                "box_angle": THETA.copy(),
            }
        )
    return trajs


def test_segments_equal_the_closed_forms(
    robot_dict: dict[str, Any], box_dict: dict[str, Any]
) -> None:
    trajs = _synthetic(box_dict)
    ll = robot_dict["link_length"]
    rho = robot_dict["rotor_guard_radius"]
    ee = robot_dict["end_effector"]
    a, alpha, h = ee["arm_length"], ee["arm_angle"], ee["height"]
    ring = np.linspace(0.0, 2 * math.pi, GUARD_SAMPLES)
    length, width, height = box_dict["length"], box_dict["width"], box_dict["height"]
    for k in range(T):
        s = scene_segments(trajs, robot_dict, box_dict, k)
        assert s["beams"].shape == (2, 4, 2, 3)
        assert s["guards"].shape == (2, 4, GUARD_SAMPLES, 3)
        assert s["spheres"].shape == (2, 2, 3)
        for r in range(2):
            for i in range(4):
                p = trajs[r]["link_position"][k, i]
                rotor = np.asarray(robot_dict["links"][i]["rotor"])
                rolled = r == 1 and i == 2
                psi = 0.2 * i + 0.3 * r + 0.1 * k
                c, sn = (1.0, 0.0) if rolled else (math.cos(psi), math.sin(psi))
                # The beam: from the link origin, L along the link's x (yawed by ψ, or not at all
                # when rolled about x).
                np.testing.assert_allclose(s["beams"][r, i, 0], p, atol=1e-12)
                np.testing.assert_allclose(
                    s["beams"][r, i, 1], p + ll * np.array([c, sn, 0.0]), atol=1e-12
                )
                # The guard: the circle ρ about the rotor in the link's x-y plane.
                lx, ly = rotor[0] + rho * np.cos(ring), rotor[1] + rho * np.sin(ring)
                if rolled:  # +90° about x: y -> z, z -> -y
                    want = p + np.c_[lx, -np.full(GUARD_SAMPLES, rotor[2]), ly]
                else:
                    want = p + np.c_[c * lx - sn * ly, sn * lx + c * ly, np.full_like(lx, rotor[2])]
                np.testing.assert_allclose(s["guards"][r, i], want, atol=1e-12)
            # The spheres: head on link 1 at (-a cos α, a sin α, h), tail on link 4 at
            # (L + a cos α, a sin α, h), both yawed with their link.
            for j, (link, lx0) in enumerate(
                ((0, -a * math.cos(alpha)), (3, ll + a * math.cos(alpha)))
            ):
                psi = 0.2 * link + 0.3 * r + 0.1 * k
                c, sn = math.cos(psi), math.sin(psi)
                ly0 = a * math.sin(alpha)
                want = trajs[r]["link_position"][k, link] + [
                    c * lx0 - sn * ly0,
                    sn * lx0 + c * ly0,
                    h,
                ]
                np.testing.assert_allclose(s["spheres"][r, j], want, atol=1e-12)
        # The box on its pivot edge at θ: corner (sx, sy, sz) of the half sizes, rotated by -θ
        # about y (x' = x cos θ - z sin θ, z' = x sin θ + z cos θ) about the centre.
        th = THETA[k]
        centre = trajs[0]["box_position"][k]
        for n, corner in enumerate(s["box_corners"]):
            sx, sy, sz = (2 * ((n >> b) & 1) - 1 for b in (2, 1, 0))
            x, y, z = sx * length / 2, sy * width / 2, sz * height / 2
            want = centre + np.array(
                [x * math.cos(th) - z * math.sin(th), y, x * math.sin(th) + z * math.cos(th)]
            )
            np.testing.assert_allclose(corner, want, atol=1e-12)
        # Independently: the (-, ·, -) corners are the pivot edge, at the origin for every θ; the
        # far top edge is at (L cos θ - H sin θ, L sin θ + H cos θ).
        np.testing.assert_allclose(s["box_corners"][[0, 2]][:, [0, 2]], 0.0, atol=1e-12)
        np.testing.assert_allclose(
            s["box_corners"][7][[0, 2]],
            [
                length * math.cos(th) - height * math.sin(th),
                length * math.sin(th) + height * math.cos(th),
            ],
            atol=1e-12,
        )
    # A negative index counts from the end.
    last = scene_segments(trajs, robot_dict, box_dict, -1)
    for key, value in scene_segments(trajs, robot_dict, box_dict, T - 1).items():
        np.testing.assert_array_equal(last[key], value)


def test_a_robot_without_end_effectors_has_no_spheres(box_dict: dict[str, Any]) -> None:
    bare = hp.RobotParams.hydrus(end_effectors=False).to_dict()
    s = scene_segments(_synthetic(box_dict), bare, box_dict, 0)
    assert s["spheres"].shape == (2, 0, 3)


def _line_data(fig: Figure) -> list[list[np.ndarray]]:
    """Per subplot, the 3-D data of its lines in drawing order."""
    out = []
    for ax in fig.axes:
        out.append([np.array(line.get_data_3d()).T for line in ax.get_lines()])
    return out


def test_the_figure_draws_the_segments_at_the_nearest_samples(
    robot_dict: dict[str, Any], box_dict: dict[str, Any]
) -> None:
    trajs = _synthetic(box_dict)
    # Times 0.0149 and 0.0151 s: nearest samples 0 (0.01 s) and 1 (0.02 s); the last exactly.
    fig = scene_frames_figure(trajs, robot_dict, box_dict, times=[0.0149, 0.0151, 0.05], title="x")
    try:
        assert [ax.get_title() for ax in fig.axes] == [
            f"t = 0.01 s, box {math.degrees(THETA[0]):.1f}°",
            f"t = 0.02 s, box {math.degrees(THETA[1]):.1f}°",
            f"t = 0.05 s, box {math.degrees(THETA[4]):.1f}°",
        ]
        assert fig.get_suptitle() == "x"
        for lines, k in zip(_line_data(fig), (0, 1, 4), strict=True):
            s = scene_segments(trajs, robot_dict, box_dict, k)
            # Per robot: its 4 beams, then its 4 guards.
            want = [seg for r in range(2) for seg in (*s["beams"][r], *s["guards"][r])]
            assert len(lines) == len(want)
            for got, w in zip(lines, want, strict=True):
                np.testing.assert_array_equal(got, w)
        # Equal scales: the box aspect is the data extent on every axis.
        ax = fig.axes[0]
        extent = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
        np.testing.assert_allclose(ax.get_box_aspect() / ax.get_box_aspect()[0], extent / extent[0])
    finally:
        plt.close(fig)
    # By default 4 frames: the first sample, two evenly between (nearest), the last.
    fig = scene_frames_figure(trajs, robot_dict, box_dict)
    try:
        times = [ax.get_title().split(" s,")[0] for ax in fig.axes]
        assert times == ["t = 0.01", "t = 0.02", "t = 0.04", "t = 0.05"]
    finally:
        plt.close(fig)


@pytest.fixture(scope="module")
def short_run() -> RunResult:
    """The pivot mission's first 3 s (on the ground, take-off, the pivot begun)."""
    return pivot.run(seed=0, max_duration=3.0)


def test_real_run_spheres_match_the_model_and_the_recording(
    short_run: RunResult, tmp_path: Path
) -> None:
    from rerun.chunk import RrdReader

    traj = short_run.trajectories["mission"]
    robot, box = short_run.inputs["robot"], short_run.inputs["box"]
    model = _core.RobotModel(hp.RobotParams.hydrus())
    samples = range(0, len(traj["time"]), 10)
    scenes = {k: scene_segments([traj], robot, box, k) for k in samples}
    worst_model = worst_chain = 0.0
    for k, s in scenes.items():
        # The robot model's own kinematics at the recorded joint angles, from link 1's pose.
        ee = model.at(traj["joint_angle"][k]).ee_positions
        assert ee is not None
        world = traj["link_position"][k, 0] + rotate(traj["link_quaternion"][k, 0], ee)
        worst_model = max(worst_model, float(np.abs(world - s["spheres"][0]).max()))
        # Each beam ends at the next link's origin (the joint).
        chain = s["beams"][0, :-1, 1] - traj["link_position"][k, 1:]
        worst_chain = max(worst_chain, float(np.abs(chain).max()))
    # The simulated joints are constraints solved to about 10 µm (not exactly rigid): 0.2 mm is
    # well above that and well below the 30 mm sphere radius.
    assert worst_model < 2e-4, worst_model
    assert worst_chain < 2e-4, worst_chain
    # On the ground at the start the box lies flat, its pivot edge at the origin.
    corners = scene_segments([traj], robot, box, 0)["box_corners"]
    np.testing.assert_allclose(corners[:, 0].min(), 0.0, atol=1e-4)
    np.testing.assert_allclose(corners[:, 0].max(), box["length"], atol=1e-4)
    np.testing.assert_allclose(corners[:, 2].min(), 0.0, atol=1e-4)
    np.testing.assert_allclose(corners[:, 2].max(), box["height"], atol=1e-4)
    # What the cooperative recording logs as the sphere positions (float32), sample by sample.
    path = record_cooperative(tmp_path / "run.rrd", [traj], robot, box, recording_id="frames")
    logged: dict[str, np.ndarray] = {}
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        name = chunk.entity_path.rsplit("/", 1)[-1]
        if chunk.entity_path.startswith("/world/robot_0/ee_") and not chunk.is_static:
            batch = chunk.to_record_batch()
            col = batch.column("Points3D:positions").to_pylist()
            logged[name] = np.array([row[0] for row in col])
    assert sorted(logged) == ["ee_head", "ee_tail"]
    for j, name in enumerate(("ee_head", "ee_tail")):
        assert logged[name].shape == (len(traj["time"]), 3)
        for k, s in scenes.items():
            np.testing.assert_array_equal(logged[name][k], s["spheres"][0, j].astype(np.float32))


def test_the_png_is_written_atomically(short_run: RunResult, tmp_path: Path) -> None:
    traj = short_run.trajectories["mission"]
    robot, box = short_run.inputs["robot"], short_run.inputs["box"]
    open_before = set(plt.get_fignums())
    out = plot_scene_frames([traj], robot, box, tmp_path / "frames.png", times=[0.5, 2.5])
    assert out == tmp_path / "frames.png"
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames.png"]
    # A failed write leaves the file as it was and no temporary file behind.
    with pytest.raises(ValueError, match="xyz"):
        plot_scene_frames([traj], robot, box, tmp_path / "frames.xyz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames.png"]
    assert out.read_bytes() == data
    assert set(plt.get_fignums()) == open_before, "a figure left open"


def _bad(trajs: Any, robot: dict[str, Any], box: dict[str, Any], match: str, **kw: Any) -> None:
    open_before = set(plt.get_fignums())
    with pytest.raises(hp.InvalidParamsError, match=match):
        scene_frames_figure(trajs, robot, box, **kw)
    assert set(plt.get_fignums()) == open_before, "a figure left open"


def test_bad_input_is_refused_naming_the_field(
    robot_dict: dict[str, Any], box_dict: dict[str, Any]
) -> None:
    good = _synthetic(box_dict)
    _bad([], robot_dict, box_dict, r"`trajs` = \[\]")
    _bad(None, robot_dict, box_dict, r"`trajs` = 'NoneType'")
    missing = [dict(good[0]), good[1]]
    del missing[0]["link_quaternion"]
    _bad(missing, robot_dict, box_dict, r"trajs\[0\].*missing column 'link_quaternion'")
    short = [good[0], {**good[1], "link_position": good[1]["link_position"][:-1]}]
    _bad(short, robot_dict, box_dict, r"trajs\[1\]\['link_position'\].*shape \(4, 4, 3\).*T = 5")
    links = [{**good[0], "link_position": good[0]["link_position"][:, :3]}]
    _bad(links, robot_dict, box_dict, r"shape \(5, 3, 3\).*4 links")
    nan = good[0]["box_position"].copy()
    nan[2, 1] = np.nan
    _bad(
        [{**good[0], "box_position": nan}], robot_dict, box_dict, r"box_position'\]\[2, 1\]` = nan"
    )
    inf = good[1]["box_angle"].copy()
    inf[3] = np.inf
    _bad(
        [good[0], {**good[1], "box_angle": inf}],
        robot_dict,
        box_dict,
        r"trajs\[1\]\['box_angle'\]\[3\]` = inf",
    )
    clock = [good[0], {**good[1], "time": good[1]["time"] + 0.001}]
    _bad(clock, robot_dict, box_dict, r"trajs\[1\]\['time'\]\[0\].*one clock")
    _bad(
        good,
        robot_dict,
        box_dict,
        r"`times\[1\]` = 0.06.*outside the run, \[0.01, 0.05\] s",
        times=[0.02, 0.06],
    )
    _bad(good, robot_dict, box_dict, r"`times\[0\]` = 0.0.*outside", times=[0.0])
    _bad(good, robot_dict, box_dict, r"`times` = \[\]", times=[])
    _bad(good, robot_dict, box_dict, r"`times\[0\]` = nan", times=[np.nan])
    _bad(good, robot_dict, box_dict, r"`elev`", elev=math.inf)
    _bad(good, robot_dict, {**box_dict, "width": 0.0}, r"`box\['width'\]` = 0.0")
    _bad(good, {"links": []}, box_dict, r"`robot`: missing 'link_length'")
    _bad([{**good[0], "time": []}], robot_dict, box_dict, r"trajs\[0\]\['time'\]`: no samples")
    with pytest.raises(hp.InvalidParamsError, match=r"`index` = 5"):
        scene_segments(good, robot_dict, box_dict, 5)
    with pytest.raises(hp.InvalidParamsError, match=r"`index` = -6"):
        scene_segments(good, robot_dict, box_dict, -6)
    with pytest.raises(hp.InvalidParamsError, match=r"`index` = 1.0"):
        scene_segments(good, robot_dict, box_dict, 1.0)  # type: ignore[arg-type]
