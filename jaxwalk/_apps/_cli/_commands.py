"""The commands about one gait and its walks: `gait`, `sensitivity`, `simulate`,
`walk`, `basin`, and the ones that need no walker, `reproduce` and `cache`.

pandas and matplotlib are imported by the commands that write tables and plots:
pandas alone is 0.3 s of every command's start.
"""

import json
import sys

import numpy as np

from ..._outputs import GAIT, STATE, column, json_key, jsonable
from ._answer import document, emit, header, no_gait, save_plot, write_csv, write_out
from ._arguments import UserError, integrator, parse_guess, writing

__all__ = ["cache", "gait", "reproduce", "sensitivity", "simulate", "walk", "basin"]


def gait(args, model):
    import jaxwalk as jw

    g = jw.find_gait(
        model,
        parse_guess(args.guess),
        period=args.period,
        strategy=args.strategy,
        integrator=integrator(args),
        throw=False,
    )
    if g.result != jw.RESULTS.successful:
        return no_gait(args, model, g)
    data = g.to_dict()
    write_out(args, model, {"model": jw.model_to_dict(model), "gait": data})
    emit(args, model, data, f"{header(args, model)}\n{g}")
    return 0


def sensitivity(args, model):
    import jaxwalk as jw

    sens = jw.sensitivity(
        model,
        args.output,
        guess=parse_guess(args.guess),
        period=args.period,
        strategy=args.strategy,
        integrator=integrator(args),
        throw=False,
    )
    if sens.gait.result != jw.RESULTS.successful:
        return no_gait(args, model, sens.gait)
    data = sens.to_dict()
    write_out(args, model, {"model": jw.model_to_dict(model), **data})
    emit(args, model, data, f"{header(args, model)}\n{sens}")
    return 0


def simulate(args, model):
    import jaxwalk as jw

    sim = jw.simulate(
        model, parse_guess(args.guess), steps=args.steps, integrator=integrator(args)
    )
    table = sim.table()
    if args.json:
        data = {k: jsonable(v) if k != "result" else v for k, v in table.items()}
        print(json.dumps(document(args, model, data)))
    else:
        time, length, speed, clearance = (
            table[json_key(n)]
            for n in ("step_time", "step_length", "speed", "swing_clearance")
        )
        print(
            f"{'step':>5}{'time ' + GAIT['step_time'].unit:>12}"
            f"{'length ' + GAIT['step_length'].unit:>12}"
            f"{'speed ' + GAIT['speed'].unit:>12}{'clear. mm':>11}  result"
        )
        for i in range(len(table["step"])):
            print(
                f"{table['step'][i]:>5}{time[i]:>12.6f}{length[i]:>12.6f}"
                f"{speed[i]:>12.6f}{clearance[i] * 1e3:>11.3f}  {table['result'][i]}"
            )
    return 0 if bool(np.all(np.asarray(sim.alive))) else 1


#: The longest period a walk looks for (`walk`'s default `max_period`).
_MAX_PERIOD = 8


def walk(args, model):
    import jaxwalk as jw

    if args.animate is not None and args.animate_steps < 1:
        raise UserError("--animate-steps must be >= 1")
    start = parse_guess(args.guess)
    if start is None:
        g = jw.find_gait(model, integrator=integrator(args), throw=False)
        start = jw.release_state(g) if g.ok else None
    # A short walk (a film of a few steps) still gets a classification: the
    # longest period looked for shrinks to what the kept steps can show (walk
    # needs more than 2 x max_period of them).
    transient = args.steps // 2 if args.transient is None else args.transient
    max_period = max(1, min(_MAX_PERIOD, (args.steps - transient - 1) // 2))
    w = jw.walk(
        model,
        start,
        steps=args.steps,
        transient=transient,
        max_period=max_period,
        lyapunov=args.lyapunov,
        integrator=integrator(args, jw.WALKING),
        progress=None,
    )
    if args.animate is not None:
        _film(args, model, start)
    attractor = w.kind()
    if max_period < _MAX_PERIOD and int(w.period) == 0:
        # No repeat within the few periods a short walk can show: say so rather
        # than call it aperiodic.
        attractor = (
            f"too short to classify ({args.steps - transient} steps after the "
            f"transient; {2 * _MAX_PERIOD + 1} show periods up to {_MAX_PERIOD})"
        )
    walked = int(w.steps_walked)
    data = {
        "attractor": attractor,
        "steps_walked": walked,
        json_key("mean_speed", "m/s"): float(w.mean_speed),
        "final_state": jsonable(np.asarray(w.sections)[walked - 1]) if walked else None,
    }
    if args.lyapunov:
        data["lyapunov_per_step"] = float(w.lyapunov)
        data["lyapunov_band_95"] = float(w.lyapunov_band)
    write_out(args, model, data)
    if args.csv is not None:
        import pandas as pd

        sections = np.asarray(w.sections)
        table = {
            "step": np.arange(1, len(sections) + 1),
            "completed": np.asarray(w.alive),
        }
        for name in ("step_time", "step_length", "speed"):
            table[column(name)] = np.asarray(getattr(w, name))
        for i, q in enumerate(STATE):
            table[column(q.name, q.unit)] = sections[:, i]
        write_csv(args, pd.DataFrame(table))
    text = w if attractor == w.kind() else f"{w}\n  attractor: {attractor}"
    emit(args, model, data, text)
    return 1 if bool(w.fell) else 0


def _film(args, model, start):
    """`--animate FILE`: the first `--animate-steps` steps from `start`."""
    import matplotlib

    import jaxwalk as jw

    matplotlib.use("Agg")
    sim = jw.simulate(
        model, start, steps=args.animate_steps, samples=30, integrator=integrator(args)
    )
    if not bool(np.asarray(sim.alive)[0]):
        print(
            f"jaxwalk: no film: the walker fell on its first step "
            f"({jw.RESULTS[sim.result]})",
            file=sys.stderr,
        )
        return
    jw.plot.animate(sim, model, args.animate, fps=args.fps)
    n = len(jw.plot.frames(sim, model, fps=args.fps))
    steps = int(np.sum(np.asarray(sim.alive)))
    print(f"wrote {args.animate} ({steps} steps, {n} frames)", file=sys.stderr)


def basin(args, model):
    import jaxwalk as jw

    from ... import plot

    try:
        coordinates = tuple(int(c) for c in args.coordinates.split(","))
    except ValueError:
        raise UserError(
            f"--coordinates takes two of 0,1,2 (q1, q1dot, q2dot); got "
            f"{args.coordinates!r}"
        ) from None
    g = jw.find_gait(model, parse_guess(args.guess), throw=False)
    if not bool(g.ok) or g.period != 1:
        return no_gait(args, model, g)
    b = jw.basin(model, gait=g, coordinates=coordinates, span=args.span, n=args.n)
    save_plot(args, lambda: plot.basin(b))
    data = {
        "coordinates": [STATE[i].name for i in b.coordinates],
        "values": [v.tolist() for v in b.values],
        "gait_state": jsonable(b.gait.state),
        "fraction": b.fraction(),
        "outcome": np.asarray(b.outcome).tolist(),
        "outcome_codes": {"0": "fell", "1": "settles on the gait", "2": "elsewhere"},
    }
    if args.samples:
        p, lo, hi = jw.basin_fraction(
            model, gait=g, span=args.span, samples=args.samples, seed=args.seed
        )
        data["box_fraction"] = {"fraction": p, "low_95": lo, "high_95": hi}
    write_out(args, model, data)
    text = str(b)
    if args.samples:
        text += (
            f"\n  box x*(1 ± {args.span:g}), {args.samples} random starts: "
            f"{100 * p:.1f} % settle (95 %: {100 * lo:.1f}-{100 * hi:.1f} %)"
        )
    emit(args, model, data, text)
    return 0


def reproduce(args):
    import jaxwalk as jw

    with writing(args.out_dir):
        s = jw.reproduce(
            args.out_dir,
            points=args.points,
            steps=args.steps,
            transient=args.transient,
            force=args.force,
            progress=None,
        )
    folder = args.out_dir
    print(f"wrote {len(s['files'])} files to {folder}; see {folder}/report.md")
    return 0


def cache(args):
    from ... import _cache

    if args.action == "clear":
        n = _cache.clear_cache(stale=args.stale)
        which = " of other builds" if args.stale else ""
        print(f"removed {n} stored program(s){which} from {_cache.cache_dir()}")
        return 0
    entries = _cache.cache_entries()
    state = (
        "on"
        if _cache.cache_enabled()
        else "off (JAXWALK_CACHE=0, EQX_ON_ERROR, or JAX's compilation cache is on)"
    )
    print(f"program cache: {_cache.cache_dir()} ({state})")
    total = sum(size for _, size in entries)
    print(f"{len(entries)} program(s), {total / 2**20:.1f} MiB")
    for path, size in entries:
        print(f"  {path.name}  {size / 2**20:.1f} MiB")
    stale = _cache.stale_entries()
    if stale:
        days = _cache.STALE_AGE / 86400
        print(
            f"{len(stale)} of them ({sum(s for _, s in stale) / 2**20:.1f} MiB) from "
            "other builds (another jaxwalk, jax or jaxlib, or edited source), never "
            f"loaded by this one: deleted once unused for {days:.0f} days, or now "
            "by `jaxwalk cache clear --stale`"
        )
    return 0
