"""Where a stride's time goes, and what the speed levers change (GB/T walker).

Run: `python benchmarks/levers.py [--quick]`. Prints, for the GB/T period-1 gait:

1. the cost of one right-hand-side evaluation (the 3-dof equations of motion, derived
   by autodiff): XLA's flop count, and its time inside a compiled loop;
2. per solver (Dopri8, Tsit5): accepted steps per phase, RHS evaluations per stride
   and the time of one stride, unbatched and `vmap`-batched (16 / 64 / 256 walkers);
3. the floor: RHS evaluations × flops at a nominal 1 GFlop/s (scalar float64 code on
   one core) against the measured stride, i.e. how far the time is from arithmetic.
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import jax.tree_util as jtu  # noqa: E402
import numpy as np  # noqa: E402
import run  # noqa: E402  (benchmarks/run.py, next to this file)

import jaxwalk as jw  # noqa: E402
from jaxwalk._hybrid import section_to_state, step  # noqa: E402
from jaxwalk._stride import stride_power  # noqa: E402

STAGES = {"dopri8": 12, "tsit5": 6}  # RHS evaluations per accepted step (FSAL)


def median_time(fn, repeats):
    """Median of `repeats` timed calls after one untimed (compiling) call, s."""
    fn()
    return run.median_time(fn, repeats)


def rhs_cost(model, x, repeats):
    q, qd = section_to_state(model, jnp.asarray(x))

    def rhs(q, qd):
        return jw.accelerations(model, 0, q, qd)

    flops = jax.jit(rhs).lower(q, qd).compile().cost_analysis()
    flops = flops[0] if isinstance(flops, list | tuple) else flops
    n = 10_000

    @jax.jit
    def loop(q, qd):
        def body(i, acc):
            return acc + rhs(q + 1e-9 * i, qd)

        return jax.lax.fori_loop(0, n, body, jnp.zeros(3))

    t = median_time(lambda: jax.block_until_ready(loop(q, qd)), repeats) / n
    return float(flops.get("flops", np.nan)), t


def phase_steps(model, x, integrator):
    """Accepted solver steps in each phase of one stride from `x`."""

    @eqx.filter_jit
    def run(model, x):
        _, sols = step(model, x, integrator, dense=True)  # dense: the solutions
        return [s.stats["num_steps"] for s in sols]

    return [int(n) for n in run(model, jnp.asarray(x))]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    repeats = 3 if args.quick else 10
    batches = (16,) if args.quick else (16, 64, 256)
    model = jw.presets.gb_female()
    gait = jw.find_gait(model)
    x = np.asarray(gait.state)
    flops, t_rhs = rhs_cost(model, x, repeats)
    print(f"RHS (knee free, 3 dof): {flops:.0f} flops (XLA cost analysis), ")
    print(f"  {t_rhs * 1e9:.0f} ns per evaluation inside a compiled loop")
    print(
        f"{'solver':<8}{'steps':>10}{'RHS/stride':>12}{'1 stride':>11}"
        + "".join(f"{f'vmap {b}':>13}" for b in batches)
        + f"{'floor':>10}"
    )
    for solver in ("dopri8", "tsit5"):
        integ = jw.Integrator(solver=solver)
        steps = phase_steps(model, x, integ)
        xj = jnp.asarray(x)
        one = median_time(
            lambda integ=integ, xj=xj: jax.block_until_ready(
                stride_power(model, xj, 1, integ)[0]
            ),
            repeats * 5,
        )
        nfev = sum(steps) * STAGES[solver]
        row = f"{solver:<8}{'+'.join(map(str, steps)):>10}{nfev:>12.0f}{one * 1e3:>9.2f}ms"
        for b in batches:
            rng = np.random.default_rng(0)
            scale = 1 + 1e-3 * rng.standard_normal(b)
            models = jtu.tree_map(lambda a, s=scale: np.asarray(a) * s, model)
            models = eqx.tree_at(lambda m: m.slope, models, np.full(b, 0.2))
            xs = jnp.asarray(np.repeat(x[None], b, 0))
            fn = eqx.filter_jit(
                jax.vmap(lambda m, x0, integ=integ: stride_power(m, x0, 1, integ)[0])
            )
            t = median_time(
                lambda fn=fn, models=models, xs=xs: jax.block_until_ready(
                    fn(models, xs)
                ),
                repeats,
            )
            row += f"{t / b * 1e3:>11.3f}ms"
        floor = nfev * flops / 1e9
        row += f"{floor * 1e3:>8.3f}ms"
        print(row)
    print(
        "floor: RHS evaluations per stride × flops per RHS at 1 GFlop/s (the impacts, "
        "event root finds and step control add little arithmetic)."
    )


if __name__ == "__main__":
    main()
