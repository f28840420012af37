"""Roll out the model-based baseline and a random policy in ``HydrusPivot-v0``.

The baseline is the zero residual (``action_mode="residual"``): the pivot mission's own
controller. The random policy draws each residual uniformly from the action space. Both fly the
same seeds; the script prints their mean returns and success rates on one line.

Usage: python examples/rl_random_and_baseline.py [OUT_DIR] [--episodes N]
Writes OUT_DIR/returns.json (every episode's return and success). Needs the ``rl`` extra:
``pip install hydrus-pivot[rl]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

try:
    import gymnasium as gym
except ImportError:
    sys.exit("this example needs the [rl] extra (Gymnasium): pip install 'hydrus-pivot[rl]'")

import hydrus_pivot  # noqa: F401  (registers HydrusPivot-v0)
from hydrus_pivot.envs import rollout
from hydrus_pivot.jsonio import write_json


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="output folder (default: a new temp dir)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per policy")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="hydrus_pivot_"))
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make("HydrusPivot-v0", time_limit=30.0)
    env.action_space.seed(0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    seeds = range(args.episodes)
    baseline = [rollout(env, s, lambda: zero) for s in seeds]
    random = [rollout(env, s, env.action_space.sample) for s in seeds]
    env.close()

    def summary(rows: list[tuple[float, bool]]) -> tuple[float, float]:
        return float(np.mean([r for r, _ in rows])), float(np.mean([ok for _, ok in rows]))

    (b_ret, b_ok), (r_ret, r_ok) = summary(baseline), summary(random)
    write_json(
        out / "returns.json",
        {
            name: [
                {"seed": s, "return": r, "success": ok}
                for s, (r, ok) in zip(seeds, rows, strict=True)
            ]
            for name, rows in (("baseline", baseline), ("random", random))
        },
    )
    print(f"wrote {out / 'returns.json'}", file=sys.stderr)
    print(
        f"rl_random_and_baseline: episodes={args.episodes} baseline_return={b_ret:.2f} "
        f"baseline_success={b_ok:.2f} random_return={r_ret:.2f} random_success={r_ok:.2f}"
    )


if __name__ == "__main__":
    main()
