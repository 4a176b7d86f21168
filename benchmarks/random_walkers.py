"""Reliability run: many random walkers and guesses, counted by outcome.

`python benchmarks/random_walkers.py --n 10000 --seed 0` draws GB/T-like walkers
(thigh/shank masses, shank length, foot radius and slope each scaled by U(0.9, 1.1))
and guesses (the GB/T gait state scaled by U(0.85, 1.15) per entry), solves each with
`find_gait(throw=False)`, and counts the outcomes. A "bad" point is one whose result
says success while a gait number is non-finite, or the residual / energy balance is
off, or whose failure carries a finite number: there must be none.
"""

import argparse
import collections
import dataclasses
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxwalk as jw  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    rng = np.random.default_rng(args.seed)
    base = jw.presets.gb_female()
    x_star = np.asarray(jw.find_gait(base).state)
    counts = collections.Counter()
    bad = []
    t0 = time.perf_counter()
    for i in range(args.n):
        s = rng.uniform(0.9, 1.1, size=5)
        model = dataclasses.replace(
            base,
            thigh_mass=base.thigh_mass * s[0],
            shank_mass=base.shank_mass * s[1],
            shank_length=base.shank_length * s[2],
            foot_radius=base.foot_radius * s[3],
            slope=base.slope * s[4],
        )
        guess = x_star * rng.uniform(0.85, 1.15, size=3)
        g = jw.find_gait(model, guess=guess, throw=False)
        msg = jw.RESULTS[g.result] or "verified gait"
        counts[msg] += 1
        nums = np.array([g.speed, g.step_time, g.step_length, g.spectral_radius])
        if msg == "verified gait":
            if not (
                np.all(np.isfinite(nums))
                and float(g.residual) < 1e-7
                and abs(float(g.energy_error)) < 1e-6
            ):
                bad.append((i, "success with a bad number"))
        elif np.any(np.isfinite(nums)):
            bad.append((i, "failure with a finite number"))
        if (i + 1) % 1000 == 0:
            print(
                f"{i + 1} points, {time.perf_counter() - t0:.0f} s, bad {len(bad)}: "
                + "; ".join(f"{c} {m[:30]}" for m, c in counts.most_common()),
                flush=True,
            )
    print(
        f"\n{args.n} random walkers (seed {args.seed}), {time.perf_counter() - t0:.0f} s"
    )
    for msg, c in counts.most_common():
        print(f"{c:>7}  {msg}")
    print(f"bad points (NaN-with-success or number-with-failure): {len(bad)}")
    for b in bad[:20]:
        print("  ", b)


if __name__ == "__main__":
    main()
