"""Campaigns: the same rows on every backend, stable run seeds, resume, failing rows, bad specs,
the Parquet table and the success map drawn from it."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import hydrus_pivot as hp
from hydrus_pivot.campaign import (
    TIMING_COLUMNS,
    CampaignSpec,
    draw_report,
    read_rows,
    run_campaign,
)
from hydrus_pivot.cli import main
from hydrus_pivot.errors import InvalidParamsError, OutputError
from hydrus_pivot.experiments import pivot
from hydrus_pivot.experiments.common import RunResult

#: A shorter pivot mission (faster pivot, shorter holds) for the backend comparison.
SHORT_MISSION = {
    "mission.pivot_rate_deg": 10.0,
    "mission.hover_time": 0.5,
    "mission.final_hover_time": 0.2,
    "mission.retreat_time": 1.0,
}

#: Box mass × μ: the 8 kg rows have no feasible grasp (an infeasible plan before take-off).
PIVOT_SPEC = CampaignSpec(
    name="backends",
    fixed=dict(SHORT_MISSION),
    grid={"box.mass": [1.0, 8.0], "box.mu": [0.5, 0.8]},
)

HOVER_SPEC = CampaignSpec(
    name="hover",
    experiment="hover",
    fixed={"duration": 1.5, "settle": 0.5},
    grid={"height": [0.8, 1.2], "sim.downwash_gain": [0.0, 1.0]},
    replicates=2,
)


def _comparable(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Rows by id without the timing columns (NaN as a string: NaN != NaN)."""

    def clean(v: Any) -> Any:
        return "nan" if isinstance(v, float) and math.isnan(v) else v

    return {
        r["row_id"]: {k: clean(v) for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows
    }


@pytest.fixture(scope="module")
def ray_local() -> Iterator[Any]:
    """Ray started once for the module as the backend starts it: its own instance, 2 CPUs, on
    the loopback address. Ray is part of the [test] extra: a missing Ray fails here."""
    import ray

    from hydrus_pivot.campaign.backends import init_local_ray

    init_local_ray(ray, 2)
    yield ray
    ray.shutdown()


def _campaign_rows(root: Path, name: str, backend: str, workers: int) -> list[dict[str, Any]]:
    result = run_campaign(
        PIVOT_SPEC,
        root / name,
        workers=workers,
        backend=backend,
        keep_runs="all" if name == "w2" else "none",
        report=name == "w2",
    )
    return result.rows


@pytest.fixture(scope="module")
def pivot_campaigns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[dict[str, Any]]]:
    """The pivot spec on the local backend with 1 and 2 workers (no Ray involved)."""
    root = tmp_path_factory.mktemp("backends")
    out = {name: _campaign_rows(root, name, "local", w) for name, w in (("w1", 1), ("w2", 2))}
    out["dir"] = [{"path": str(root / "w2")}]
    return out


@pytest.mark.slow
def test_ray_gives_the_rows_of_the_local_backend(
    pivot_campaigns: dict[str, list[dict[str, Any]]],
    ray_local: Any,
    tmp_path: Path,
) -> None:
    rows = _campaign_rows(tmp_path, "ray", "ray", 2)
    assert _comparable(rows) == _comparable(pivot_campaigns["w1"])


def _loopback(ip: str) -> bool:
    """Whether ``ip`` is a loopback address (IPv4, IPv6, or IPv4 mapped into IPv6)."""
    import ipaddress

    a = ipaddress.ip_address(ip)
    mapped = getattr(a, "ipv4_mapped", None)
    return bool((mapped or a).is_loopback)


def test_local_ray_listens_on_the_loopback_address_only(ray_local: Any) -> None:
    """Every port the local Ray instance's processes listen on is bound to 127.0.0.1 (or the
    IPv6 loopback): nothing answers on the machine's network address."""
    import psutil

    @ray_local.remote(num_cpus=0)
    def pid() -> int:
        import os

        return os.getpid()

    ray_local.get(pid.remote())  # a worker is up
    ours = psutil.Process()
    family = [ours, *ours.children(recursive=True)]
    listening = [
        c.laddr
        for p in family
        for c in p.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    ]
    assert listening, "Ray's processes listen on nothing: not the Ray this test meant"
    exposed = [a for a in listening if not _loopback(a.ip)]
    assert not exposed, f"ports on the network address: {exposed}"


@pytest.mark.slow
def test_one_and_two_local_workers_give_the_rows_of_pivot_run(
    pivot_campaigns: dict[str, list[dict[str, Any]]],
) -> None:
    w1, w2 = (_comparable(pivot_campaigns[k]) for k in ("w1", "w2"))
    assert len(w1) == 4 and w1 == w2
    # Row by row against the experiment called directly with the row's seed and values.
    rows = sorted(pivot_campaigns["w1"], key=lambda r: r["row"])
    flown = [r for r in rows if r["status"] != "infeasible"]
    assert len(flown) == 2
    mission = {k.removeprefix("mission."): v for k, v in SHORT_MISSION.items()}
    for r in (flown[0], flown[-1]):
        box = hp.BoxParams.paper().replace(mass=r["box.mass"], mu=r["box.mu"])
        m = pivot.run(box=box, mission=mission, seed=r["run_seed"]).metrics
        for key in (
            "success",
            "final_box_angle_deg",
            "max_force_error_n",
            "grasp_slip_m",
            "pivot_slip_m",
            "max_thrust_n",
            "max_tilt_deg",
            "sim_duration_s",
        ):
            assert r[key] == m[key], key
        assert r["status"] == ("success" if m["success"] else "failure")
    # The box too heavy: a status row with the planner's reason; the other rows ran.
    heavy = [r for r in rows if r["box.mass"] == 8.0]
    assert len(heavy) == 2
    for r in heavy:
        assert r["status"] == "infeasible" and r["failure_reason"] == "infeasible plan"
        assert "no feasible grasp" in r["error"] or "infeasible" in r["error"]
        with pytest.raises(hp.InfeasibleError):
            pivot.run(box=hp.BoxParams.paper().replace(mass=8.0, mu=r["box.mu"]), seed=0)


@pytest.mark.slow
def test_each_kept_run_has_its_own_recording_id_and_the_shared_application_id(
    pivot_campaigns: dict[str, list[dict[str, Any]]],
) -> None:
    from rerun.chunk import RrdReader

    from hydrus_pivot.recording import APPLICATION_ID

    runs = Path(pivot_campaigns["dir"][0]["path"]) / "runs"
    rows = {r["row"]: r for r in pivot_campaigns["w2"]}
    ids = {}
    for folder in sorted(runs.iterdir()):
        row = rows[int(folder.name.removeprefix("row-"))]
        if row["status"] == "infeasible":
            assert (folder / "error.json").is_file() and not (folder / "run.rrd").exists()
            continue
        (entry,) = RrdReader(folder / "run.rrd").recordings()
        assert entry.application_id == APPLICATION_ID
        ids[row["row"]] = entry.recording_id
        assert json.loads((folder / "metrics.json").read_text())["seed"] == row["run_seed"]
    assert len(ids) == 2 and len(set(ids.values())) == 2
    for index, rid in ids.items():
        assert rid == f"backends-row{index:05d}-{rows[index]['row_id']}"


@pytest.mark.slow
def test_parquet_reads_back_and_the_success_map_is_drawn_from_it(
    pivot_campaigns: dict[str, list[dict[str, Any]]],
) -> None:
    import duckdb  # in the [test] extras: missing, this fails rather than skips

    out = Path(pivot_campaigns["dir"][0]["path"])
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 4
    for column in (
        "row",
        "box.mass",
        "box.mu",
        "replicate",
        "run_seed",
        "status",
        "error",
        "wall_s",
        "success",
        "max_force_error_n",
    ):
        assert column in table.column_names, column
    assert "hydrus_pivot.spec" in {k.decode() for k in table.schema.metadata}
    assert (
        CampaignSpec.from_toml_str(table.schema.metadata[b"hydrus_pivot.spec"].decode())
        == PIVOT_SPEC
    )
    query = (
        f'SELECT "box.mass" AS m, "box.mu" AS mu, avg((status = \'success\')::INT) AS rate, '
        f"max(max_force_error_n) AS f FROM '{out}/results.parquet' GROUP BY ALL"
    )
    by_sql = {(m, mu): (rate, f) for m, mu, rate, f in duckdb.sql(query).fetchall()}
    assert len(by_sql) == 4
    report = draw_report(out)
    assert (out / "report.png").stat().st_size > 10_000
    assert (out / "map_box.mass__box.mu.png").exists() and (out / "line_box.mass.png").exists()
    smap = report.maps[("box.mass", "box.mu")]
    for i, m in enumerate(PIVOT_SPEC.grid["box.mass"]):
        for j, mu in enumerate(PIVOT_SPEC.grid["box.mu"]):
            rate, f = by_sql[(m, mu)]
            assert smap.success_rate[j, i] == rate
            assert (f is None and math.isnan(smap.max_force_error_n[j, i])) or (
                smap.max_force_error_n[j, i] == f
            )
            if m == 8.0:
                assert smap.reason[j][i] == "infeasible plan"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["done"] == summary["rows"] == 4 and summary["status"]["infeasible"] == 2


def test_changing_one_level_changes_only_its_rows(tmp_path: Path) -> None:
    changed = CampaignSpec(
        name="hover",
        experiment="hover",
        fixed=dict(HOVER_SPEC.fixed),
        grid={"height": [0.8, 1.5], "sim.downwash_gain": [0.0, 1.0, 2.0]},
        replicates=2,
    )
    a = _comparable(run_campaign(HOVER_SPEC, tmp_path / "a", workers=2, report=False).rows)
    b = _comparable(run_campaign(changed, tmp_path / "b", workers=2, report=False).rows)
    common = a.keys() & b.keys()
    # The rows of the unchanged levels (height 0.8, downwash 0 and 1) are the same rows.
    assert len(common) == 4
    for key in common:
        assert {k: v for k, v in a[key].items() if k != "row"} == {
            k: v for k, v in b[key].items() if k != "row"
        }
        assert a[key]["height"] == 0.8
    for key in a.keys() - common:
        assert a[key]["height"] == 1.2
    # The new levels' rows have seeds of their own, and differ from every old row.
    seeds_a = {r["run_seed"] for r in a.values()}
    assert all(b[k]["run_seed"] not in seeds_a for k in b.keys() - common)
    assert len({r["run_seed"] for r in b.values()}) == len(b) == 12
    # A replicate changes the noise: the same levels with another seed give another run.
    r0 = next(r for r in a.values() if r["height"] == 0.8 and r["replicate"] == 0)
    r1 = next(
        r
        for r in a.values()
        if r["height"] == 0.8
        and r["replicate"] == 1
        and r["sim.downwash_gain"] == r0["sim.downwash_gain"]
    )
    assert r0["rms_error_m"] != r1["rms_error_m"]


def test_resume_after_an_interrupt_gives_the_uninterrupted_table(tmp_path: Path) -> None:
    whole = _comparable(run_campaign(HOVER_SPEC, tmp_path / "whole", workers=2).rows)
    seen: list[int] = []

    def interrupt(row: dict[str, Any]) -> None:
        seen.append(row["row"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt) as stopped:
        run_campaign(HOVER_SPEC, out, workers=2, on_row=interrupt)
    # The interrupt says how many rows it kept, where, and how to run the rest.
    message = str(stopped.value)
    assert f"kept 3 of {len(whole)} rows in {out / 'results.parquet'}" in message, message
    assert "--resume" in message
    kept = read_rows(out / "results.parquet")
    assert len(kept) == 3 and sorted(r["row"] for r in kept) == sorted(seen)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["done"] == 3
    # Without --resume the folder is refused (it holds a campaign).
    with pytest.raises(OutputError):
        run_campaign(HOVER_SPEC, out, workers=2)
    # Resuming with another spec would mix two campaigns in one table: refused.
    other = CampaignSpec.from_dict({**HOVER_SPEC.to_dict(), "seed": 1})
    with pytest.raises(InvalidParamsError, match="differs"):
        run_campaign(other, out, workers=2, resume=True)
    resumed = run_campaign(HOVER_SPEC, out, workers=2, resume=True)
    assert resumed.ran == len(whole) - 3
    assert _comparable(read_rows(out / "results.parquet")) == whole
    assert (out / "report.png").exists()


def faulty(*, mode: str = "ok", marker_dir: str = "", seed: int = 0) -> RunResult:
    """A test experiment: succeeds, raises, returns NaN, or kills its own worker process
    (``kill_once``: on its first attempt only)."""
    marker = Path(marker_dir) / mode
    if mode == "raise":
        raise RuntimeError("injected failure")
    if mode == "nan":
        return RunResult("faulty", {"success": True}, {"run": {"x": np.array([0.0, np.nan])}})
    if mode == "kill" or (mode == "kill_once" and not marker.exists()):
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return RunResult("faulty", {"success": True, "value": float(seed % 97)}, {})


def test_failing_and_killed_runs_become_rows(tmp_path: Path) -> None:
    markers = tmp_path / "markers"
    markers.mkdir()
    spec = CampaignSpec(
        name="faults",
        experiment=faulty,
        fixed={"marker_dir": str(markers)},
        grid={"mode": ["ok", "raise", "nan", "kill_once", "kill", "ok2"]},
    )
    result = run_campaign(spec, tmp_path / "out", workers=1, report=False)
    rows = {r["mode"]: r for r in result.rows}
    assert rows["ok"]["status"] == rows["ok2"]["status"] == "success"
    assert rows["ok2"]["value"] == float(rows["ok2"]["run_seed"] % 97)
    assert rows["raise"]["status"] == "error"
    assert "RuntimeError: injected failure" in rows["raise"]["error"]
    assert rows["nan"]["status"] == "error" and "run/x" in rows["nan"]["error"]
    # Killed once: retried in a new worker, then it ran.
    assert rows["kill_once"]["status"] == "success" and rows["kill_once"]["attempts"] == 2
    # Killed every time: retried once, then recorded; the campaign went on.
    assert rows["kill"]["status"] == "crashed" and rows["kill"]["attempts"] == 2
    assert rows["kill"]["failure_reason"] == "worker died"
    # The failed rows keep a folder (the default keep_runs="failed") with the error.
    runs = tmp_path / "out" / "runs"
    kept = sorted(p.name for p in runs.iterdir())
    assert kept == [f"row-{rows[m]['row']:05d}" for m in ("raise", "nan")]
    error = json.loads((runs / kept[0] / "error.json").read_text())
    assert error["status"] == "error" and "injected failure" in error["error"]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"grid": {"box.colour": [1, 2]}}, "`box.colour`"),
        ({"grid": {"box.mass": [1.0, -1.0]}}, "`box.mass` = -1.0"),
        ({"grid": {"box.mass": []}}, "`box.mass` = []: an empty grid"),
        ({"grid": {"flying_speed": [1.0]}}, "unknown factor of pivot"),
        ({"fixed": {"noise": 3}}, "`noise` = 3: must be true or false"),
        ({"grid": {"sim.dt": [0.001, 1.0]}}, "`sim.dt` = 1.0"),
        ({"grid": {"mission.pivot_rate_deg": [-5.0]}}, "`mission.pivot_rate_deg` = -5.0"),
        ({"draws": {"samples": 4, "believed.mass": {"uniform": [1.0, 0.5]}}}, "`believed.mass`"),
        ({"experiment": "hover", "grid": {"box.mass": [1.0]}}, "takes no `box`"),
        ({"grid": {"replicate": [0, 1]}}, "`replicate`"),
        ({"grid": {"sim.seed": [1, 2]}}, "`sim.seed` = 1: the run seed derives"),
        ({"grid": {"downwash_gain": [1.0, -0.5]}}, "`downwash_gain` = -0.5"),
        ({"experiment": "compensation", "fixed": {"flight.compensation": False}}, "sets it"),
    ],
)
def test_a_bad_spec_is_an_error_naming_the_factor_before_any_run(
    tmp_path: Path, spec: dict[str, Any], message: str
) -> None:
    out = tmp_path / "out"
    with pytest.raises(InvalidParamsError) as e:
        run_campaign(CampaignSpec.from_dict(spec), out)
    assert message in str(e.value)
    assert not out.exists()


def test_a_field_the_experiment_sets_from_its_own_keyword_is_that_keyword() -> None:
    # pivot.run sets SimParams.downwash_gain and .noise, FlightParams.compensation and the
    # mission's admittance from its keywords: the factor must reach the keyword, or it is lost.
    from hydrus_pivot.campaign import build_kwargs

    kw = build_kwargs("pivot", {"sim.downwash_gain": 0.5, "sim.noise": False, "sim.dt": 0.002})
    assert kw["downwash_gain"] == 0.5 and kw["noise"] is False
    assert kw["sim"] == hp.SimParams(dt=0.002)
    assert build_kwargs("pivot", {"mission.admittance": False}) == {"admittance": False}


def test_the_believed_pivot_offset_factor() -> None:
    spec = CampaignSpec(grid={"believed.pivot_offset": [0.0, 0.03]})
    assert len(spec.rows()) == 2
    from hydrus_pivot.campaign import build_kwargs

    assert build_kwargs("pivot", {"believed.pivot_offset": 0.03}) == {"believed_pivot_offset": 0.03}
    with pytest.raises(InvalidParamsError, match=r"`believed\.pivot_offset`"):
        CampaignSpec(experiment="hover", grid={"believed.pivot_offset": [0.03]}).rows()


def test_sweep_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "spec.toml"
    path.write_text(
        'name = "cli"\nexperiment = "hover"\nreplicates = 2\n[fixed]\nduration = 1.5\n'
        "settle = 0.5\n[grid]\nheight = { start = 0.8, stop = 1.2, num = 2 }\n"
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert "Campaign cli (hover): 4 of 4 rows" in text and "success rate" in text
    assert CampaignSpec.from_toml(out / "spec.toml") == CampaignSpec.from_toml(path)
    assert len(read_rows(out / "results.parquet")) == 4
    (out / "report.png").unlink()
    assert main(["sweep-report", str(out)]) == 0
    assert (out / "report.png").exists() and (out / "line_height.png").exists()
    # A bad spec exits 2 naming the factor; nothing is written.
    path.write_text('experiment = "hover"\n[grid]\nheigth = [1.0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "bad")]) == 2
    assert "`heigth`" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_run_seeds_are_stable_and_the_spec_round_trips() -> None:
    spec = CampaignSpec.from_toml_str(
        "seed = 7\nreplicates = 2\n[grid.box]\nmass = [0.8, 1]\n[draws]\nsamples = 5\n"
        'method = "lhs"\ndownwash_gain = { uniform = [0.5, 1.5] }\n'
    )
    rows = spec.rows()
    assert len(rows) == 2 * 5 * 2
    assert CampaignSpec.from_toml_str(spec.to_toml()) == spec
    # Latin hypercube: each of the 5 strata of [0.5, 1.5) holds exactly one draw.
    draws = sorted({r.factors["downwash_gain"] for r in rows})
    assert len(draws) == 5 and [int((d - 0.5) * 5) for d in draws] == [0, 1, 2, 3, 4]
    # The seed is a function of the campaign seed and the row's values only: 1 and 1.0 are one
    # level, the order of the keys does not matter, another campaign seed gives other seeds.
    from hydrus_pivot.campaign import run_seed

    a = run_seed(7, {"box.mass": 1, "replicate": 0})
    assert (
        a
        == run_seed(7, {"replicate": 0, "box.mass": 1.0})
        != run_seed(8, {"box.mass": 1.0, "replicate": 0})
    )
    assert [r.run_seed for r in rows] == [r.run_seed for r in spec.rows()]


def tiny(*, value: float = 1.0, seed: int = 0) -> dict[str, Any]:
    """A test experiment: its metrics from its keyword and its seed."""
    return {"success": True, "twice": 2 * value, "seed_mod": seed % 7}


def broken(*, seed: int = 0) -> dict[str, Any]:
    """A test experiment that always raises."""
    raise RuntimeError("this experiment always breaks")


@pytest.mark.parametrize("experiment", ["this:nothing", "os:system", "marker_module:run"])
def test_a_spec_names_only_registered_experiments(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, experiment: str
) -> None:
    """A spec file is data: "module:function" is refused unless the module is allowed, and
    nothing of it is imported (the module below would record its import)."""
    marker = tmp_path / "imported"
    (tmp_path / "marker_module.py").write_text(
        f"from pathlib import Path\nPath({str(marker)!r}).write_text('x')\n"
        "def run(*, seed=0):\n    return {'success': True}\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = CampaignSpec.from_toml_str(f'experiment = "{experiment}"\nreplicates = 2\n')
    module = experiment.split(":")[0]
    with pytest.raises(InvalidParamsError, match=f"--allow-import {module}"):
        run_campaign(spec, tmp_path / "out")
    assert not marker.exists() and not (tmp_path / "out").exists()
    # The command line says the same, exit 2, and names the flag.
    path = tmp_path / "spec.toml"
    path.write_text(spec.to_toml())
    code = main(["sweep", str(path), "--out", str(tmp_path / "cli")])
    assert code == 2 and not marker.exists() and not (tmp_path / "cli").exists()


def test_an_allowed_module_and_a_function_from_python_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = 'experiment = "test_campaign:tiny"\n[grid]\nvalue = [1.0, 3.0]\n'
    allowed = CampaignSpec.from_toml_str(text, allow_import=["test_campaign"])
    rows = run_campaign(allowed, tmp_path / "a", workers=2, report=False).rows
    assert sorted(r["twice"] for r in rows) == [2.0, 6.0]
    # The function itself, from Python: the same rows, the spec written with its name.
    direct = CampaignSpec(experiment=tiny, grid={"value": [1.0, 3.0]})
    same = run_campaign(direct, tmp_path / "b", workers=1, report=False).rows
    assert _comparable(same) == _comparable(rows)
    assert 'experiment = "test_campaign:tiny"' in (tmp_path / "b" / "spec.toml").read_text()
    # From the command line with --allow-import.
    path = tmp_path / "spec.toml"
    path.write_text(text)
    out = tmp_path / "cli"
    argv = ["sweep", str(path), "--out", str(out), "--allow-import", "test_campaign"]
    assert main(argv) == 0, capsys.readouterr().err
    assert _comparable(read_rows(out / "results.parquet")) == _comparable(rows)


def test_a_campaign_whose_rows_raised_exits_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "spec.toml"
    path.write_text('experiment = "test_campaign:broken"\nreplicates = 1\n')
    out = tmp_path / "out"
    argv = ["sweep", str(path), "--out", str(out), "--allow-import", "test_campaign"]
    assert main(argv) == 3
    text = capsys.readouterr().out
    assert "1 rows raised an error or crashed" in text
    assert read_rows(out / "results.parquet")[0]["status"] == "error"


def test_an_empty_spec_is_refused() -> None:
    with pytest.raises(InvalidParamsError, match="empty"):
        CampaignSpec.from_toml_str("")
    with pytest.raises(InvalidParamsError, match="empty"):
        CampaignSpec.from_dict({})


@pytest.mark.parametrize("guarded", [False, True])
def test_a_script_without_the_main_guard_is_refused_at_once(tmp_path: Path, guarded: bool) -> None:
    """The README's snippet pasted into a script: without the guard the worker processes would
    run the script again; the call is refused at once, naming the guard. With it, it runs."""
    call = (
        "run_campaign(CampaignSpec(experiment='hover', fixed={'duration': 0.3, 'settle': 0.1}),"
        f" {str(tmp_path / 'out')!r}, workers=2, report=False)"
    )
    body = f'if __name__ == "__main__":\n    {call}\n' if guarded else f"{call}\n"
    script = tmp_path / "campaign_script.py"
    script.write_text("from hydrus_pivot.campaign import CampaignSpec, run_campaign\n\n" + body)
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    if guarded:
        assert r.returncode == 0, r.stderr
        assert len(read_rows(tmp_path / "out" / "results.parquet")) == 1
        return
    assert r.returncode != 0
    assert 'if __name__ == "__main__":' in r.stderr and "line 3" in r.stderr, r.stderr
    assert time.perf_counter() - t0 < 30 and not (tmp_path / "out").exists()
