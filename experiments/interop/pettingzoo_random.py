"""A random PettingZoo rollout of one full merge episode: every merging vehicle is an agent from P to O.

    python experiments/interop/pettingzoo_random.py [--seed 1] [--v2x]

Prints how many agents took part, their outcomes and the summed rewards.
"""

from __future__ import annotations

import argparse
import collections

from rampmerge.envs import MergeParallelEnv


def rollout(seed: int, v2x: bool) -> tuple[int, dict[str, int], float]:
    config = {"beliefs": {"mode": "v2x"}} if v2x else None
    env = MergeParallelEnv(config=config)
    try:
        observations, _ = env.reset(seed=seed)
        seen: set[str] = set(observations)
        outcomes: collections.Counter[str] = collections.Counter()
        total = 0.0
        for agent in env.possible_agents:
            env.action_space(agent).seed(seed)
        while env.agents:
            actions = {agent: env.action_space(agent).sample() for agent in env.agents}
            observations, rewards, terminations, truncations, infos = env.step(actions)
            seen |= set(observations)
            total += float(sum(rewards.values()))
            for agent in rewards:
                if terminations[agent] or truncations[agent]:
                    outcomes[infos[agent].get("outcome", "")] += 1
        return len(seen), dict(outcomes), total
    finally:
        env.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--v2x", action="store_true")
    args = parser.parse_args()
    agents, outcomes, total = rollout(args.seed, args.v2x)
    print(f"PettingZoo random rollout, seed {args.seed}: {agents} agents, outcomes {outcomes}, reward {total:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
