"""Compile (first call) and warm timings of find_gait and sensitivity.

Run: `python benchmarks/core_timings.py [--repeats N]`. Prints the machine, then the
first-call time (trace + compile + run) and the median warm time of each entry point
on the GB/T preset. Compare numbers only within one run on one machine.
"""

import argparse
import os
import platform
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import jaxwalk as jw  # noqa: E402


def timed(fn, repeats):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        warm.append(time.perf_counter() - t0)
    return first, statistics.median(warm)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    )
    print(f"jax {jax.__version__}, device {jax.devices()[0]}")
    walker = jw.presets.gb_female()
    print(f"{'entry point':<36}{'first call s':>14}{'warm ms':>12}")

    def report(name, fn):
        first, warm = timed(fn, args.repeats)
        print(f"{name:<36}{first:>14.2f}{warm * 1e3:>12.2f}")

    # The first row is the cold start: nothing has been compiled yet.
    report("find_gait (default guess)", lambda: jw.find_gait(walker).speed)
    gait = jw.find_gait(walker)
    report(
        "sensitivity speed (12 fields)",
        lambda: jw.sensitivity(walker, guess=gait).value,
    )
    report(
        "sensitivity spectral radius",
        lambda: jw.sensitivity(walker, "spectral_radius", guess=gait).value,
    )


if __name__ == "__main__":
    main()
