"""Grids of gaits: warm-started, batched with `vmap`, one result code per point."""

import itertools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np

from ._axes import Axis, as_axis
from ._batch import progress_bar, run_chunked, stack_models, take
from ._config import entry_point
from ._gait import FIRST_ORDER, Gait, as_guess, canonical_model, solve_gait
from ._hybrid import Integrator
from ._results import RESULTS, code, from_code, is_successful
from ._sensitivity import OUTPUTS, gait_derivatives

__all__ = ["Sweep", "sweep", "solve_many", "gradients_many"]


class Sweep(eqx.Module):
    """Gaits on a grid of parameter values.

    - `axes`: the `Axis` of each grid dimension; `shape`: the grid shape.
    - `models`: the walker at every point (leaves of shape `shape`).
    - `gait`: a `Gait` with leading dimensions `shape` (NaN where no verified gait;
      `gait.result` says why).
    - `gradients`: `{output: model-shaped pytree of d output / d field}` at every point
      (leaves `shape`), or `None` when not requested.
    - `outputs`: the names in `gradients`, in the order asked for.
    - `errors`: per-point message of a parameter value the model rejected (`""` if
      none), flattened in C order.
    """

    axes: tuple[Axis, ...]
    shape: tuple[int, ...] = eqx.field(static=True)
    models: eqx.Module
    gait: Gait
    gradients: dict | None
    errors: tuple[str, ...] = eqx.field(static=True)
    outputs: tuple[str, ...] = eqx.field(static=True, default=())

    @property
    def ok(self) -> np.ndarray:
        """Boolean grid: a verified gait was found."""
        return np.asarray(is_successful(self.gait.result))

    def grid(self, name: str) -> np.ndarray:
        """The values of axis `name` at every grid point, shape `shape`."""
        names = [a.name for a in self.axes]
        if name not in names:
            raise KeyError(f"no axis {name!r}; axes are {', '.join(names)}")
        mesh = np.meshgrid(*[a.values for a in self.axes], indexing="ij")
        return mesh[names.index(name)]

    def derivative(self, output: str, axis: str, *, base=None) -> np.ndarray:
        """Exact `d output / d axis` on the grid (NaN where no gait), output units
        per axis unit.

        The chain rule through the axes: `Σ_field (∂ output/∂ field) · d field/d axis`,
        with `d field / d axis` from `jax.jvp` of the axis maps (so a derived axis
        such as `leg_length`, or a foot radius given as a fraction of the leg length,
        carries every field it moves). Needs `gradients` containing `output` and the
        `base` walker the sweep was built from.
        """
        if self.gradients is None or output not in self.gradients:
            raise ValueError(
                f"no gradients of {output!r} in this sweep; run sweep(..., "
                f"gradients=({output!r},))"
            )
        if base is None:
            raise ValueError("derivative needs base=, the walker passed to sweep")
        names = [a.name for a in self.axes]
        if axis not in names:
            raise KeyError(f"no axis {axis!r}; axes are {', '.join(names)}")
        k = names.index(axis)
        base = canonical_model(base)
        grad = self.gradients[output]
        out = np.full(self.shape, np.nan)
        ordered = sorted(range(len(self.axes)), key=lambda i: self.axes[i].order)
        for index in itertools.product(*[range(n) for n in self.shape]):
            if not self.ok[index]:
                continue
            values = [float(a.values[i]) for a, i in zip(self.axes, index, strict=True)]

            def compose(p, values=values):
                m = base
                for i in ordered:
                    m = self.axes[i].apply(m, p if i == k else values[i])
                return m

            with jax.enable_x64(True):
                _, tangent = jax.jvp(
                    compose, (jnp.asarray(values[k]),), (jnp.asarray(1.0),)
                )
            total = 0.0
            for name in grad.__dataclass_fields__:
                t = float(getattr(tangent, name))
                if t != 0.0:
                    total += float(np.asarray(getattr(grad, name))[index]) * t
            out[index] = total
        return out

    def messages(self) -> list[str]:
        """Per-point outcome in words (`"ok"` for a verified gait), C order."""
        codes = code(self.gait.result).ravel()
        out = []
        for c, err in zip(codes, self.errors, strict=True):
            out.append(err or RESULTS[from_code(c)] or "ok")
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """Flat table (C order) as a dict of columns, units in the names."""
        g = self.gait
        cols = {}
        for a in self.axes:
            unit = f" [{a.unit}]" if a.unit else ""
            cols[a.name + unit] = self.grid(a.name).ravel()
        n, nd = math.prod(self.shape), len(self.shape)

        def flat(x):
            return np.asarray(x).reshape(n, *np.shape(x)[nd:])

        cols.update(
            {
                "speed [m/s]": flat(g.speed),
                "slope_speed [m/s]": flat(g.slope_speed),
                "step_time [s]": flat(g.step_time),
                "step_length [m]": flat(g.step_length),
                "froude [1]": flat(g.froude),
                "q1 [rad]": flat(g.state)[:, 0],
                "q1dot [rad/s]": flat(g.state)[:, 1],
                "q2dot [rad/s]": flat(g.state)[:, 2],
                "spectral_radius [1]": flat(g.spectral_radius),
                "stable": flat(g.stable),
            }
        )
        mult = flat(g.multipliers)
        for i in range(mult.shape[-1]):
            cols[f"multiplier_{i + 1}_real"] = mult[:, i].real
            cols[f"multiplier_{i + 1}_imag"] = mult[:, i].imag
        if self.gradients is not None:
            for output in self.outputs:
                grad = self.gradients[output]
                value = flat(getattr(g, output))
                for name in grad.__dataclass_fields__:
                    d = flat(getattr(grad, name))
                    p = flat(getattr(self.models, name))
                    cols[f"d_{output}/d_{name}"] = d
                    with np.errstate(divide="ignore", invalid="ignore"):
                        cols[f"elasticity_{output}_{name}"] = d * p / value
        cols["result"] = np.asarray(self.messages(), dtype=object)
        return cols

    def to_dataframe(self):
        """A pandas `DataFrame`, one row per grid point (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - pandas is a dependency
            raise ImportError(
                "Sweep.to_dataframe needs pandas: pip install pandas"
            ) from e
        return pd.DataFrame(self.columns())

    def to_csv(self, path, *, force: bool = False):
        """Write the table as CSV (atomically; an existing file needs `force=True`)."""
        from ._io import write_text

        write_text(path, self.to_dataframe().to_csv(index=False), force=force)

    def __str__(self):
        n, ok = math.prod(self.shape), int(self.ok.sum())
        axes = ", ".join(f"{a.name} ({len(a.values)})" for a in self.axes)
        return f"Sweep over {axes}: {ok} of {n} points walk (verified gaits)"


# ------------------------------------------------------------------ batched kernels
# The batched kernels are not stored: jaxlib 0.10.2 crashed (segfault) serialising
# the batched spectral-radius gradient, and a sweep amortises its compile anyway.
@eqx.filter_jit
def _solve_batch(models, x0s, period, tol, max_steps, integrator):
    return jax.vmap(lambda m, x: solve_gait(m, x, period, tol, max_steps, integrator))(
        models, x0s
    )


@eqx.filter_jit
def _derivative_batch(models, x0s, outputs, period, tol, max_steps, integrator):
    # Gradients start from verified gait states: Newton alone, no fallback loop
    # in the program.
    return jax.vmap(
        lambda m, x: gait_derivatives(
            m, x, outputs, period, tol, max_steps, integrator, None, "newton"
        )
    )(models, x0s)


def _n_devices(devices):
    if devices is None:
        return len(jax.devices())
    if not isinstance(devices, int) or devices < 1:
        raise ValueError(f"devices must be a positive integer or None, got {devices!r}")
    if devices > len(jax.devices()):
        raise ValueError(
            f"devices={devices} but JAX sees {len(jax.devices())} device(s); on a CPU "
            "set XLA_FLAGS=--xla_force_host_platform_device_count=N before importing jax."
        )
    return devices


def _round_up(n, k):
    return ((n + k - 1) // k) * k


#: Up to this many points are solved one by one with the unbatched (shared) solver;
#: more go through the fixed-size batched one. Every batch has the same shape, so a
#: sweep compiles once whatever its front sizes.
_SERIAL_MAX = 2


def solve_many(models, x0s, args, *, batch_size, n_devices=1, progress=None):
    """Gaits for stacked `models` from guesses `x0s` `(n, 3)`: a NumPy `Gait` `(n, ...)`.

    One point runs the unbatched solver (shared with `find_gait`); more run in
    padded chunks of `batch_size` under one compiled `vmap`.
    """
    n = len(x0s)
    if n <= _SERIAL_MAX:
        outs = []
        for i in range(n):
            out = solve_gait(take(models, i), jnp.asarray(x0s[i]), *args)
            outs.append(jtu.tree_map(lambda a: np.asarray(a)[None], out))
            if progress is not None:
                progress.update(1)
        return jtu.tree_map(lambda *xs: np.concatenate(xs), *outs)
    return run_chunked(
        lambda m, x: _solve_batch(m, x, *args),
        (models, x0s),
        n,
        batch_size=_round_up(batch_size, n_devices),
        n_devices=n_devices,
        progress=progress,
    )


def gradients_many(models, x0s, outputs, args, *, batch_size, n_devices=1):
    """`(gradients, values, elasticities, gait)` of `gait_derivatives` at stacked models
    (first-order outputs), NumPy, in padded batches."""
    return run_chunked(
        lambda m, x: _derivative_batch(m, x, outputs, *args),
        (models, x0s),
        len(x0s),
        batch_size=_round_up(batch_size, n_devices),
        n_devices=n_devices,
    )


# ------------------------------------------------------------------ the grid
def _build(model, axes, shape):
    """Every grid point's walker (C order) and the message of any rejected one."""
    ordered = sorted(range(len(axes)), key=lambda i: axes[i].order)
    models, errors = [], []
    for index in itertools.product(*[range(s) for s in shape]):
        m = model
        try:
            for i in ordered:
                m = axes[i].apply(m, float(axes[i].values[index[i]]))
            errors.append("")
        except ValueError as e:
            m = model
            errors.append(f"{RESULTS[RESULTS.invalid_parameters]} {e}")
        models.append(canonical_model(m))
    return models, errors


def _nearest(models_stacked, model, valid):
    """Index of the valid grid point closest to `model` (relative parameter distance)."""
    dist = np.zeros(len(valid))
    for name in model.__dataclass_fields__:
        p0 = float(getattr(model, name))
        p = np.asarray(getattr(models_stacked, name))
        dist += ((p - p0) / max(abs(p0), 1e-3)) ** 2
    dist[~valid] = np.inf
    return int(np.argmin(dist))


def _neighbours(flat, shape):
    idx = np.unravel_index(flat, shape)
    for k in range(len(shape)):
        for d in (-1, 1):
            j = list(idx)
            j[k] += d
            if 0 <= j[k] < shape[k]:
                yield int(np.ravel_multi_index(j, shape))


class _Store:
    """Host-side results of every point, filled front by front."""

    def __init__(self, n):
        self.n = n
        self.chunks = []
        self.where = np.full((n, 2), -1)
        self.state = np.full((n, 3), np.nan)
        self.ok = np.zeros(n, dtype=bool)

    def add(self, index, gait):
        c = len(self.chunks)
        self.chunks.append(gait)
        codes = code(gait.result)
        for row, i in enumerate(index):
            self.where[i] = (c, row)
            self.ok[i] = codes[row] == code(RESULTS.successful)
            self.state[i] = np.asarray(gait.state)[row]

    def gather(self):
        # Points never solved (rejected parameters) take an unsolved stand-in.
        all_rows = jtu.tree_map(lambda *xs: np.concatenate(xs), *self.chunks)
        offsets = np.cumsum([0] + [len(c.state) for c in self.chunks])
        rows = offsets[self.where[:, 0]] + self.where[:, 1]
        return take(all_rows, rows)


@entry_point
def sweep(
    model,
    *axes: Axis,
    guess=None,
    period: int = 1,
    gradients=False,
    tol: float = 1e-10,
    max_steps: int = 40,
    batch_size: int = 16,
    integrator: Integrator = Integrator(),
    devices: int | None = None,
    progress: bool | None = False,
    **fields,
) -> Sweep:
    """Gaits (and optionally exact gradients) on a grid of parameter values.

    `sweep(model, foot_radius=np.linspace(0.3, 0.34, 5), slope=[0.2, 0.21])` solves
    the 5 × 2 grid. Positional arguments are derived axes from `jaxwalk.axes`
    (`shank_length`, `shank_ratio`, `leg_length`, `foot_radius_fraction`); keywords
    are model fields or derived-axis names. Grid dimensions follow the order given.

    Each point is warm-started from a solved neighbour's gait: the grid is solved
    in fronts of increasing distance from the point nearest `model` (which starts
    from `guess`), each front as one `vmap`-batched Newton solve; failed points are
    retried from any neighbour that walks. A point never raises: its `gait.result`
    says what happened.

    **Arguments:** `period`, `tol`, `max_steps`, `integrator` as in `find_gait`
    (the same defaults, so the sweep and `find_gait` share compiled programs;
    warm starts converge in 3-6 Newton steps);
    `gradients`: `True` for d/d(field) of every first-order output (`speed`,
    `slope_speed`, `step_time`, `step_length`, `froude`), or a tuple of names from
    `jaxwalk.OUTPUTS` (add `"spectral_radius"` for the stability gradient, computed
    point by point with `sensitivity`'s program);
    `batch_size`: points per compiled batch (a multiple of the device count);
    `devices`: shard each batch across this many devices (default all);
    `progress`: show a progress bar (`None`: only on a terminal).

    **Returns:** a `Sweep` (`.to_dataframe()`, `.to_csv(path)`).
    """
    if not isinstance(period, int | np.integer) or period < 1:
        raise ValueError(f"period must be a positive integer, got {period!r}")
    if not isinstance(batch_size, int | np.integer) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    model = canonical_model(model)
    all_axes = [
        as_axis(model, None, a) if isinstance(a, Axis) else _bad_axis(a) for a in axes
    ]
    all_axes += [as_axis(model, k, v) for k, v in fields.items()]
    if not all_axes:
        raise ValueError(
            "sweep needs at least one axis, e.g. sweep(model, slope=[0.2, 0.21])"
        )
    names = [a.name for a in all_axes]
    if len(set(names)) != len(names):
        raise ValueError(f"each axis may appear once; got {names}")
    outputs = _outputs(gradients)
    n_dev = _n_devices(devices)
    args = (int(period), float(tol), int(max_steps), integrator)
    shape = tuple(len(a.values) for a in all_axes)
    values = [a.values for a in all_axes]
    n = math.prod(shape)
    models, errors = _build(model, all_axes, shape)
    stacked = stack_models(models)
    valid = np.array([e == "" for e in errors])
    bar = progress_bar(progress, n, desc="sweep", unit="gait")

    store = _Store(n)
    # The base walker's own gait seeds the grid point nearest to it.
    x_guess = np.asarray(as_guess(model, guess))
    if valid.any():
        anchor = _nearest(stacked, model, valid)
        base = solve_gait(model, jnp.asarray(x_guess), *args)
        if bool(is_successful(base.result)):
            x_guess = np.asarray(base.state)
        first = solve_many(
            take(stacked, [anchor]),
            x_guess[None],
            args,
            batch_size=batch_size,
            n_devices=n_dev,
            progress=bar,
        )
        store.add([anchor], first)
        if not store.ok[anchor]:
            retry = np.asarray(models[anchor].default_guess())[None]
            store.add(
                [anchor],
                solve_many(
                    take(stacked, [anchor]),
                    retry,
                    args,
                    batch_size=batch_size,
                    n_devices=n_dev,
                ),
            )
        # Fronts of growing Manhattan distance from the anchor.
        grid_idx = np.stack(np.unravel_index(np.arange(n), shape), axis=-1)
        dist = np.abs(grid_idx - grid_idx[anchor]).sum(axis=-1)
        for d in range(1, int(dist.max()) + 1):
            front = [i for i in np.flatnonzero(dist == d) if valid[i]]
            if not front:
                continue
            x0 = np.stack(
                [_start(i, store, shape, dist, models, values) for i in front]
            )
            store.add(
                front,
                solve_many(
                    take(stacked, front),
                    x0,
                    args,
                    batch_size=batch_size,
                    n_devices=n_dev,
                    progress=bar,
                ),
            )
        _retry(store, stacked, valid, shape, args, batch_size, n_dev)
    # Rejected parameter values: a NaN gait with invalid_parameters, never solved.
    bad = np.flatnonzero(~valid)
    if len(bad):
        # Any solved row gives the shapes; it is blanked to NaN by `_as_invalid`.
        if store.chunks:
            template = take(store.chunks[0], [0])
        else:
            template = jtu.tree_map(
                lambda a: np.asarray(a)[None],
                solve_gait(model, jnp.asarray(as_guess(model, guess)), *args),
            )
        stand_in = jtu.tree_map(lambda a: np.repeat(a, len(bad), 0), template)
        stand_in = _as_invalid(stand_in)
        store.add(list(bad), stand_in)
    if bar is not None:
        bar.close()
    gait = store.gather()
    grads = None
    if outputs:
        grads = _grid_gradients(
            stacked, gait, store.ok, outputs, args, batch_size, n_dev
        )
    reshape = lambda a: np.reshape(a, shape + np.shape(a)[1:])  # noqa: E731
    return Sweep(
        axes=tuple(all_axes),
        shape=shape,
        models=jtu.tree_map(reshape, stacked),
        gait=jtu.tree_map(reshape, gait),
        gradients=None if grads is None else jtu.tree_map(reshape, grads),
        errors=tuple(errors),
        outputs=outputs,
    )


def _bad_axis(a):
    raise TypeError(
        f"positional sweep arguments must be jaxwalk.axes objects, got {type(a).__name__}; "
        "pass model fields as keywords, e.g. sweep(model, slope=[0.2, 0.21])."
    )


def _outputs(gradients):
    if gradients is False or gradients is None:
        return ()
    if gradients is True:
        return FIRST_ORDER
    outs = (gradients,) if isinstance(gradients, str) else tuple(gradients)
    for o in outs:
        if o not in OUTPUTS:
            raise ValueError(
                f"unknown gradient output {o!r}; choose from {', '.join(OUTPUTS)}"
            )
    return outs


def _start(i, store, shape, dist, models, values):
    """Warm start of point `i`: a secant extrapolation from two verified points in
    line behind it, else a verified neighbour closer to the anchor, else any verified
    neighbour, else the model's default guess."""
    idx = np.unravel_index(i, shape)
    nbrs = sorted(_neighbours(i, shape), key=lambda j: dist[j])
    for j in nbrs:
        if not store.ok[j]:
            continue
        jdx = np.unravel_index(j, shape)
        k = int(np.flatnonzero(np.subtract(idx, jdx))[0])
        back = list(jdx)
        back[k] += jdx[k] - idx[k]
        if 0 <= back[k] < shape[k]:
            b = int(np.ravel_multi_index(back, shape))
            if store.ok[b]:
                v = values[k]
                w = (v[idx[k]] - v[jdx[k]]) / (v[jdx[k]] - v[back[k]])
                return store.state[j] + w * (store.state[j] - store.state[b])
        return store.state[j]
    return np.asarray(models[i].default_guess())


def _retry(store, stacked, valid, shape, args, batch_size, n_dev):
    """Re-solve failed points from newly verified neighbours until nothing changes."""
    tried = set()
    while True:
        todo, x0 = [], []
        for i in np.flatnonzero(valid & ~store.ok):
            for j in _neighbours(i, shape):
                if store.ok[j] and (i, j) not in tried:
                    tried.add((i, j))
                    todo.append(int(i))
                    x0.append(store.state[j])
                    break
        if not todo:
            return
        out = solve_many(
            take(stacked, todo),
            np.stack(x0),
            args,
            batch_size=batch_size,
            n_devices=n_dev,
        )
        good = np.flatnonzero(np.asarray(is_successful(out.result)))
        if len(good) == 0:
            return
        store.add([todo[k] for k in good], take(out, good))


def _as_invalid(gait):
    invalid = from_code(
        np.full(code(gait.result).shape, code(RESULTS.invalid_parameters))
    )

    def nanify(a):
        inexact = np.issubdtype(np.asarray(a).dtype, np.inexact)
        return np.full_like(a, np.nan) if inexact else a

    gait = jtu.tree_map(nanify, gait)
    gait = eqx.tree_at(lambda g: g.stable, gait, np.zeros_like(gait.stable))
    return eqx.tree_at(lambda g: g.result, gait, invalid)


def _grid_gradients(stacked, gait, ok, outputs, args, batch_size, n_dev):
    """d output / d field at every verified point (NaN elsewhere).

    First-order outputs: one batched (`vmap`) program over the verified points.
    The spectral radius (a second derivative of the stride map): point by point,
    with the program `sensitivity(model, "spectral_radius", guess=gait)` uses;
    XLA 0.10.2 crashed (SIGSEGV/SIGABRT) compiling its batched version.
    """
    template = jtu.tree_map(lambda a: np.full(np.shape(a), np.nan), stacked)
    grads = dict.fromkeys(outputs, template)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return grads
    states = np.asarray(gait.state)[idx]
    first = [o for o in outputs if o in FIRST_ORDER]
    if first:
        g, *_ = gradients_many(
            take(stacked, idx),
            states,
            FIRST_ORDER,
            args,
            batch_size=batch_size,
            n_devices=n_dev,
        )
        for o in first:
            grads[o] = _scatter(template, idx, g[o])
    if "spectral_radius" in outputs:
        key = ("spectral_radius",)
        parts = [
            gait_derivatives(
                take(stacked, int(i)), jnp.asarray(x), key, *args, None, "auto"
            )[0]["spectral_radius"]
            for i, x in zip(idx, states, strict=True)
        ]
        part = jtu.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *parts)
        grads["spectral_radius"] = _scatter(template, idx, part)
    return grads


def _scatter(template, idx, part):
    """`template` (NaN, `(n, ...)` leaves) with rows `idx` set from `part`."""

    def put(full, rows):
        full = np.array(full, copy=True)
        full[idx] = rows
        return full

    return jtu.tree_map(put, template, part)
