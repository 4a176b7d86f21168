"""jaxwalk against the SciPy way, side by side, on the GB/T kneed walker.

Run: `python benchmarks/run.py [--quick] [--repeats N] [--json FILE]`.

Every row times the same task both ways in this one process: jaxwalk's first call
(trace + compile + run) and its warm median, and the SciPy baseline
(`benchmarks/scipy_baseline.py`: hand-written right-hand side, `solve_ivp` with
events at rtol = atol = 1e-10, `scipy.optimize.root`, finite differences). Rows
whose SciPy side would take minutes (long walks, big sweeps) time a sample and
extrapolate linearly (marked "×"). Before timing, the two gaits are checked to agree
to 1e-8. `--quick` shrinks every size (a smoke test of the harness: 40-step walk,
16-point sweeps, one repeat). Compare numbers only within one run.
"""

import argparse
import functools
import importlib.util
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxwalk as jw  # noqa: E402
from jaxwalk._stride import stride_power  # noqa: E402

HERE = Path(__file__).resolve().parent


def load_baseline():
    """The SciPy baseline module (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(
        "scipy_baseline", HERE / "scipy_baseline.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("scipy_baseline", module)
    spec.loader.exec_module(module)
    return module


def machine():
    """One line: CPU model, cores, jax version and device."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"jax {jax.__version__} on {jax.devices()[0].platform}"
    )


def peak_rss_mb():
    """Peak resident memory of this process so far, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def timed(fn, repeats):
    """`(first call s, median warm s)`; `fn` must block until its result is ready."""
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        warm.append(time.perf_counter() - t0)
    return first, statistics.median(warm)


def median_time(fn, repeats):
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def block(tree):
    return jax.block_until_ready(tree)


def run(quick=False, repeats=None, out=print):
    """Run every row; return the list of row dicts (times in seconds)."""
    sb = load_baseline()
    repeats = repeats or (1 if quick else 5)
    walk_steps = 40 if quick else 500
    grid = (4, 4) if quick else (16, 16)
    sample = 2 if quick else 8
    model = jw.presets.gb_female()
    params = sb.params_from_model(model)
    rows = []

    def row(task, jw_first, jw_warm, sp, sp_what, extrapolated=False, note=""):
        r = dict(
            task=task,
            jaxwalk_first_s=jw_first,
            jaxwalk_warm_s=jw_warm,
            scipy_s=sp,
            scipy=sp_what,
            extrapolated=extrapolated,
            ratio=sp / jw_warm,
            peak_rss_mb=peak_rss_mb(),
            note=note,
        )
        rows.append(r)
        out(
            f"  {task}: jaxwalk {jw_warm * 1e3:.1f} ms warm ({jw_first:.1f} s first), "
            f"SciPy {sp * 1e3:.1f} ms{' (extrapolated)' if extrapolated else ''}: "
            f"{r['ratio']:.1f}x"
        )

    out(f"machine: {machine()}")
    out(f"mode: {'quick' if quick else 'full'}, {repeats} warm repeats")

    # The same gait both ways, first: every timing below is of a correct answer.
    t0 = time.perf_counter()
    gait = block(jw.find_gait(model))
    first_gait = time.perf_counter() - t0
    ref = sb.find_gait(params, method="DOP853")
    diff = float(np.max(np.abs(np.asarray(gait.state) - ref.state)))
    dv = abs(float(gait.speed) - ref.speed)
    out(f"gait agreement: |state| {diff:.1e}, |speed| {dv:.1e} m/s (need < 1e-8)")
    if not (diff < 1e-8 and dv < 1e-8):
        raise SystemExit("jaxwalk and the SciPy baseline disagree; not timing")
    x = np.asarray(gait.state)

    # 1. One stride map.
    integ = jw.Integrator()
    xj = jax.numpy.asarray(x)
    first, warm = timed(lambda: block(stride_power(model, xj, 1, integ)), repeats * 20)
    for method in ("DOP853", "RK45"):
        sp = median_time(lambda m=method: sb.stride(params, x, m), repeats * 5)
        nfev = sb.stride(params, x, method).nfev
        row(
            "stride map",
            first,
            warm,
            sp,
            f"solve_ivp {method} ({nfev} RHS calls)",
        )

    # 2. find_gait from the default guess (Newton, multipliers, physical checks).
    _, warm = timed(lambda: block(jw.find_gait(model).speed), repeats)
    for method in ("DOP853", "RK45"):
        sp = median_time(lambda m=method: sb.find_gait(params, method=m), repeats)
        row("find_gait", first_gait, warm, sp, f"root(hybr), {method}")

    # 3. find_gait + the speed gradient over all 12 fields.
    t0 = time.perf_counter()
    block(jw.sensitivity(model, guess=jw.find_gait(model)).value)
    first = first_gait + time.perf_counter() - t0

    def jw_both():
        g = jw.find_gait(model)
        return block(jw.sensitivity(model, guess=g).value)

    _, warm = timed(jw_both, repeats)
    sp = median_time(
        lambda: sb.speed_gradient_resolve(params, guess=sb.find_gait(params).state),
        max(1, repeats // 2),
    )
    row("find_gait + gradient (12 fields)", first, warm, sp, "FD of re-solved gaits")
    sp = median_time(
        lambda: sb.speed_gradient_implicit(params, sb.find_gait(params).state),
        repeats,
    )
    row(
        "find_gait + gradient (12 fields)",
        first,
        warm,
        sp,
        "implicit formula, FD partials",
    )

    # 4. A long walk released next to the gait.
    start = x * (1 + 1e-4)
    first, warm = timed(
        lambda: block(jw.walk(model, start, steps=walk_steps).sections), repeats
    )
    n = min(walk_steps, 20)

    def scipy_walk():
        s = start
        for _ in range(n):
            s = sb.stride(params, s).x

    sp = median_time(scipy_walk, max(1, repeats // 2)) * walk_steps / n
    row(f"walk, {walk_steps} steps", first, warm, sp, "stride loop", n < walk_steps)

    # 5. Sweeps over foot radius × slope, with and without speed gradients.
    radii = np.linspace(0.30, 0.33, grid[0])
    slopes = np.linspace(0.17, 0.21, grid[1])
    points = grid[0] * grid[1]
    for gradients in (False, True):
        kw = dict(foot_radius=radii, slope=slopes)
        if gradients:
            kw["gradients"] = ("speed",)
        first, warm = timed(lambda kw=kw: block(jw.sweep(model, **kw).gait.speed), 1)
        rng = np.random.default_rng(0)
        picks = [
            (radii[rng.integers(grid[0])], slopes[rng.integers(grid[1])])
            for _ in range(sample)
        ]

        def scipy_point(r, g, gradients=gradients):
            p = dict(params, foot_radius=float(r), slope=float(g))
            gt = sb.find_gait(p, guess=x)
            sb.multipliers(p, gt.state)
            if gradients:
                sb.speed_gradient_resolve(p, guess=gt.state)

        t0 = time.perf_counter()
        for r, g in picks:
            scipy_point(r, g)
        sp = (time.perf_counter() - t0) / sample * points
        row(
            f"sweep {points} points{' + gradients' if gradients else ''}",
            first,
            warm,
            sp,
            "per point: root + FD multipliers"
            + (" + FD re-solve gradient" if gradients else ""),
            True,
            note=f"{points / warm:.0f} points/s",
        )

    # 6. Population studies (issue 34): six independent factors of adult women
    # (presets.population with slope as a sixth factor).
    pop = jw.presets.population(
        height_mass_correlation=0.0, slope=jw.Uniform(0.18, 0.22)
    )
    base = np.asarray(jw.find_gait(pop.model).state)
    for method, n in (
        ("sobol", 4 if quick else 1024),
        ("dgsm", 8 if quick else 1024),
    ):

        def study(method=method, n=n):
            return jw.global_sensitivity(pop, method=method, n=n, seed=1)

        t0 = time.perf_counter()
        r = study()
        first = time.perf_counter() - t0
        warm = median_time(study, 1)
        walkers = len(r.values)
        picks = np.random.default_rng(0).choice(
            walkers, 1 if quick else sample, replace=False
        )
        t0 = time.perf_counter()
        for i in picks:
            scipy_sample(sb, pop, r.samples[i], base, gradients=method == "dgsm")
        sp = (time.perf_counter() - t0) / sample * walkers
        what = f"per walker: root + FD multipliers{' + FD re-solve gradient' if method == 'dgsm' else ''}"
        row(
            f"population {'Sobol' if method == 'sobol' else 'DGSM'}, 6 factors, "
            f"{walkers:,} walkers",
            first,
            warm,
            sp,
            what,
            True,
            note=f"{walkers / warm:.0f} walkers/s",
        )
        rows[-1]["target"] = "gsa_" + method
    return rows


def scipy_sample(sb, pop, x, guess, *, gradients):
    """One sample of a population study the SciPy way: its walker (the same axes),
    the gait by `root` from the population's base gait, its multipliers by finite
    differences and, for DGSM, d speed / d factor by central differences of
    re-solved gaits (relative step 1e-5)."""

    def walker(values):
        m = pop.model
        order = sorted(range(len(values)), key=lambda i: pop.factors[i][0].order)
        for i in order:
            m = pop.factors[i][0].apply(m, float(values[i]))
        return sb.params_from_model(m)

    p = walker(x)
    g = sb.find_gait(p, guess=guess)
    sb.multipliers(p, g.state)
    if gradients:
        for k in range(len(x)):
            h = 1e-5 * abs(x[k])
            e = np.zeros(len(x))
            e[k] = h
            sb.find_gait(walker(x + e), guess=g.state)
            sb.find_gait(walker(x - e), guess=g.state)


#: The targets: (key, what, target, unit, "max" or "min"). First contact (empty
#: program store, whole process) and the warm rows are issue 33's, the population
#: studies issue 34's (measured by `run`'s rows); the rest are issue 11's.
TARGETS = [
    ("cli_gait_cold", "`jaxwalk gait`, whole process, empty store", 10.0, "s", "max"),
    (
        "cli_sens_cold",
        "`jaxwalk sensitivity`, whole process, empty store",
        14.0,
        "s",
        "max",
    ),
    (
        "cli_sens_more",
        "`jaxwalk sensitivity` after `jaxwalk gait`, beyond a warm run",
        6.0,
        "s",
        "max",
    ),
    ("rss_gait_cold", "peak RSS, first `jaxwalk gait`", 600.0, "MiB", "max"),
    ("rss_sens_cold", "peak RSS, first `jaxwalk sensitivity`", 600.0, "MiB", "max"),
    ("cli_gait_warm", "`jaxwalk gait`, whole process, store warm", 3.0, "s", "max"),
    (
        "cli_sens_warm",
        "`jaxwalk sensitivity`, whole process, store warm",
        1.6,
        "s",
        "max",
    ),
    (
        "fresh_find_gait",
        "first `find_gait` in a fresh process after import, store warm",
        1.5,
        "s",
        "max",
    ),
    (
        "sens_warm",
        "warm `sensitivity(guess=gait)` (gait, multipliers, 12 derivatives)",
        0.005,
        "s",
        "max",
    ),
    (
        "gait_sens_warm",
        "warm `find_gait` + `sensitivity` from the default guess",
        0.035,
        "s",
        "max",
    ),
    (
        "sweep_grad",
        "16 x 16 sweep with speed gradients, warm",
        600.0,
        "points/s",
        "min",
    ),
    ("sweep", "16 x 16 sweep without gradients, warm", 1200.0, "points/s", "min"),
    ("walk", "500-step walk, warm", 0.300, "s", "max"),
    (
        "gsa_sobol",
        "6-factor Sobol' study, n = 1024 (8,192 gaits), warm",
        60.0,
        "s",
        "max",
    ),
    (
        "gsa_dgsm",
        "6-factor DGSM study, 1,024 samples with exact gradients, warm",
        15.0,
        "s",
        "max",
    ),
]

_FRESH = """
import time, sys
t0 = time.perf_counter()
import jax
jax.config.update("jax_enable_x64", True)
import jaxwalk as jw
t1 = time.perf_counter()
g = jw.find_gait(jw.presets.gb_female())
g.speed.block_until_ready()
print(time.perf_counter() - t1, t1 - t0)
"""

#: The SciPy way as a user writes it: one script, gait + multipliers + the 12
#: gradients by the implicit formula (benchmarks/scipy_baseline.py's functions).
_SCIPY_SCRIPT = """
import sys
sys.path.insert(0, {here!r})
import scipy_baseline as sb
p = sb.GB_FEMALE
g = sb.find_gait(p)
sb.multipliers(p, g.state)
print(sb.speed_gradient_implicit(p, g.state)["foot_radius"])
"""


def _wall(argv, env, repeats=1):
    """Median wall time of `argv` (a whole process), s, and its output."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = subprocess.run(
            argv, env=env, capture_output=True, text=True, cwd=tempfile.gettempdir()
        )
        times.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise SystemExit(f"{argv} failed: {r.stderr[-2000:]}")
    return statistics.median(times), r.stdout


def _first_contact(argv, env):
    """`(wall s, peak RSS MiB)` of one whole process `argv`, its peak resident
    memory as `/usr/bin/time -v` reports it (the process alone, not this one)."""
    t0 = time.perf_counter()
    r = subprocess.run(
        ["/usr/bin/time", "-v", *argv],
        env=env,
        capture_output=True,
        text=True,
        cwd=tempfile.gettempdir(),
    )
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{argv} failed: {r.stderr[-2000:]}")
    for line in r.stderr.splitlines():
        if "Maximum resident set size" in line:
            return wall, int(line.split(":")[1]) / 1024
    raise SystemExit("/usr/bin/time -v printed no peak RSS")


def targets(quick=False, repeats=3, out=print):
    """Measure each of `TARGETS` (whole-process rows only in full mode): a dict."""
    got = {}
    env = dict(os.environ)
    env.pop("EQX_ON_ERROR", None)
    # The subprocesses import the jaxwalk this process runs (`python -m` would put
    # the working directory first on the path: a checkout's own copy).
    here = str(Path(jw.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [here, env.get("PYTHONPATH")]))
    if not quick:
        cli = [sys.executable, "-m", "jaxwalk"]
        with tempfile.TemporaryDirectory() as cache:
            env["JAXWALK_CACHE_DIR"] = cache
            got["cli_sens_cold"], got["rss_sens_cold"] = _first_contact(
                [*cli, "sensitivity"], env
            )
        with tempfile.TemporaryDirectory() as cache:
            env["JAXWALK_CACHE_DIR"] = cache
            got["cli_gait_cold"], got["rss_gait_cold"] = _first_contact(
                [*cli, "gait"], env
            )
            got["cli_gait_warm"], _ = _wall([*cli, "gait"], env, repeats)
            after_gait, _ = _wall([*cli, "sensitivity"], env)
            got["cli_sens_warm"], _ = _wall([*cli, "sensitivity"], env, repeats)
            got["cli_sens_more"] = after_gait - got["cli_sens_warm"]
            fresh = [sys.executable, "-c", _FRESH]
            runs = [float(_wall(fresh, env)[1].split()[0]) for _ in range(repeats)]
            got["fresh_find_gait"] = statistics.median(runs)
        scipy_cli, _ = _wall(
            [sys.executable, "-c", _SCIPY_SCRIPT.format(here=str(HERE))], env, repeats
        )
        out(
            f"SciPy script (gait, multipliers, 12 gradients), whole process: {scipy_cli:.2f} s"
        )
        got["scipy_cli"] = scipy_cli
    model = jw.presets.gb_female()
    gait = block(jw.find_gait(model))
    block(jw.sensitivity(model, guess=gait).value)
    n = 5 if quick else 20
    got["sens_warm"] = median_time(
        lambda: block(jw.sensitivity(model, guess=gait).value), n
    )

    def both():
        g = jw.find_gait(model)
        return block(jw.sensitivity(model, guess=g).value)

    both()
    got["gait_sens_warm"] = median_time(both, n)
    side = 4 if quick else 16
    radii = np.linspace(0.30, 0.33, side)
    slopes = np.linspace(0.17, 0.21, side)
    for key, kw in (("sweep", {}), ("sweep_grad", {"gradients": ("speed",)})):

        def go(kw=kw):
            return block(
                jw.sweep(model, foot_radius=radii, slope=slopes, **kw).gait.speed
            )

        go()
        got[key] = side * side / median_time(go, 1 if quick else 3)
    steps = 40 if quick else 500
    start = np.asarray(gait.state) * (1 + 1e-4)
    block(jw.walk(model, start, steps=steps).sections)
    got["walk"] = median_time(
        lambda: block(jw.walk(model, start, steps=steps).sections), 3 if quick else 5
    )
    return got


def _figure(x, *, unit, small):
    """`x` in `unit` as the targets table prints it (ms where `small`)."""
    if small:
        return f"{x * 1e3:.1f} ms"
    if unit == "s":
        return f"{x:.2f} s"
    return f"{x:,.0f} {unit}"


def targets_table(got):
    """Markdown: each target, the measured figure, met or not."""
    lines = ["| target | wanted | measured | met |", "|---|---|---|---|"]
    for key, what, want, unit, sense in TARGETS:
        if key not in got:
            continue
        v = got[key]
        ok = v <= want if sense == "max" else v >= want
        fmt = functools.partial(_figure, unit=unit, small=unit == "s" and want < 1)
        wanted = ("≤ " if sense == "max" else "≥ ") + fmt(want)
        lines.append(f"| {what} | {wanted} | {fmt(v)} | {'yes' if ok else 'no'} |")
    return "\n".join(lines)


def table(rows):
    """The rows as a markdown table."""
    lines = [
        "| task | jaxwalk first call | jaxwalk warm | SciPy | SciPy method | SciPy / jaxwalk | peak RSS |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sp = f"{r['scipy_s'] * 1e3:,.1f} ms" + (" ×" if r["extrapolated"] else "")
        warm = f"{r['jaxwalk_warm_s'] * 1e3:,.1f} ms"
        if r["note"]:
            warm += f" ({r['note']})"
        lines.append(
            f"| {r['task']} | {r['jaxwalk_first_s']:.1f} s | {warm} | {sp} | "
            f"{r['scipy']} | {r['ratio']:,.1f}× | {r['peak_rss_mb']:,.0f} MiB |"
        )
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes, one repeat")
    p.add_argument("--repeats", type=int, default=None, help="warm repeats per row")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.add_argument("--no-targets", action="store_true", help="skip the target rows")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(quick=args.quick, repeats=args.repeats)
    print()
    print(table(rows))
    got = {}
    if not args.no_targets:
        got = targets(quick=args.quick)
        got.update({r["target"]: r["jaxwalk_warm_s"] for r in rows if "target" in r})
        print()
        print(targets_table(got))
    print(f"\ntotal wall time {time.perf_counter() - t0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "targets": got}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
