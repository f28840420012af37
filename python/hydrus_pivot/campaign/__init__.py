"""Campaigns: an experiment over factor grids, random draws and seeds, on every core or a Ray
cluster, into one queryable table.

A :class:`CampaignSpec` (TOML or Python) names the experiment, fixed overrides, factors and a
campaign seed; :func:`run_campaign` runs its rows (each with a run seed derived from the row)
on local worker processes or Ray and writes ``results.parquet``, ``spec.toml``,
``summary.json`` and the success maps (:func:`draw_report`)::

    from hydrus_pivot.campaign import CampaignSpec, run_campaign

    spec = CampaignSpec(grid={"box.mass": [0.8, 1.0, 1.2], "box.mu": [0.4, 0.7]}, replicates=2)
    result = run_campaign(spec, "runs/mass-mu")
    print(result.summary["success_rate"])

The command line is ``hydrus-pivot sweep SPEC.toml`` (:mod:`.command`); factor names are
listed in :mod:`.factors`.
"""

from .factors import build_kwargs, known_factors
from .presets import PRESETS, preset
from .report import draw_report, success_map
from .results import TIMING_COLUMNS, read_rows
from .runner import CampaignResult, run_campaign
from .spec import CampaignSpec, Draw, Row, run_seed

__all__ = [
    "PRESETS",
    "TIMING_COLUMNS",
    "CampaignResult",
    "CampaignSpec",
    "Draw",
    "Row",
    "build_kwargs",
    "draw_report",
    "known_factors",
    "preset",
    "read_rows",
    "run_campaign",
    "run_seed",
    "success_map",
]
