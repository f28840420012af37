"""Read a run's Rerun recording (``run.rrd``) back and plot one signal with matplotlib.

A pivot run's ``RunResult.save`` (and ``hydrus-pivot pivot --out DIR``) writes ``run.rrd``:
the 3-D scene under ``/world/...`` and time series under ``/plots/...``, all on the
``sim_time`` timeline. This script makes such a run (or reads the one you pass with ``--rrd``),
lists the entities, and plots the true and the estimated box angle over time (in a cooperative
run's recording, ``hydrus-pivot cooperative``, each robot's estimate).

Usage: python examples/read_rrd.py [OUT_DIR] [--rrd PATH/run.rrd]
Writes OUT_DIR/box_angle.png (and OUT_DIR/run when no --rrd is given); prints one summary line.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from rerun.chunk import RrdReader

# Plots go to files: the non-interactive backend works without a display.
matplotlib.use("Agg")


def read_scalar(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and values of a scalar series ``entity`` in the recording at ``path``."""
    times, values = [], []
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        # sim_time is an Arrow duration (ns); each Scalars row is a list of one float.
        t = batch.column("sim_time").cast("int64").to_numpy()
        v = batch.column("Scalars:scalars").flatten().to_numpy()
        times.append(t * 1e-9)
        values.append(v)
    if not times:
        raise SystemExit(f"no scalar series {entity!r} in {path}")
    t, v = np.concatenate(times), np.concatenate(values)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="output folder (default: a new temp dir)")
    parser.add_argument("--rrd", help="an existing run.rrd (default: run the pivot mission)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="hydrus_pivot_"))
    out.mkdir(parents=True, exist_ok=True)

    if args.rrd:
        rrd = Path(args.rrd)
    else:
        from hydrus_pivot.experiments import pivot

        rrd = pivot.run(seed=0).save(out / "run") / "run.rrd"

    entities = sorted(
        {str(c.entity_path) for c in RrdReader(str(rrd)).store().stream().to_chunks()}
    )
    print(f"{rrd}: {len(entities)} entities, e.g. {entities[:4]}", file=sys.stderr)

    entity = "/plots/box_angle/true"  # degrees; try "/plots/thrust/rotor_1" (N)
    t, angle = read_scalar(rrd, entity)
    # The controller's estimate: one series in a pivot run, one per robot in a cooperative run
    # (under /plots/box_angle/estimated/robot_<r>).
    estimates = [e for e in entities if e.startswith("/plots/box_angle/estimated")]
    if not estimates:
        raise SystemExit(f"no box angle estimate under /plots/box_angle/estimated in {rrd}")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, angle, label="true")
    est_samples = 0
    for e in estimates:
        t_est, est = read_scalar(rrd, e)
        est_samples += len(t_est)
        who = e.removeprefix("/plots/box_angle/estimated").strip("/").replace("_", " ")
        # The controller estimates the angle from the robot's position: valid until the release.
        ax.plot(t_est, est, "--", label=f"estimated by the controller {who}".strip())
    ax.set_xlabel("sim time [s]")
    ax.set_ylabel("box angle [deg]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "box_angle.png", dpi=120)
    plt.close(fig)
    print(f"plot: {out / 'box_angle.png'}", file=sys.stderr)

    print(
        f"read_rrd: entity={entity} samples={len(t)} t_end_s={t[-1]:.2f} "
        f"final_deg={angle[-1]:.2f} max_deg={angle.max():.2f} "
        f"estimate_samples={est_samples}"
    )


if __name__ == "__main__":
    main()
