"""Stable-Baselines3 PPO on ``rampmerge/Merge-v0``: the merge task as any Gymnasium user trains it.

    python experiments/interop/sb3_ppo.py [--steps 4096] [--v2x] [--lateral-only] [--seed 0]

Trains SB3's PPO (MlpPolicy, CPU) for ``--steps`` environment steps and prints the mean episode return and the
outcomes it saw. Interop proof, not a tuned training: the toolkit's own trainer is ``rampmerge train``.
"""

from __future__ import annotations

import argparse
import collections

import gymnasium

import rampmerge.envs  # noqa: F401  (registers rampmerge/Merge-v0)


class Outcomes(gymnasium.Wrapper):
    """Counts ``info["outcome"]`` at the end of each episode."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.counts: collections.Counter[str] = collections.Counter()

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            self.counts[info.get("outcome", "")] += 1
        return obs, reward, terminated, truncated, info


def train(steps: int, seed: int, v2x: bool, lateral_only: bool, n_steps: int = 512) -> tuple[float, dict[str, int]]:
    """Train and return (mean episode return over the last episodes, outcome counts)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    config = {"sim": {"duration_s": 40.0}}
    if v2x:
        config["beliefs"] = {"mode": "v2x"}
    env = Outcomes(Monitor(gymnasium.make("rampmerge/Merge-v0", config=config, lateral_only=lateral_only)))
    try:
        model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=64, seed=seed, device="cpu", verbose=0)
        model.learn(total_timesteps=steps)
        returns = env.env.get_episode_rewards()
        mean = float(sum(returns[-20:]) / len(returns[-20:])) if returns else float("nan")
        return mean, dict(env.counts)
    finally:
        env.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4096)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--v2x", action="store_true", help="beliefs.mode = v2x (SB-SPS)")
    parser.add_argument("--lateral-only", action="store_true", help="steering only; CACC keeps the speed")
    args = parser.parse_args()
    mean, counts = train(args.steps, args.seed, args.v2x, args.lateral_only)
    print(f"SB3 PPO, {args.steps} steps: mean return of the last episodes {mean:.2f}; outcomes {counts}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
