"""The `Sweep` result: gaits and gradients on a grid, as arrays and tables."""

import itertools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._arguments import canonical_model
from .._axes import Axis
from .._config import entry_point
from .._gait import Gait
from .._outputs import FIRST_ORDER, STATE, column, finite_or_none
from .._results import RESULTS, code, from_code, is_successful

__all__ = ["Sweep"]

#: The table's contact columns (names and units from `_outputs`).
_CONTACT = ("foot_arc", "swing_clearance", "swing_clearance_time")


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
      none), a NumPy string array flattened in C order.
    - `base`: the walker the sweep was built from (the axes apply to it).

    Like every host-side result of jaxwalk (`Branch`, `Bifurcation`, `Walk`), a
    `Sweep` is an `eqx.Module` whose data are NumPy arrays and whose names and
    options are static fields.
    """

    axes: tuple[Axis, ...]
    shape: tuple[int, ...] = eqx.field(static=True)
    models: eqx.Module
    gait: Gait
    gradients: dict | None
    errors: np.ndarray
    outputs: tuple[str, ...] = eqx.field(static=True, default=())
    base: eqx.Module | None = None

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

    @entry_point
    def derivative(self, output: str, axis: str, *, base=None) -> np.ndarray:
        """Exact `d output / d axis` on the grid (NaN where no gait), output units
        per axis unit.

        The chain rule through the axes: `Σ_field (∂ output/∂ field) · d field/d axis`,
        with `d field / d axis` from `jax.jvp` of the axis maps (so a derived axis
        such as `leg_length`, or a foot radius given as a fraction of the leg length,
        carries every field it moves). Needs `gradients` containing `output`;
        `base` defaults to the walker the sweep was built from.
        """
        if self.gradients is None or output not in self.gradients:
            raise ValueError(
                f"no gradients of {output!r} in this sweep; run sweep(..., "
                f"gradients=({output!r},))"
            )
        base = self.base if base is None else base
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
            cols[column(a.name, a.unit)] = self.grid(a.name).ravel()
        n, nd = math.prod(self.shape), len(self.shape)

        def flat(x):
            return np.asarray(x).reshape(n, *np.shape(x)[nd:])

        state = flat(g.state)
        for name in FIRST_ORDER:
            cols[column(name)] = flat(getattr(g, name))
        for i, q in enumerate(STATE):
            cols[column(q.name, q.unit)] = state[:, i]
        cols[column("spectral_radius")] = flat(g.spectral_radius)
        cols["stable"] = flat(g.stable)
        for name in _CONTACT:
            cols[column(name)] = flat(getattr(g, name))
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

    def to_dict(self) -> dict:
        """`{"axes", "points", "walk", "rows"}`: each axis's name, unit and values,
        the number of grid points and of those that walk (verified gaits), and the
        table of `columns` as one dict a grid point (a value that is not finite is
        `None`: JSON has no NaN)."""
        cols = self.columns()

        def cell(v):
            if isinstance(v, bool | np.bool_):
                return bool(v)
            return v if isinstance(v, str) else finite_or_none(v)

        n = math.prod(self.shape)
        rows = [{k: cell(v[i]) for k, v in cols.items()} for i in range(n)]
        axes = [
            {"name": a.name, "unit": a.unit, "values": [float(v) for v in a.values]}
            for a in self.axes
        ]
        return {"axes": axes, "points": n, "walk": int(self.ok.sum()), "rows": rows}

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
        from .._misc import write_text

        write_text(path, self.to_dataframe().to_csv(index=False), force=force)

    def __str__(self):
        n, ok = math.prod(self.shape), int(self.ok.sum())
        axes = ", ".join(f"{a.name} ({len(a.values)})" for a in self.axes)
        return f"Sweep over {axes}: {ok} of {n} points walk (verified gaits)"
