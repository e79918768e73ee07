"""Matplotlib figures of a run (written to files; the Agg backend, no display needed)."""

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from . import reference


def snapshots(scene, frames, path, n=4, length_scale=1.0, time_scale=None):
    """Fluid particles coloured by pressure at ``n`` times (like the paper's Fig. 14)."""
    picks = np.linspace(0, len(frames) - 1, n + 1).round().astype(int)[1:]
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.2), constrained_layout=True)
    p_all = np.concatenate([frames[k][2][frames[k][3]] for k in picks])
    vmax = float(np.percentile(p_all, 99)) if p_all.size else 1.0
    for ax, k in zip(np.atleast_1d(axes), picks):
        t, x, p, active = frames[k]
        if scene.fluid.wall is not None:
            w = np.asarray(scene.fluid.wall.x)
            ax.scatter(w[:, 0], w[:, 1], s=0.5, c="0.6", marker="s")
        sc = ax.scatter(x[active, 0], x[active, 1], c=p[active], s=1.0, cmap="viridis",
                        vmin=0.0, vmax=vmax)
        label = f"t = {t:.3f} s" if time_scale is None else f"t* = {t * time_scale:.2f}"
        ax.set_title(label)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    np.atleast_1d(axes)[0].set_ylabel("y [m]")
    fig.colorbar(sc, ax=axes, label="p [Pa]", shrink=0.8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def p1_history(series, path):
    """Pressure at Buchner's sensor P1 against the measurement."""
    measured = reference.buchner_p1()
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    ax.plot(series["t_star"], series["p_star"], lw=0.6, label="jaxfsi")
    ax.plot(measured["t_star"], measured["p_star"], "k.", ms=4, label="Buchner (2002)")
    ax.set_xlabel(r"$t\sqrt{g/H}$")
    ax.set_ylabel(r"$p / \rho g H$")
    ax.set_xlim(1.5, max(series["t_star"][-1], 7.0))
    ax.set_ylim(-0.2, 1.6)
    ax.legend()
    ax.set_title("Dam break: pressure at P1 (right wall, y = 0.16 m)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def gate_tip(series, path):
    """The elastic gate's free end against Antoci et al.'s (2007) measurement."""
    measured = reference.antoci_gate()
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    for key, colour in (("ux", "C0"), ("uy", "C1")):
        ax.plot(series["t"], series[key], lw=0.8, color=colour, label=f"jaxfsi {key}")
        ax.plot(measured["t_s"], measured[f"{key}_m"], "o", ms=4, color=colour, mfc="none",
                label=f"Antoci et al. (2007) {key}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("free-end displacement [m]")
    ax.legend(ncol=2, fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def time_series(t, ys, labels, ylabel, path, reference_value=None, xlabel="t [s]"):
    """A few series over t (or over ``xlabel``) on one axis, with an optional horizontal
    reference line."""
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    for y, label in zip(ys, labels):
        ax.plot(t, y, lw=0.8, label=label)
    if reference_value is not None:
        ax.axhline(reference_value, color="k", ls="--", lw=0.8, label="reference")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def panels(t, ys, labels, path, xlabel="t [s]"):
    """One panel a series over t, stacked, each labelled (a probe's record and unit)."""
    fig, axes = plt.subplots(len(ys), 1, figsize=(7, 1.8 * len(ys) + 0.6), sharex=True,
                             constrained_layout=True, squeeze=False)
    for ax, y, label in zip(axes[:, 0], ys, labels):
        ax.plot(t, y, lw=0.8)
        ax.set_ylabel(label, fontsize=7)
    axes[-1, 0].set_xlabel(xlabel)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _draw(ax, mesh, material, u, magnify=1.0, norm=None):
    """Add the solid's manifold elements (:class:`jaxfsi.fields.Mesh`) at patch DOFs u,
    displacements times ``magnify``, coloured by the element mean of sigma_xx; the
    collection."""
    from matplotlib.collections import PolyCollection

    sxx = mesh.stress(material, u)[:, 0]
    moved = mesh.vertices + magnify * mesh.displacement(u)
    polys = np.split(moved, np.cumsum(mesh.counts)[:-1])
    pc = PolyCollection(polys, array=sxx, cmap="coolwarm", norm=norm, edgecolors="0.3", linewidths=0.1)
    ax.add_collection(pc)
    return pc


def _mesh(scene):
    from .fields import Mesh
    from .step import solid_params

    return Mesh(scene), solid_params(scene.parts, scene.params)


def deformed_body(scene, frames, path, n=1):
    """The solid's manifold elements, displaced (magnified to 10 % of the body's size)
    and coloured by sigma_xx, at the last of the solid's ``frames`` (``(t, u, boundary)``;
    ``n`` panels ending there)."""
    mesh, material = _mesh(scene)
    picks = np.linspace(0, len(frames) - 1, n + 1).round().astype(int)[1:] if n > 1 else [len(frames) - 1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n + 0.6), constrained_layout=True, squeeze=False)
    peak = max(float(np.max(np.abs(u))) for _, u, _ in frames) or 1.0
    magnify = 0.1 * mesh.size / peak
    for ax, k in zip(axes[:, 0], picks):
        t, u, _ = frames[k]
        pc = _draw(ax, mesh, material, u, magnify)
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_title(f"t = {t:.4g} s, displacement x {magnify:.3g}")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        fig.colorbar(pc, ax=ax, label=r"$\sigma_{xx}$ [Pa]", shrink=0.8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def coupled_snapshots(scene, frames, solid_frames, path, n=3, time_scale=None):
    """Fluid particles coloured by pressure and the NMM solid (true displacements) by
    sigma_xx, in one picture at ``n`` times; ``solid_frames`` (t, u, boundary) beside ``frames``."""
    from matplotlib.colors import Normalize

    mesh, material = _mesh(scene)
    picks = np.linspace(0, len(frames) - 1, n + 1).round().astype(int)[1:]
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 3.6), constrained_layout=True, squeeze=False)
    p_all = np.concatenate([frames[k][2][frames[k][3]] for k in picks])
    vmax = float(np.percentile(p_all, 99)) if p_all.size else 1.0
    rigid = scene.fluid.wall.x[:scene.fluid.structure.n_wall - scene.interface.n_virtual]
    stress = None
    for ax, k in zip(axes[0], picks):
        t, x, p, active = frames[k]
        if len(rigid):
            ax.scatter(rigid[:, 0], rigid[:, 1], s=0.5, c="0.6", marker="s")
        sc = ax.scatter(x[active, 0], x[active, 1], c=p[active], s=1.0, cmap="viridis", vmin=0.0, vmax=vmax)
        pc = _draw(ax, mesh, material, solid_frames[k][1], 1.0, norm=stress)
        stress = stress or Normalize(*pc.get_clim())
        pc.set_norm(stress)
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_title(f"t = {t:.3f} s" if time_scale is None else f"t* = {t * time_scale:.2f}")
        ax.set_xlabel("x [m]")
    axes[0, 0].set_ylabel("y [m]")
    fig.colorbar(sc, ax=axes, label="fluid p [Pa]", shrink=0.8)
    fig.colorbar(pc, ax=axes, label=r"solid $\sigma_{xx}$ [Pa]", shrink=0.8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def crack_snapshots(scene, crack_frames, path, n=3, fluid_frames=None):
    """The cracking solid at ``n`` of its frames (the paper's Fig. 17): its quadrature
    points coloured by sigma_xx, the crack path over them; ``crack_frames`` (t, u,
    topology, cracks) on the host; ``fluid_frames``: a coupled run's fluid frames (t, x,
    p, active) taken with them, its particles drawn behind the solid."""
    from .nmm import elastic, topology
    from .step import solid_params

    S, material = scene.solid.structure, solid_params(scene.parts, scene.params)
    picks = np.linspace(0, len(crack_frames) - 1, n).round().astype(int)
    width = 3.6 if fluid_frames is None else 5.4
    fig, axes = plt.subplots(1, n, figsize=(width * n, 4.4), constrained_layout=True, squeeze=False)
    for ax, k in zip(axes[0], picks):
        t, u, topo, cracks = crack_frames[k]
        if fluid_frames is not None:
            _, x, _, active = fluid_frames[k]
            ax.scatter(x[active, 0], x[active, 1], s=0.5, c="tab:blue", alpha=0.5)
        used = np.asarray(topo.points.weight) > 0
        x = np.asarray(topology.positions(topo, topo.points))[used]
        sxx = np.asarray(elastic.stress(S.model, material, topo.points, u)[:, 0, 0])[used]
        limit = float(np.percentile(np.abs(sxx), 99)) or 1.0
        sc = ax.scatter(x[:, 0], x[:, 1], c=sxx / 1e6, s=2.0, cmap="coolwarm", vmin=-limit / 1e6,
                        vmax=limit / 1e6)
        segments = np.asarray(cracks.segments)[np.asarray(cracks.owner) >= 0]
        for a, b in segments:
            ax.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=1.5)
        ax.set_title(f"t = {t:.3g} s" + (f", load x {S.load_factor(t):.2f}" if S.load_ramp else ""))
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        fig.colorbar(sc, ax=ax, label=r"$\sigma_{xx}$ [MPa]", shrink=0.7)
    axes[0, 0].set_ylabel("y [m]")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def crack_history(series, path):
    """Crack length and mouth opening against time (``series.crack_length``)."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    ax1.plot(series["t"], series["length_m"])
    ax1.set_ylabel("crack length [m]")
    ax2.plot(series["t"], 1e3 * np.asarray(series["opening_m"]))
    ax2.set_ylabel("mouth opening [mm]")
    for ax in (ax1, ax2):
        ax.set_xlabel("t [s]")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def calibration(result: dict, path):
    """Loss and parameter against iteration of a calibration (``calibration.json``'s fields),
    the true value dashed where there is one."""
    history = result["history"]
    k = [h["iteration"] for h in history]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
    ax1.semilogy(k, [max(h["loss"], 1e-300) for h in history], "o-")
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("loss (relative mean-square misfit)")
    ax2.plot(k, [h["value"] for h in history], "o-", label="fitted")
    if result.get("true") is not None:
        ax2.axhline(result["true"], color="k", ls="--", label="true")
    ax2.set_xlabel("iteration")
    ax2.set_ylabel(result["parameter"])
    ax2.legend()
    fig.suptitle(f"calibration: {result['case']}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


#: One-line figures of a series: (series, x key, y key, label, y label, file, reference metric).
LINE_FIGURES = (
    ("bottom_pressure", "t_s", "p_pa", "bottom (mean of probes)", "p [Pa]", "bottom_pressure.png",
     "bottom_pressure_ref_pa"),
    ("wall_displacement", "t_s", "ux_m", "right wall top u_x", "u [m]", "wall_displacement.png", None),
    ("midspan", "t_s", "w_m", "plate mid-span deflection", "w [m]", "midspan_deflection.png",
     "midspan_deflection_ref_m"),
    # the paper's Fig. 12b
    ("bottom_point_load", "x_m", "load_n", "fluid load on the bottom per particle spacing", "load [N/m]",
     "bottom_load.png", "bottom_point_load_ref_n"),
)


def write_figures(scene, result, out) -> list[str]:
    """The figures a finished run of ``scene`` calls for, written to the folder ``out``: their
    file names."""
    series = result.summary["series"]
    if scene.fluid is None:
        if result.crack_frames:  # the pieces a crack cuts are drawn from its topology's points
            crack_snapshots(scene, result.crack_frames, out / "crack.png")
            crack_history(series["crack_length"], out / "crack_length.png")
            return ["crack.png", "crack_length.png"]
        static = scene.solid.structure.scheme is None
        deformed_body(scene, result.solid_frames, out / "deformed.png", n=1 if static else 3)
        written = ["deformed.png"]
        if "tip" in series and len(series["tip"]["t"]) > 1:
            s = series["tip"]
            time_series(s["t"], [s["ux"], s["uy"]], ["tip u_x", "tip u_y"], "displacement [m]",
                             out / "tip_displacement.png")
            written.append("tip_displacement.png")
        return written
    time_scale = None
    if scene.get("H") is not None:
        time_scale = math.sqrt(scene.get("g") / scene.get("H"))
    snapshots(scene, result.frames, out / "snapshots.png", time_scale=time_scale)
    written = ["snapshots.png"]
    if result.crack_frames:  # the cracking solid with its water (an uncut drawing would hide the crack)
        crack_snapshots(scene, result.crack_frames, out / "crack.png", fluid_frames=result.frames)
        crack_history(series["crack_length"], out / "crack_length.png")
        written += ["crack.png", "crack_length.png"]
    elif scene.solid is not None:
        coupled_snapshots(scene, result.frames, result.solid_frames, out / "fsi.png",
                               time_scale=time_scale)
        written.append("fsi.png")
    if "p1" in series:
        p1_history(series["p1"], out / "p1_pressure.png")
        written.append("p1_pressure.png")
    if "gate_tip" in series:
        gate_tip(series["gate_tip"], out / "gate_tip.png")
        written.append("gate_tip.png")
    metrics = result.summary["metrics"]
    for key, x, y, label, ylabel, name, ref in LINE_FIGURES:
        if key in series:
            s = series[key]
            time_series(s[x], [s[y]], [label], ylabel, out / name, metrics.get(ref) if ref else None,
                             xlabel="x [m]" if x == "x_m" else "t [s]")
            written.append(name)
    return written


def animate(run, path, fps: int = 10) -> Path:
    """An animation of a run read back (:func:`jaxfsi.load`), a picture a frame: the fluid
    particles coloured by pressure, rigid walls grey, the solid's manifold elements at
    their displaced vertices coloured by von Mises stress, a crack's quadrature points
    by von Mises and its segments in black. MP4 where ``path`` ends so and ffmpeg is there,
    else a GIF (Pillow); returns the file written."""
    from matplotlib import animation
    from matplotlib.collections import PolyCollection

    from .fields import von_mises

    f, g = run.frames, run.geometry
    path = Path(path)
    if path.suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        path = path.with_suffix(".gif")
    p_max = float(np.percentile(f["fluid_p"], 99)) if "fluid_p" in f else 1.0
    stress = f.get("solid_von_mises", None)
    if "crack_points_stress" in f:
        stress = von_mises(*np.moveaxis(f["crack_points_stress"], -1, 0))
    s_max = (float(np.percentile(stress, 99)) or 1.0) if stress is not None else 1.0
    points = [a for a in (f.get("fluid_x"), g.get("rigid_x"), f.get("crack_points_x")) if a is not None]
    if "solid_node_u" in f:
        points.append(g["solid_vertices"][None] + f["solid_node_u"])
    everything = np.concatenate([a.reshape(-1, 2) for a in points])
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    fig, ax = plt.subplots(figsize=(7, 7 * (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-12) + 0.8),
                           constrained_layout=True)

    def draw(k):
        ax.clear()
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"t = {f['t'][k]:.4g} s")
        if "rigid_x" in g:
            ax.scatter(g["rigid_x"][:, 0], g["rigid_x"][:, 1], s=3, c="0.55", marker="s", linewidths=0)
        if "fluid_x" in f:
            on = f["fluid_active"][k]
            ax.scatter(*f["fluid_x"][k][on].T, c=f["fluid_p"][k][on], s=1.5, cmap="viridis", vmin=0,
                       vmax=p_max)
        if "solid_node_u" in f:
            moved = g["solid_vertices"] + f["solid_node_u"][k]
            polys = np.split(moved, np.cumsum(g["solid_counts"])[:-1])
            ax.add_collection(PolyCollection(polys, array=f["solid_von_mises"][k], cmap="magma",
                                             clim=(0, s_max), edgecolors="0.3", linewidths=0.1))
        if "crack_points_x" in f:
            used = f["crack_points_used"][k]
            ax.scatter(*f["crack_points_x"][k][used].T, c=stress[k][used], s=2, cmap="magma", vmin=0,
                       vmax=s_max)
            for a, b in f["crack_segments"][k][f["crack_owner"][k] >= 0]:
                ax.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=1.5)

    movie = animation.FuncAnimation(fig, draw, frames=len(f["t"]))
    writer = animation.FFMpegWriter(fps=fps) if path.suffix == ".mp4" else animation.PillowWriter(fps=fps)
    movie.save(path, writer=writer, dpi=100)
    plt.close(fig)
    return path
