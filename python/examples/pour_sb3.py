"""A model-free agent on the pouring task through its Gymnasium environment: Stable-Baselines3's
SAC on ``nnddp/Pour-v0`` (two decisions per episode, the authors' reward), to set beside the
on-line learner's 40 episodes (README). Needs PyTorch and stable-baselines3.

    python python/examples/pour_sb3.py --episodes 1000 --out out/pour_sb3

Writes ``episodes.csv`` (return and spilled particles per training episode), ``summary.json``
and, with matplotlib, ``return.png``; prints the summary as its last line.
"""

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

import nnddp  # noqa: F401  (registers nnddp/Pour-v0)
from _outputs import finish, pyplot, write_csv


class Episodes(BaseCallback):
    """Records each finished episode's return and spill."""

    def __init__(self):
        super().__init__()
        self.rows, self.ret = [], 0.0

    def _on_step(self) -> bool:
        self.ret += float(self.locals["rewards"][0])
        if self.locals["dones"][0]:
            out = self.locals["infos"][0].get("outcome", {})
            self.rows.append({"episode": len(self.rows), "return": self.ret,
                              "spilled_particles": out.get("spilled_particles", float("nan"))})
            if len(self.rows) % 100 == 0:
                last = np.mean([r["return"] for r in self.rows[-100:]])
                print(f"episode {len(self.rows)}: mean return of the last 100 {last:.3f}", file=sys.stderr, flush=True)
            self.ret = 0.0
        return True


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("out/pour_sb3"))
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    env = gym.make("nnddp/Pour-v0")
    model = SAC("MlpPolicy", env, seed=args.seed, learning_starts=100, verbose=0, device="cpu")
    log = Episodes()
    model.learn(total_timesteps=2 * args.episodes, callback=log)
    rows = log.rows
    write_csv(args.out / "episodes.csv", rows)
    last = rows[-100:]
    first_at_optimum = next((r["episode"] for r in rows if r["return"] > -0.05), None)
    summary = {"agent": "stable-baselines3 SAC (defaults, learning_starts 100)", "episodes": len(rows),
               "last100_return_mean": float(np.mean([r["return"] for r in last])),
               "last100_spill_free": float(np.mean([r["spilled_particles"] == 0 for r in last])),
               "first_episode_above_minus_0_05": first_at_optimum}
    plt = pyplot()
    if plt is not None:
        ret = np.array([r["return"] for r in rows])
        smooth = np.convolve(ret, np.ones(50) / 50, mode="valid")
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(ret, color="0.8", lw=0.6)
        ax.plot(np.arange(len(smooth)) + 49, smooth, color="C0", label="moving mean of 50")
        ax.set(xlabel="episode", ylabel="return", title="SAC on nnddp/Pour-v0")
        ax.legend()
        fig.savefig(args.out / "return.png", dpi=120, bbox_inches="tight")
    finish(args.out, summary)


if __name__ == "__main__":
    main()
