"""Differentiable parameters of a run: the leaves jax.grad and optax see.

A fluid or coupled scene's parameters are one :class:`Params` (the coupled solid's
:class:`~jaxfsi.nmm.elastic.Material` in its ``solid`` field); a solid scene's are its
``Material``. :func:`get` and :func:`replace` address a leaf by a dotted name
("c0", "solid.E"); :func:`validate` checks the ranges (a clear error on concrete values,
an ``eqx.error_if`` guard under a transformation) and :func:`check_matches` the tree's
structure against the scene's.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .nmm.elastic import MATERIAL_RULES, Material


class Params(eqx.Module):
    """Physical parameters, all array leaves (changing them never recompiles).

    rho0: fluid reference density [kg/m^3]; c0: numerical speed of sound [m/s];
    alpha: Monaghan artificial-viscosity coefficient [-]; nu: kinematic viscosity
    [m^2/s] (laminar term of Morris et al. 1997); delta: delta-SPH density diffusion
    coefficient [-] (used only where the scene enables delta-SPH); gravity (2,) [m/s^2];
    solid: the coupled NMM solid's :class:`Material` (None without a solid).
    """

    rho0: jax.Array
    c0: jax.Array
    alpha: jax.Array
    nu: jax.Array
    delta: jax.Array
    gravity: jax.Array
    solid: Material | None

    def __init__(self, *, rho0=1000.0, c0=20.0, alpha=0.02, nu=0.0, delta=0.1,
                 gravity=(0.0, -9.81), solid: Material | None = None, dtype=None):
        dtype = dtype or jnp.result_type(float)
        self.rho0 = jnp.asarray(rho0, dtype)
        self.c0 = jnp.asarray(c0, dtype)
        self.alpha = jnp.asarray(alpha, dtype)
        self.nu = jnp.asarray(nu, dtype)
        self.delta = jnp.asarray(delta, dtype)
        self.gravity = jnp.asarray(gravity, dtype)
        self.solid = solid
        validate(self)  # raises on concrete values out of range (traced ones: guarded in a run)

    def replace(self, **values) -> "Params":
        """A copy with some fields set, e.g. ``params.replace(alpha=0.1)`` or
        ``params.replace(solid=material)``; see :func:`replace` for dotted names ("solid.E")."""
        out = self
        for name, value in values.items():
            if name == "solid":
                if value is not None and not isinstance(value, Material):
                    raise TypeError(f"solid must be a Material or None, got {type(value).__name__}")
                out = eqx.tree_at(lambda p: p.solid, out, value, is_leaf=lambda x: x is None)
            else:
                out = replace(out, name, value)
        return out


#: name -> (test on the value, what the value must be); dotted names reach into ``solid``
_RULES = {
    "rho0": (lambda v: v > 0, "positive"),
    "c0": (lambda v: v > 0, "positive"),
    "alpha": (lambda v: v >= 0, "non-negative"),
    "nu": (lambda v: v >= 0, "non-negative"),
    "delta": (lambda v: v >= 0, "non-negative"),
    "gravity": (lambda v: jnp.isfinite(v), "finite"),
}


def names(params) -> tuple[str, ...]:
    """The dotted names of every leaf of ``params`` (a :class:`Params` or a ``Material``)."""
    if isinstance(params, Material):
        return params.names
    solid = () if params.solid is None else tuple(f"solid.{n}" for n in params.solid.names)
    return tuple(_RULES) + solid


def _path(params, name):
    parts = name.split(".")
    valid = names(params)
    if name not in valid:
        raise ValueError(f"the parameters have no {name!r}; they have {', '.join(valid)}")
    return parts


def get(params, name: str) -> jax.Array:
    """The leaf ``name`` ("c0", "solid.E"; a solid scene's: "E")."""
    out = params
    for part in _path(params, name):
        out = getattr(out, part)
    return out


def replace(params, name: str, value):
    """A copy of ``params`` with the leaf ``name`` set to ``value`` (cast to the leaf's dtype
    and shape, so a compiled run is reused); traced values pass through (for grad)."""
    old = get(params, name)
    value = jnp.broadcast_to(jnp.asarray(value, old.dtype), old.shape)
    path = _path(params, name)

    def where(p):
        for part in path:
            p = getattr(p, part)
        return p

    return eqx.tree_at(where, params, value)


def concrete(value):
    """``value`` as a NumPy array, or None where it is traced."""
    try:
        return np.asarray(value)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return None


def validate(params):
    """``params`` with every leaf checked against its range: a ``ValueError`` naming the
    leaf when its value is concrete, an ``eqx.error_if`` guard (raised when the compiled
    run executes) when it is traced. Returns the (possibly guarded) parameters."""
    rules = MATERIAL_RULES if isinstance(params, Material) else _RULES
    trees = [(params, rules, "")]
    if isinstance(params, Params) and params.solid is not None:
        trees.append((params.solid, MATERIAL_RULES, "solid."))
    for tree, table, prefix in trees:
        for name, (test, what) in table.items():
            value = getattr(tree, name)
            if value is None:  # a material without a strength
                continue
            ok = test(value) & jnp.isfinite(value)
            message = f"parameter {prefix}{name} must be finite and {what}"
            known = concrete(ok)
            if known is not None:
                if not np.all(known):
                    raise ValueError(f"{message}, got {np.asarray(value).tolist()}")
                continue
            params = replace(params, prefix + name, eqx.error_if(value, ~jnp.all(ok), message))
    return params


def check_matches(reference, params) -> None:
    """Raise if ``params`` is not the same tree as the scene's ``reference`` (leaf for leaf,
    shapes and dtypes; a missing or extra ``solid`` included)."""
    if type(reference) is not type(params):
        raise TypeError(f"the scene's parameters are a {type(reference).__name__}, got "
                        f"{type(params).__name__}")
    if jax.tree.structure(reference) != jax.tree.structure(params):
        has = "has" if getattr(reference, "solid", None) is not None else "has no"
        raise ValueError(f"the parameters' tree does not match the scene's (the scene {has} solid "
                         f"material): {jax.tree.structure(params)} against {jax.tree.structure(reference)}")
    for name in names(reference):
        a, b = get(reference, name), get(params, name)
        if jnp.shape(a) != jnp.shape(b) or jnp.result_type(a) != jnp.result_type(b):
            raise ValueError(f"parameter {name} has shape {jnp.shape(b)} and dtype {jnp.result_type(b)}; "
                             f"the scene's has {jnp.shape(a)} and {jnp.result_type(a)}")


def checked(default, params):
    """The parameters a run uses: the scene's ``default`` when ``params`` is None, else
    ``params`` checked against it (:func:`check_matches`) and validated (:func:`validate`)."""
    if params is None:
        return default
    solid = getattr(params, "solid", None)
    if solid is not None and solid.gravity is None and default.solid.gravity is not None:
        params = params.replace(solid=solid.with_gravity(params.gravity))  # as the scene did
    check_matches(default, params)
    return validate(params)
