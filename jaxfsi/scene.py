"""Scene: the parts of a run (fluid, solid, the interface between them), their initial
state and the default parameters.

:func:`make_scene` builds a fluid scene (optionally beside a solid) from regions of fluid
(polygons) and wall polylines in a few lines, checks the input before any compute, and
sizes the neighbour search; :func:`make_solid_scene` builds a solid alone.
"""

import dataclasses
import math
import warnings
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import coupling, geometry
from . import params as params_mod
from .named import positive
from .nmm import scene as nmm_scene
from .nmm.cover import Cover
from .nmm.elastic import Material
from .nmm.model import SolidModel
from .nmm.scene import Solid
from .options import InterfaceOptions, SearchOptions, SPHOptions
from .params import Params
from .sph import neighbors
from .sph.observers import AbstractObserver
from .sph.step import Fluid, FluidStructure
from .sph.timestep import stable_dt


class Parts(eqx.Module):
    """What a step traces: the fluid and the solid (either may be None) and the step dt
    [s], a constant of the compiled step."""

    fluid: Fluid | None
    solid: Solid | None
    dt: float = eqx.field(static=True)

    def time_step(self) -> jax.Array:
        """dt [s] in the parts' precision."""
        dtype = self.fluid.x.dtype if self.fluid is not None else self.solid.u0.dtype
        return jnp.asarray(self.dt, dtype)


class Scene(eqx.Module):
    """A built scene: its parts — ``fluid`` (:class:`~jaxfsi.sph.step.Fluid`), ``solid``
    (:class:`~jaxfsi.nmm.scene.Solid`) and the ``interface`` between them
    (:class:`~jaxfsi.coupling.Interface`), any of them None — and its defaults:
    ``params`` (a :class:`Params`, a coupled solid's material in ``params.solid``; a
    solid alone's :class:`~jaxfsi.nmm.elastic.Material`), dt [s] the step and dt_bound
    [s] the fluid's stability bound (None without fluid), t_end [s] the end time that
    covers the scene's validation, ``save_every`` the steps between frames; metrics:
    ``f(scene, records, final, frames) -> (metrics, series)``.
    """

    name: str = eqx.field(static=True)
    fluid: Fluid | None
    solid: Solid | None
    interface: coupling.Interface | None
    params: Params | Material
    dt: float = eqx.field(static=True)
    dt_bound: float | None = eqx.field(static=True)
    t_end: float = eqx.field(static=True)
    save_every: int = eqx.field(static=True)
    metrics: Callable | None = eqx.field(static=True)
    info: tuple[tuple[str, Any], ...] = eqx.field(static=True)

    @property
    def parts(self) -> Parts:
        return Parts(self.fluid, self.solid, self.dt)

    @property
    def n_fluid(self) -> int:
        """The number of fluid particles (0 without fluid)."""
        return 0 if self.fluid is None else self.fluid.structure.n_fluid

    def get(self, key, default=None):
        """A value of the scene's ``info`` (its geometry, for metrics and plots)."""
        return dict(self.info).get(key, default)

    def checked(self, params):
        """The parameters a run of the scene uses (:func:`jaxfsi.params.checked`: None gives
        its defaults); a concrete nonzero nu is refused where its fluid's step leaves the
        laminar viscosity out (made with nu = 0: :class:`~jaxfsi.options.SPHOptions`)."""
        params = params_mod.checked(self.params, params)
        if self.fluid is not None and not self.fluid.structure.laminar_viscosity:
            nu = params_mod.concrete(params.nu)
            if nu is not None and np.any(nu != 0):
                raise ValueError(f"nu = {nu.tolist()} m^2/s, but the scene {self.name!r} was made with "
                                 "nu = 0 and its step leaves the laminar viscosity out; make it with "
                                 "SPHOptions(laminar_viscosity=True) to run or differentiate with nu")
        return params

    def with_fluid_structure(self, **changes) -> "Scene":
        """The scene with these fields of its fluid's structure
        (:class:`~jaxfsi.sph.step.FluidStructure`) replaced."""
        structure = dataclasses.replace(self.fluid.structure, **changes)
        return dataclasses.replace(self, fluid=dataclasses.replace(self.fluid, structure=structure))


def rectangle(x0, y0, x1, y1):
    """The polygon (4, 2) of the box [x0, x1] x [y0, y1] [m]."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def make_scene(
    name: str,
    *,
    dx: float,
    fluid,
    walls=(),
    lower,
    upper,
    v_ref: float,
    t_end: float,
    params: Params | None = None,
    initial_pressure: Callable | None = None,
    dt: float | None = None,
    force_dt: bool = False,
    save_every: int | None = None,
    lattice_origin=(0.0, 0.0),
    sph: SPHOptions = SPHOptions(),
    search: SearchOptions = SearchOptions(),
    solid: Scene | None = None,
    wetted=(),
    interface: InterfaceOptions = InterfaceOptions(),
    observers=(),
    metrics: Callable | None = None,
    info: dict | None = None,
) -> Scene:
    """Build a scene from fluid polygons and wall polylines.

    Args:
      dx: particle spacing [m] (> 0); fluid particles fill each polygon in ``fluid`` on
        the lattice ``lattice_origin + (i + 1/2, j + 1/2) dx``.
      walls: polylines (m, 2) [m], the fluid on their left; boundary particles by
        ``sph.wall_model``.
      lower, upper: the computational domain [m]; particles leaving it are excluded.
      v_ref: the largest flow speed expected [m/s], for the time-step bound.
      t_end: the end time [s]; ``save_every``: the steps between frames (default: 40
        frames a run).
      params: the default :class:`Params` (a coupled solid's material in ``params.solid``,
        default the solid scene's).
      initial_pressure: ``p(points (n, 2)) -> (n,)`` [Pa], e.g. hydrostatic; 0 if None.
      dt: the step [s]; default the stability bound; above the bound it is refused
        unless ``force_dt``.
      sph: the SPH step's options (:class:`~jaxfsi.options.SPHOptions`: kernel, h/dx,
        wall model, integrator, density regularisation, viscosity, the blow-up guard).
      search: the neighbour search's (:class:`~jaxfsi.options.SearchOptions`).
      solid: an NMM solid (a dynamic :func:`make_solid_scene`; its part and material),
        stepped with the fluid's dt; ``wetted``: the polylines of its boundary that the
        fluid touches (fluid on their left), where virtual particles go every dx;
        ``interface``: how the two exchange loads (:class:`~jaxfsi.options.InterfaceOptions`).
      observers: pairs (name, :class:`~jaxfsi.sph.observers.AbstractObserver`) recorded every step.
      metrics: ``f(scene, records, final, frames) -> (metrics, series)`` for the summary;
        ``info``: the scene's geometry for metrics and plots.
    """
    _check_numbers(dx=dx, t_end=t_end, v_ref=v_ref)
    _check_groups(sph=(sph, SPHOptions), search=(search, SearchOptions),
                  interface=(interface, InterfaceOptions))
    params, solid = _coupled_params(params, solid, observers, interface.impedance)
    lower, upper = _domain(lower, upper, observers)
    h = sph.h_factor * dx
    r_cut = sph.kernel.support * h
    x_f = _fluid_points(fluid, dx, lower, upper, lattice_origin)
    if solid is not None:
        _check_solid(solid, x_f, wetted, lower, upper, interface, sph.wall_model)
    _check_walls(x_f, walls, wetted, dx, r_cut)
    wall, iface = _boundary(walls, solid, wetted, dx, r_cut, sph.wall_model, lattice_origin, interface)
    dt, bound = _time_step(params, h, v_ref, sph.artificial_viscosity, dt, force_dt)
    x_all = np.concatenate([x_f, np.asarray(wall.x)]) if wall is not None else x_f
    spec = neighbors.allocate(x_all, np.ones(len(x_all), bool), len(x_f), r_cut=r_cut,
                              lower=lower, upper=upper, skin=search.skin, cell_capacity=search.cell_capacity,
                              max_neighbors=search.max_neighbors, wet_capacity=search.wet_capacity)
    p0 = np.zeros(len(x_f)) if initial_pressure is None else np.asarray(initial_pressure(x_f), np.float64)
    n_wall = 0 if wall is None else int(wall.x.shape[0])
    structure = FluidStructure(
        kernel=sph.kernel, integrator=sph.integrator, walls=sph.wall_model if n_wall else None, spec=spec,
        dx=float(dx), h=float(h), lower=lower, upper=upper, n_fluid=len(x_f), n_wall=n_wall,
        shepard_every=sph.shepard_every, delta_sph=bool(sph.delta_sph), observers=tuple(observers),
        reactions=iface is not None, artificial_viscosity=bool(sph.artificial_viscosity),
        laminar_viscosity=bool(np.any(np.asarray(params.nu) != 0)) if sph.laminar_viscosity is None
        else bool(sph.laminar_viscosity),
        max_excluded_fraction=float(sph.max_excluded_fraction),
    )
    dtype = jnp.result_type(float)
    part = Fluid(structure, jnp.asarray(x_f, dtype), jnp.zeros((len(x_f), 2), dtype), jnp.asarray(p0, dtype),
                 jnp.full((len(x_f),), dx * dx, dtype), wall)
    n_total = max(int(math.ceil(t_end / dt)), 1)
    return Scene(
        name=name, fluid=part, solid=solid, interface=iface, params=params, dt=float(dt),
        dt_bound=float(bound), t_end=float(t_end), save_every=int(save_every or max(n_total // 40, 1)),
        metrics=metrics, info=tuple((info or {}).items()),
    )


def _check_numbers(*, dx, t_end, v_ref):
    positive("dx", dx)
    positive("t_end", t_end)
    if v_ref < 0:
        raise ValueError(f"v_ref must be non-negative, got {v_ref}")


def _check_groups(**groups):
    for label, (value, cls) in groups.items():
        if not isinstance(value, cls):
            raise TypeError(f"{label} must be a {cls.__name__} (jaxfsi.options), got {type(value).__name__}")


def _coupled_params(params, solid, observers, impedance):
    """The run's one parameter tree (a coupled solid's material in ``params.solid``) and the
    solid's part, checked."""
    params = Params() if params is None else params
    if not isinstance(params, Params):
        raise TypeError(f"params must be a Params, got {type(params).__name__}")
    if solid is None and impedance:
        raise ValueError("the interface's impedance is the fluid's on a coupled solid: the scene has none")
    if solid is None and params.solid is not None:
        raise ValueError("params.solid is set but the scene has no solid")
    if solid is None:
        return params, None
    if not (isinstance(solid, Scene) and solid.solid is not None and solid.fluid is None
            and solid.solid.structure.scheme is not None):
        raise TypeError("solid must be a dynamic solid scene (make_solid_scene with a scheme)")
    clash = {name for name, _ in observers} & set(solid.solid.structure.probe_names)
    if clash:
        raise ValueError(f"an observer and a solid probe share the name {sorted(clash)[0]!r}")
    material = solid.params if params.solid is None else params.solid
    if material.gravity is None:  # the solid weighs what the fluid's gravity says
        material = material.with_gravity(params.gravity)
    return params.replace(solid=material), solid.solid


def _domain(lower, upper, observers):
    lower = tuple(float(v) for v in lower)
    upper = tuple(float(v) for v in upper)
    if not (upper[0] > lower[0] and upper[1] > lower[1]):
        raise ValueError(f"domain upper {upper} must exceed lower {lower}")
    for label, observer in observers:
        if not isinstance(observer, AbstractObserver):
            raise TypeError(f"observer {label!r} must be an AbstractObserver, got {type(observer).__name__}")
        observer.check(lower, upper)
    return lower, upper


def _fluid_points(fluid, dx, lower, upper, origin):
    """The fluid particles (n, 2) [m]: the lattice ``origin + (i + 1/2, j + 1/2) dx`` inside
    each polygon."""
    points = []
    for polygon in fluid:
        polygon = np.asarray(polygon, np.float64)
        if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
            raise ValueError(f"a fluid region must be a polygon of shape (m >= 3, 2), got {polygon.shape}")
        lo, hi = polygon.min(axis=0), polygon.max(axis=0)
        if np.any(lo < np.array(lower) - 1e-12) or np.any(hi > np.array(upper) + 1e-12):
            raise ValueError(f"fluid region {lo.tolist()}-{hi.tolist()} lies outside the "
                             f"domain {lower}-{upper}")
        _check_fill(polygon, dx, origin)
        cand = geometry.lattice(lo, hi, dx, origin)
        points.append(cand[geometry.inside_polygon(cand, polygon)])
    x_f = np.concatenate(points) if points else np.zeros((0, 2))
    if len(x_f) == 0:
        raise ValueError("the fluid regions hold no particle at this dx")
    return x_f


def _check_fill(polygon, dx, origin):
    """Refuse a fluid region whose axis-aligned edges lie off the lattice's cell lines
    ``origin + i dx``: the particles, at the cells' centres, would stop short of them (a
    0.146 m column at dx 4 mm holds 0.144 m of water)."""
    edges = [(axis, c - origin[axis]) for axis, c in geometry.aligned_edges(polygon)]
    off = [(axis, k) for axis, k in ((axis, c / dx) for axis, c in edges) if abs(k - round(k)) > 1e-6]
    if not off:
        return
    axis, k = off[0]
    name, o = "xy"[axis], origin[axis]
    fits = geometry.fitting_spacing([c for _, c in edges], dx)
    hint = f"dx = {fits:.6g} m fits its edges" if fits else "no dx near this one fits its edges"
    below, above = o + math.floor(k) * dx, o + math.ceil(k) * dx
    raise ValueError(f"the fluid region's edge {name} = {o + k * dx:.6g} m lies between the particle "
                     f"lattice's lines {name} = {below:.6g} and {above:.6g} m (dx {dx:.6g} m, lattice_origin "
                     f"{tuple(origin)}): the water would stop short of it; {hint}, or move the edge or "
                     f"lattice_origin")


def _check_solid(solid: Solid, x_f, wetted, lower, upper, options: InterfaceOptions, wall_model):
    if not wetted:
        raise ValueError("a coupled solid needs its wetted boundary polylines")
    options.load_model.check(wall_model)
    uncut = [what for what, asked in {  # what is built on the uncut elements
        "the interface's impedance": options.impedance,
        "a hydrostatic wall model's added mass (VirtualParticles(hydrostatic=False) has none)":
            wall_model.hydrostatic}.items() if asked]
    if solid.fracture is not None and uncut:
        raise ValueError(f"{uncut[0]} is built on the uncut elements and cannot follow a crack's cuts: a "
                         "solid that may crack runs without it")
    inside = solid.cover.contains(x_f)
    if np.any(inside):
        raise ValueError(f"the solid overlaps the fluid: the particle at "
                         f"{x_f[np.argmax(inside)].round(6).tolist()} lies inside it")
    for line in wetted:
        line = np.asarray(line, np.float64)
        if np.any(line < np.array(lower) - 1e-12) or np.any(line > np.array(upper) + 1e-12):
            raise ValueError(f"a wetted boundary {line.tolist()} lies outside the fluid's domain "
                             f"{lower}-{upper}")
        _check_orientation(solid, line)


def _check_orientation(solid: Solid, line):
    """Refuse a wetted polyline drawn the wrong way round: the fluid goes on its left, so
    just left of each segment's middle must lie outside the body and just right of it
    inside (most segments; a segment over a crack or a corner may see neither)."""
    a, b = line[:-1], line[1:]
    length = np.linalg.norm(b - a, axis=1)
    keep = length > 0
    t = (b - a)[keep] / length[keep, None]
    left = np.stack([-t[:, 1], t[:, 0]], axis=1)
    eps = 0.05 * length[keep, None]
    middle = 0.5 * (a + b)[keep]
    wet_left = solid.cover.contains(middle + eps * left) & ~solid.cover.contains(middle - eps * left)
    if len(t) and np.mean(wet_left) > 0.5:
        raise ValueError(f"the wetted boundary {line.round(6).tolist()} has the solid on its left, where the "
                         "fluid goes: list its points the other way round")


def _check_walls(x_f, walls, wetted, dx, r_cut):
    for k, line in enumerate([*walls, *wetted]):
        line = np.asarray(line, np.float64)
        if line.ndim != 2 or line.shape[1] != 2 or len(line) < 2:
            raise ValueError(f"a wall must be a polyline of shape (m >= 2, 2), got {line.shape}")
        dist, side = geometry.distance_to_polyline(x_f, line)
        bad = dist < 0.5 * dx * (1 - 1e-6)
        if k < len(walls):  # behind a solid's face may be its other side's fluid (checked above)
            bad |= (side < 0) & (dist < r_cut)
        if np.any(bad):
            where = x_f[np.argmax(bad)].round(6).tolist()
            raise ValueError(f"fluid overlaps a wall: the particle at {where} is within dx/2 of "
                             "the wall or on its outer side")


def _boundary(walls, solid, wetted, dx, r_cut, wall_model, origin, options: InterfaceOptions):
    """The boundary particles (the rigid walls', then the solid's virtual particles where
    it starts) and the solid's interface (with the static ``options``), or None."""
    wall = iface = None
    if walls:
        wall = wall_model.layout([np.asarray(w, np.float64) for w in walls], dx, r_cut, origin)
    if solid is None:
        return wall, None
    iface = coupling.interface(solid.cover, wetted, dx, wall_model, r_cut, origin)
    iface = dataclasses.replace(iface, load_model=options.load_model,
                                load_relaxation=float(options.load_relaxation),
                                interface_impedance=bool(options.impedance))
    _warn_if_wetted_through(iface, dx, r_cut)
    if solid.fracture is not None and options.crack_faces:
        iface = coupling.with_crack_faces(iface, solid.cover, solid.fracture.topology, dx)
    virtual = jax.jit(coupling.initial_wall)(solid, iface)
    wall = virtual if wall is None else jax.tree.map(lambda a, b: jnp.concatenate([a, b]), wall, virtual)
    return wall, iface


def _time_step(params, h, v_ref, artificial_viscosity, dt, force_dt):
    """``(dt, bound)`` [s]: the step (the bound unless given; above it refused unless
    ``force_dt``) and the stability bound (:func:`~jaxfsi.sph.timestep.stable_dt`)."""
    g = float(np.linalg.norm(np.asarray(params.gravity)))
    bound, which = stable_dt(h=h, c0=float(params.c0), v_max=v_ref, g=g, nu=float(params.nu),
                             alpha=float(params.alpha) if artificial_viscosity else 0.0)
    if dt is None:
        return bound, bound
    positive("dt", dt)
    if dt > bound * (1 + 1e-9) and not force_dt:
        raise ValueError(f"dt={dt:.4g} s exceeds the stability bound {bound:.4g} s (the {which} "
                         "limit); lower it or pass force_dt=True")
    return dt, bound


def _warn_if_wetted_through(iface, dx, r_cut):
    """Warn where two opposite wetted faces of the solid are closer than the kernel support
    less a spacing: the fluid on either side then interacts through the solid."""
    feet, normal = np.asarray(iface.x0), np.asarray(iface.normal0)
    gap = np.sqrt(np.sum((feet[:, None] - feet[None]) ** 2, axis=-1))
    facing = (normal @ normal.T < -0.5) & (gap + dx < r_cut)
    if np.any(facing):
        thin = float(np.min(np.where(facing, gap, np.inf)))
        warnings.warn(f"the solid is {thin:.3g} m thick between two wetted faces: fluid particles on its two "
                      f"sides come within the kernel support ({r_cut:.3g} m) of each other through it; dx <= "
                      f"{thin * dx / (r_cut - dx):.3g} m keeps them apart", stacklevel=5)


def make_solid_scene(name, *, cover: Cover, model: SolidModel, material: Material, fixed, loads=(),
                     probes=(), scheme=None, options=None, dt=None, t_end=None, u0=None, v0=None,
                     save_every=None, metrics=None, info=None, spare_patches=0, spare_elements=0,
                     coarse_groups="auto", cracks=(), growth_rule=None, crack_capacity=64, load_ramp=0.0,
                     ground=(0.0, 0.0), contact=None) -> Scene:
    """A scene of a solid alone: its part (:func:`jaxfsi.nmm.scene.solid`, which the other
    arguments go to) run for ``t_end`` [s] in steps ``dt`` [s] by ``scheme`` (a
    :class:`~jaxfsi.nmm.dynamics.Newmark`), or one static solve (``scheme`` None). A dynamic
    solid given to :func:`make_scene` needs neither ``dt`` nor ``t_end``: it steps with the
    fluid, to the coupled scene's end."""
    if scheme is not None and not all(v is None or v > 0 for v in (dt, t_end)):
        raise ValueError(f"a dynamic scene's dt and t_end must be positive, got {dt}, {t_end}")
    part = nmm_scene.solid(cover=cover, model=model, material=material, fixed=fixed, loads=loads,
                           probes=probes, scheme=scheme, options=options, u0=u0, v0=v0,
                           spare_patches=spare_patches, spare_elements=spare_elements,
                           coarse_groups=coarse_groups, cracks=cracks, growth_rule=growth_rule,
                           crack_capacity=crack_capacity, load_ramp=load_ramp, ground=ground, contact=contact)
    dt, t_end = (float(v or 0.0) for v in (dt, t_end))  # 0: none (static, or set when coupled)
    n_total = max(int(math.ceil(t_end / dt)), 1) if dt and t_end else 1
    return Scene(name=name, fluid=None, solid=part, interface=None, params=material, dt=dt, dt_bound=None,
                 t_end=t_end, save_every=int(save_every or max(n_total // 40, 1)), metrics=metrics,
                 info=tuple((info or {}).items()))
