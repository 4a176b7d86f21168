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

Seeds: `--seeds 1,2,3,11,12` runs several, reporting each and, separately, the
tuning seeds (`TUNING_SEEDS`: the ones whose misses chose retries) and the held-out
seeds (`HELD_OUT_SEEDS`: fixed before their results were seen, and never tuned
on). `--record DIR` and `--before DIR` hold one `seed-S.json` per seed. The SciPy
side does not depend on jaxwalk's version and takes most of the time: `--scipy DIR`
keeps its outcomes (`scipy-S-N.json`) and reuses them on the next run.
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
#: Seeds whose misses chose `find_gait`'s retries (docs/reliability.md).
TUNING_SEEDS = (1, 2, 3)
#: Seeds fixed before any of their results was seen; no retry is chosen on them.
HELD_OUT_SEEDS = (11, 12)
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


def draws(seed, n):
    """The `n` walkers and starts of `seed`, in order (`draw`)."""
    rng = np.random.default_rng(seed)
    base = jw.presets.gb_female()
    for _ in range(n):
        yield draw(rng, base)


def _seeds(text):
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--seeds takes integers separated by commas, e.g. 1,2,3; got {text!r}"
        ) from None


def _group(seed):
    if seed in HELD_OUT_SEEDS:
        return "held-out"
    return "tuning" if seed in TUNING_SEEDS else "other"


def record(seeds, n, folder):
    """Solve every draw with this version's `find_gait` (no other keyword) and write
    `[ok, state, seconds]` per walker to `folder/seed-S.json`: the "before" side of
    a comparison, and the time each walker takes without the SciPy side."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for seed in seeds:
        rows = []
        for model, start in draws(seed, n):
            t0 = time.perf_counter()
            g = jw.find_gait(model, start, throw=False)
            g.speed.block_until_ready()
            ok = bool(g.result == jw.RESULTS.successful)
            rows.append([ok, np.asarray(g.state).tolist(), time.perf_counter() - t0])
        (folder / f"seed-{seed}.json").write_text(json.dumps(rows))
        t = np.asarray([r[2] for r in rows[1:]])  # the first pays the compile
        print(
            f"seed {seed}: recorded {sum(r[0] for r in rows)} verified of {n}; "
            f"{1e3 * np.median(t):.1f} ms median, {1e3 * t.mean():.1f} ms mean"
        )
    return 0


def _scipy_side(sb, seed, n, folder):
    """`[success, state, seconds]` of the SciPy baseline on each draw of `seed`,
    from `folder/scipy-S-N.json` when it is there (else computed and kept)."""
    path = Path(folder) / f"scipy-{seed}-{n}.json" if folder else None
    if path is not None and path.exists():
        return json.loads(path.read_text())
    rows = []
    for model, start in draws(seed, n):
        params = sb.params_from_model(model)
        t0 = time.perf_counter()
        try:
            ref = sb.find_gait(params, guess=start)
        except Exception:  # noqa: BLE001 (a failed SciPy run is no evidence)
            ref = None
        ok = ref is not None and bool(ref.success)
        state = np.asarray(ref.state).tolist() if ok else None
        rows.append([ok, state, time.perf_counter() - t0])
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(rows))
    return rows


def run_seed(sb, seed, n, earlier, scipy_rows):
    """One seed's walkers through jaxwalk now, before and SciPy: a dict of counts,
    times, misses and false successes."""
    limit = jw.Integrator().max_contact_angle
    counts = collections.Counter()
    outcomes = collections.Counter()
    times = {"now": [], "before": [], "scipy": []}
    no_gait = {"now": [], "before": []}
    missed, false, arcs, miss_rows = [], [], [], []
    for i, (model, start) in enumerate(draws(seed, n)):
        t0 = time.perf_counter()
        now = jw.find_gait(model, start, throw=False)
        now.speed.block_until_ready()
        t_now = time.perf_counter() - t0
        times["now"].append(t_now)
        if earlier is not None:
            ok_old, old_state, old_time = earlier[i]
            times["before"].append(old_time)
        else:
            ok_old, old_state, old_time = False, None, math.nan
        params = sb.params_from_model(model)
        ok_sp, sp_state, sp_time = scipy_rows[i]
        times["scipy"].append(sp_time)
        ok_now = bool(now.ok)
        ok_ref = ok_sp and bool(jw.find_gait(model, sp_state, throw=False).ok)
        old_gait = jw.find_gait(model, old_state, throw=False) if ok_old else None
        old_plausible = ok_old and bool(old_gait.ok)
        exists = ok_now or old_plausible or ok_ref
        if not exists:
            no_gait["now"].append(t_now)
            no_gait["before"].append(old_time)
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
            found = sp_state if ok_ref else old_state
            miss_rows.append(
                dict(
                    seed=seed,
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
            print(f"seed {seed}, {i + 1} walkers: {dict(counts)}", flush=True)
    return dict(
        counts=counts,
        outcomes=outcomes,
        times=times,
        no_gait=no_gait,
        missed=missed,
        false=false,
        arcs=arcs,
        miss_rows=miss_rows,
    )


def _ms(values, how):
    v = np.asarray([t for t in values if np.isfinite(t)], float)
    if v.size == 0:
        return "-"
    return f"{1e3 * (np.median(v) if how == 'median' else v.mean()):.1f} ms"


def report(title, runs):
    """Print the counts of `runs` (`run_seed` dicts) pooled."""
    counts = collections.Counter()
    outcomes = collections.Counter()
    times = collections.defaultdict(list)
    no_gait = collections.defaultdict(list)
    false, arcs, missed = [], [], []
    for seed, r in runs:
        counts.update(r["counts"])
        outcomes.update(r["outcomes"])
        for k, v in r["times"].items():
            # The first walker of a run pays the compile.
            times[k].extend(v[1:])
        for k, v in r["no_gait"].items():
            no_gait[k].extend(v)
        false.extend((seed, *f) for f in r["false"])
        arcs.extend(r["arcs"])
        missed.extend((seed, *m) for m in r["missed"])
    n = sum(len(r["times"]["now"]) for _, r in runs)
    print(f"\n{title}: {n} random walkers")
    for k, v in counts.items():
        print(f"  {k:<36}{v:>6}")
    rate = counts["found"] / max(counts["exists"], 1)
    rate_before = counts["found before"] / max(counts["exists"], 1)
    print(f"  find rate now                       {100 * rate:6.1f} %")
    print(f"  find rate before                    {100 * rate_before:6.1f} %")
    print(f"  false successes                     {len(false):>6}")
    for k, v in times.items():
        print(
            f"  time per walker, {k:<7} median {_ms(v, 'median'):>9}, "
            f"mean {_ms(v, 'mean'):>9}"
        )
    for k, v in no_gait.items():
        print(
            f"  walkers without a gait ({len(v)}), {k:<7} median "
            f"{_ms(v, 'median'):>9}, mean {_ms(v, 'mean'):>9}"
        )
    if arcs:
        q = np.quantile(arcs, [0.0, 0.5, 0.9, 0.99, 1.0])
        print(
            "  foot arc of gaits verified before (rad): min {:.3f}, median {:.3f}, "
            "90% {:.3f}, 99% {:.3f}, max {:.3f}".format(*q)
        )
    print("  outcomes now:")
    for k, v in outcomes.most_common():
        print(f"    {v:>5}  {k}")
    print(f"  missed (seed, walker, result): {missed[:20]}")
    print(f"  false successes: {false[:10]}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=600)
    p.add_argument(
        "--seeds",
        type=_seeds,
        default=[*TUNING_SEEDS, *HELD_OUT_SEEDS],
        help="comma-separated seeds (default: the tuning and the held-out ones)",
    )
    p.add_argument("--seed", type=int, help="one seed (as --seeds S)")
    p.add_argument("--record", metavar="DIR", help="only solve; write the outcomes")
    p.add_argument("--before", metavar="DIR", help="outcomes of an earlier version")
    p.add_argument("--scipy", metavar="DIR", help="keep and reuse SciPy's outcomes")
    p.add_argument("--misses", metavar="FILE", help="write the missed walkers as JSON")
    args = p.parse_args(argv)
    seeds = [args.seed] if args.seed is not None else args.seeds
    if args.record:
        return record(seeds, args.n, args.record)
    sb = _baseline()
    runs = []
    for seed in seeds:
        earlier = None
        if args.before:
            earlier = json.loads((Path(args.before) / f"seed-{seed}.json").read_text())
        scipy_rows = _scipy_side(sb, seed, args.n, args.scipy)
        r = run_seed(sb, seed, args.n, earlier, scipy_rows)
        runs.append((seed, r))
        report(f"seed {seed} ({_group(seed)})", [(seed, r)])
    for group in ("tuning", "held-out", "other"):
        chosen = [(s, r) for s, r in runs if _group(s) == group]
        if chosen and len(runs) > 1:
            report(f"{group} seeds {[s for s, _ in chosen]}", chosen)
    if args.misses:
        rows = [row for _, r in runs for row in r["miss_rows"]]
        Path(args.misses).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
