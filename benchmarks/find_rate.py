"""Find rate: how many of the gaits that exist does `find_gait` find, and are they real?

`python benchmarks/find_rate.py --n 600 --seed 1` draws walkers far from the GB/T
preset (each of the eight segment fields and the foot radius scaled by U(0.7, 1.3),
slope U(0.10, 0.24), a hip mass U(0, 5) kg on half of them; draws that break a
parameter rule are redrawn) and starts (the default guess; on half of them each
entry scaled by U(0.9, 1.1)). For each walker it runs, from the same start:

- jaxwalk as it is (`DampedNewton`, the plausibility limit on);
- jaxwalk "before": the results of an earlier jaxwalk on the same draws, recorded
  with `--record FILE` by running this script against that version, given with
  `--before FILE` (each recorded gait is re-verified by today's checks);
- the independent SciPy baseline (`scipy_baseline.find_gait`: `root(hybr)`, Powell's
  globalised dogleg), whose state jaxwalk then verifies (`find_gait` from it).

A gait *exists* when any of these ends in a gait that jaxwalk verifies with the
limit on. The find rate is jaxwalk's verified count over that. A *false success* is
a verified gait whose state the SciPy stride map does not return to (residual over
1e-7) or whose speed differs from SciPy's by more than 1e-6 relative. An
*implausible* gait is a verified one that uses more foot arc than the limit.
`--misses FILE` writes each walker that has a gait jaxwalk missed (its fields,
start, the gait's state and jaxwalk's result) as JSON, to study them.
"""

import argparse
import collections
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxwalk as jw  # noqa: E402

HERE = Path(__file__).resolve().parent
SEGMENT = (
    "thigh_mass thigh_length thigh_com thigh_inertia shank_mass shank_length "
    "shank_com shank_inertia foot_radius"
).split()


def _baseline():
    # The SciPy baseline, loaded as run.py loads it (benchmarks/ is not a package).
    sys.path.insert(0, str(HERE))
    from run import load_baseline

    return load_baseline()


def draw(rng, base):
    """A random walker (redrawn until it obeys the parameter rules) and a start."""
    while True:
        fields = {f: float(getattr(base, f)) * rng.uniform(0.7, 1.3) for f in SEGMENT}
        fields["slope"] = rng.uniform(0.10, 0.24)
        fields["hip_mass"] = rng.uniform(0.0, 5.0) if rng.random() < 0.5 else 0.0
        try:
            model = dataclasses.replace(base, **fields)
        except ValueError:
            continue
        start = np.asarray(model.default_guess())
        if rng.random() < 0.5:
            start = start * rng.uniform(0.9, 1.1, size=3)
        return model, start


def record(args):
    """Solve every draw with this version's `find_gait` (no other keyword) and write
    `[ok, state, seconds]` per walker as JSON: the "before" side of a comparison."""
    rng = np.random.default_rng(args.seed)
    base = jw.presets.gb_female()
    rows = []
    for _ in range(args.n):
        model, start = draw(rng, base)
        t0 = time.perf_counter()
        g = jw.find_gait(model, start, throw=False)
        ok = bool(g.result == jw.RESULTS.successful)
        rows.append([ok, np.asarray(g.state).tolist(), time.perf_counter() - t0])
    Path(args.record).write_text(json.dumps(rows))
    print(f"recorded {sum(r[0] for r in rows)} verified of {args.n}")
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=600)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--record", metavar="FILE", help="only solve; write the outcomes")
    p.add_argument("--before", metavar="FILE", help="outcomes of an earlier version")
    p.add_argument("--misses", metavar="FILE", help="write the missed walkers as JSON")
    args = p.parse_args(argv)
    if args.record:
        return record(args)
    sb = _baseline()
    rng = np.random.default_rng(args.seed)
    base = jw.presets.gb_female()
    earlier = json.loads(Path(args.before).read_text()) if args.before else None
    limit = jw.Integrator().max_contact_angle
    counts = collections.Counter()
    outcomes = collections.Counter()
    times = {"now": [], "before": [], "scipy": []}
    missed, false, arcs, miss_rows = [], [], [], []
    for i in range(args.n):
        model, start = draw(rng, base)
        t0 = time.perf_counter()
        now = jw.find_gait(model, start, throw=False)
        now.speed.block_until_ready()
        times["now"].append(time.perf_counter() - t0)
        if earlier is not None:
            ok_old, old_state, old_time = earlier[i]
            times["before"].append(old_time)
        else:
            ok_old, old_state = False, None
        params = sb.params_from_model(model)
        t0 = time.perf_counter()
        try:
            ref = sb.find_gait(params, guess=start)
        except Exception:  # noqa: BLE001 (a failed SciPy run is no evidence)
            ref = None
        times["scipy"].append(time.perf_counter() - t0)
        ok_now = bool(now.ok)
        ok_ref = False
        if ref is not None and ref.success:
            ok_ref = bool(jw.find_gait(model, ref.state, throw=False).ok)
        old_gait = jw.find_gait(model, old_state, throw=False) if ok_old else None
        old_plausible = ok_old and bool(old_gait.ok)
        exists = ok_now or old_plausible or ok_ref
        counts["exists"] += exists
        counts["found"] += ok_now
        counts["found before"] += old_plausible
        counts["verified before"] += ok_old
        if ok_old:
            lax = jw.Integrator(max_contact_angle=math.pi / 2)
            arc = float(
                jw.find_gait(model, old_state, throw=False, integrator=lax).foot_arc
            )
            counts["implausible before"] += arc > limit
            arcs.append(arc)
        counts["scipy found (verified by jaxwalk)"] += ok_ref
        if exists and not ok_now:
            missed.append((i, jw.RESULTS[now.result][:60]))
            found = ref.state if ok_ref else old_state
            miss_rows.append(
                dict(
                    index=i,
                    model=jw.model_to_dict(model),
                    start=np.asarray(start).tolist(),
                    gait=np.asarray(found).tolist(),
                    result=jw.RESULTS[now.result],
                )
            )
        outcomes[jw.RESULTS[now.result][:70] or "verified"] += 1
        if ok_now:
            s = sb.stride(params, np.asarray(now.state))
            residual = float(np.max(np.abs(s.x - np.asarray(now.state))))
            v = s.step_length * math.cos(params["slope"]) / s.step_time
            if not (residual < 1e-7 and abs(v - float(now.speed)) < 1e-6 * v):
                false.append((i, residual, v, float(now.speed)))
            counts["implausible now"] += float(now.foot_arc) > limit
        if (i + 1) % 100 == 0:
            print(f"{i + 1} walkers: {dict(counts)}", flush=True)
    n = args.n
    print(f"\n{n} random walkers (seed {args.seed})")
    for k, v in counts.items():
        print(f"  {k:<36}{v:>6}")
    rate = counts["found"] / max(counts["exists"], 1)
    rate_before = counts["found before"] / max(counts["exists"], 1)
    print(f"  find rate now                       {100 * rate:6.1f} %")
    print(f"  find rate before                    {100 * rate_before:6.1f} %")
    print(f"  false successes                     {len(false):>6}")
    for k, v in times.items():
        print(f"  time per walker, {k:<19}{1e3 * np.median(v):6.1f} ms (median)")
    if arcs:
        q = np.quantile(arcs, [0.0, 0.5, 0.9, 0.99, 1.0])
        print(
            "  foot arc of gaits verified before (rad): min {:.3f}, median {:.3f}, "
            "90% {:.3f}, 99% {:.3f}, max {:.3f}".format(*q)
        )
        edges = [0, 0.6, 0.8, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, math.pi / 2]
        hist, _ = np.histogram(arcs, bins=edges)
        print(
            "  histogram: "
            + ", ".join(
                f"{a:.1f}-{b:.2f}: {h}"
                for a, b, h in zip(edges[:-1], edges[1:], hist, strict=True)
            )
        )
    print("  outcomes now:")
    for k, v in outcomes.most_common():
        print(f"    {v:>5}  {k}")
    print(f"  missed (exists, not found now): {missed[:20]}")
    print(f"  false successes: {false[:10]}")
    if args.misses:
        Path(args.misses).write_text(json.dumps(miss_rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
