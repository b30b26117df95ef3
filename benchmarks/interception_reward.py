"""What does an interception do to the usual reward r_usu (Eq. 13)? A diagnostic.

    python benchmarks/interception_reward.py [--cases 1v2,2v3,3v5] [--k-alphas 2,1,0.5,0.25]
                                             [--episodes 400] [--preset 2v3]

`greedy` plays training seeds; for every step in which an intruder is intercepted, the
change of r_usu of each defender still running, from the step before to that step, is
collected (steps that end the episode excluded; an intruder damaged by anything counts; nearly always a defender).
When the nearest intruder i~ is intercepted, i~ switches to a farther one: the
pursuit terms k_alpha(|rho_i~,c| - |rho_i,i~|) fall while D_j of the intercepted one rises
to 1 (weight 1/n_int). A negative mean says r_usu, and every step after it, pays less for
intercepting than for shadowing the intruder. (With one intruder the interception ends the
episode, so 1v1 has no such step.)
"""

from __future__ import annotations

import argparse

import torch

from mrpm_cli import rng
from mrpm_cli.config import build_config
from mrpm_cli.policies.scripted import make_scripted
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play


def interception_jumps(case: str, preset: str, k_alpha: float, episodes: int) -> torch.Tensor:
    """r_usu(k) - r_usu(k-1) of every running defender at every interception step k."""
    cfg = build_config(preset, case, [f"reward.k_alpha={k_alpha}"])
    env = MRPE(cfg.scene, "cpu")
    res = play(env, make_scripted("greedy", cfg.scene), rng.train_seeds(0, 0, episodes),
               cfg.reward, keep_terms=True, record=True)
    nd = cfg.scene.n_def
    run = res.record.running[:, :, nd:]  # (B, K+1, n_int)
    left = run[:, :-1] & ~run[:, 1:]  # intruder j stops running in step k
    damaged = (left & ~res.final_state.arrived[:, None, :]).any(-1)  # (B, K): an interception
    damaged &= run[:, 1:].any(-1)  # ... after which the episode goes on
    usual, mask = res.terms.usual, res.terms.mask  # (B, K, n_def)
    step = torch.zeros_like(damaged)
    step[:, 1:] = damaged[:, 1:]  # needs a step before it
    both = step[..., None] & mask & torch.roll(mask, 1, dims=1)
    jump = usual - torch.roll(usual, 1, dims=1)
    return jump[both]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="1v2,2v3,3v5")
    ap.add_argument("--k-alphas", default="2,1,0.5,0.25")
    ap.add_argument("--episodes", type=int, default=400)
    ap.add_argument("--preset", default="2v3")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"# greedy on {args.episodes} training episodes per row, preset {args.preset}")
    print("| case | k_alpha | r_usu change at interception steps: mean | median | share < 0 | steps |")
    print("|---|---|---|---|---|---|")
    for case in args.cases.split(","):
        for k in (float(x) for x in args.k_alphas.split(",")):
            j = interception_jumps(case, args.preset, k, args.episodes)
            print(f"| {case} | {k:g} | {j.mean():+.3f} | {j.median():+.3f} | "
                  f"{(j < 0).float().mean():.0%} | {j.numel()} |", flush=True)


if __name__ == "__main__":
    main()
