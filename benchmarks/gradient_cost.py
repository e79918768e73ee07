"""Cost of a gradient through a whole run against the run itself, and its memory against
the run's length T, with and without checkpointing, float64.

For a fluid run (a collapsing column), the dynamic cantilever and the coupled hydrostatic
plate: the forward run and value-and-grad of a loss on its record (each compiled once,
best of repeats, side by side in one process), and the peak memory of the compiled
value-and-grad (XLA's buffer assignment: arguments + outputs + temporaries) at 4 lengths
spanning 10x, with the scan checkpointed in chunks of ~sqrt(T) and not; the exponent p of
memory ~ T^p fitted per scene. Then the gradient's size against T for the dam break
(chaotic) and the plate (bounded). Writes ``benchmarks/results/gradient_cost.{json,md,png}``.

    python benchmarks/gradient_cost.py           # T = 50 .. 500 (fluid, solid), 40 .. 400 (coupled)
    python benchmarks/gradient_cost.py --quick   # T = 20 .. 200, 2 repeats
"""

import argparse
import time

import _results
import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxfsi  # noqa: E402


def _column():
    params = jaxfsi.Params(c0=15.0, alpha=0.05, gravity=(0.0, -9.81))
    tank = np.array([[0.0, 0.6], [0.0, 0.0], [0.5, 0.0], [0.5, 0.6]])
    return jaxfsi.make_scene(
        "column", dx=0.025, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.3)], walls=[tank], lower=(-0.1, -0.1),
        upper=(0.6, 0.7), params=params, v_ref=2.0, t_end=1.0,
        sph=jaxfsi.SPHOptions(delta_sph=True, shepard_every=10),
        observers=[("p1", jaxfsi.PressureProbe(((0.0, 0.05),)))])


def _scenes():
    """name -> (scene, record(final, records) -> 1-d record)."""
    return {
        "fluid": (_column(), lambda final, rec: rec.observers["p1"][:, 0]),
        "solid": (jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=True, from_rest=True, periods=20,
                                           steps_per_period=50),
                  lambda final, rec: rec.solid.probes[:, 0, 1]),
        "coupled": (jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland"),
                    lambda final, rec: rec.solid.probes[:, 0, 1]),
    }


def _best(fn, repeats):
    jax.block_until_ready(fn())  # warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return min(times)


def _peak_bytes(compiled):
    m = compiled.memory_analysis()
    return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
               - m.alias_size_in_bytes)


def measure(name, scene, record, n_steps, checkpoint, repeats):
    def loss(params):
        final, records = jaxfsi.rollout(scene, params, n_steps, checkpoint=checkpoint)
        return jnp.mean(record(final, records) ** 2)

    params = scene.params
    forward = jax.jit(loss).lower(params).compile()
    grad = jax.jit(jax.value_and_grad(loss)).lower(params).compile()
    forward_s = _best(lambda: forward(params), repeats)
    grad_s = _best(lambda: grad(params), repeats)
    return {"scene": name, "n_steps": n_steps, "checkpointed": checkpoint, "forward_s": forward_s,
            "grad_s": grad_s, "ratio": grad_s / forward_s, "peak_memory_bytes": _peak_bytes(grad),
            "forward_peak_memory_bytes": _peak_bytes(forward)}


def gradient_growth(lengths):
    """|d loss / d log(parameter)| against T: the dam break's mean x of the fluid w.r.t.
    c0, the plate's mid-span deflection w.r.t. E (relative sensitivities)."""
    dam = jaxfsi.scenes.dam_break(dx=0.06, kernel="wendland")
    plate = jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland")
    cases = {
        "dam break (mean fluid x, c0)": (dam, "c0", lambda f, r: jnp.mean(f.fluid.x[:, 0])),
        "plate (mid-span deflection, E)": (plate, "solid.E", lambda f, r: r.solid.probes[-1, 0, 1]),
    }
    rows = []
    for label, (scene, name, quantity) in cases.items():
        for n in lengths:
            def loss(value, scene=scene, name=name, quantity=quantity, n=n):
                params = jaxfsi.params.replace(scene.params, name, value)
                return quantity(*jaxfsi.rollout(scene, params, n))

            x = jaxfsi.params.get(scene.params, name)
            value, slope = jax.jit(jax.value_and_grad(loss))(x)
            rows.append({"case": label, "n_steps": n, "t_s": n * scene.dt, "value": float(value),
                         "relative_sensitivity": float(jnp.abs(jnp.ravel(slope)[0] * jnp.ravel(x)[0]))})
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="T = 20 .. 200, 2 repeats")
    args = parser.parse_args()
    lengths, repeats = ([20, 50, 100, 200], 2) if args.quick else ([50, 100, 200, 500], 3)
    growth_lengths = [100, 200, 400] if args.quick else [250, 500, 1000, 2000]
    rows = []
    for name, (scene, record) in _scenes().items():
        for n in lengths:
            for checkpoint in (True, False):
                row = measure(name, scene, record, n, checkpoint, repeats)
                print(row, flush=True)
                rows.append(row)
    exponents = {}
    for name in _scenes():
        exponents[name] = {}
        for checkpoint in (True, False):
            sel = [r for r in rows if r["scene"] == name and r["checkpointed"] == checkpoint]
            T, memory = ([r[key] for r in sel] for key in ("n_steps", "peak_memory_bytes"))
            slope = np.polyfit(np.log(T), np.log(memory), 1)[0]
            exponents[name]["checkpointed" if checkpoint else "plain"] = float(slope)
    growth = gradient_growth(growth_lengths)
    result = {
        "benchmark": "gradient_cost",
        **_results.provenance(), "precision": "float64", "quick": args.quick,
        "rows": rows, "memory_exponent": {k: v["checkpointed"] for k, v in exponents.items()},
        "memory_exponent_without_checkpointing": {k: v["plain"] for k, v in exponents.items()},
        "gradient_growth": growth,
    }
    lines = [
        "# Gradient cost and memory against rollout length",
        "",
        f"{result['date']}, {result['machine']}, jax {result['jax_version']}, float64"
        + (" (--quick)" if args.quick else ""),
        "",
        "| scene | steps | checkpointed | forward [s] | value and grad [s] | ratio | peak memory [MB] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['n_steps']} | {'yes' if r['checkpointed'] else 'no'} | "
                     f"{r['forward_s']:.3g} | {r['grad_s']:.3g} | {r['ratio']:.2f} | "
                     f"{r['peak_memory_bytes'] / 1e6:.2f} |")
    lines += ["", "Memory ~ T^p (fit over the four lengths):", "",
              "| scene | p checkpointed | p plain |", "|---|---|---|"]
    lines += [f"| {k} | {v['checkpointed']:.2f} | {v['plain']:.2f} |" for k, v in exponents.items()]
    lines += ["", "Gradient size against rollout length (|d q / d log p|):", "",
              "| case | steps | t [s] | relative sensitivity |", "|---|---|---|---|"]
    lines += [f"| {g['case']} | {g['n_steps']} | {g['t_s']:.3g} | {g['relative_sensitivity']:.3g} |"
              for g in growth]
    lines += ["", "Peak memory: XLA's buffer assignment of the compiled value-and-grad (arguments + outputs "
              "+ temporaries), the CPU backend's `memory_analysis()`."]
    _results.save("gradient_cost", result, lines)
    _figure(rows, growth)
    print("\n".join(lines))


def _figure(rows, growth):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for name in dict.fromkeys(r["scene"] for r in rows):
        for checkpoint, style in ((True, "o-"), (False, "s--")):
            sel = [r for r in rows if r["scene"] == name and r["checkpointed"] == checkpoint]
            ax1.loglog([r["n_steps"] for r in sel], [r["peak_memory_bytes"] / 1e6 for r in sel], style,
                       label=f"{name}, {'checkpointed' if checkpoint else 'plain'}")
    ax1.set_xlabel("rollout length T [steps]")
    ax1.set_ylabel("peak memory of value-and-grad [MB]")
    ax1.legend(fontsize=7)
    for case in dict.fromkeys(g["case"] for g in growth):
        sel = [g for g in growth if g["case"] == case]
        ax2.semilogy([g["t_s"] for g in sel], [g["relative_sensitivity"] for g in sel], "o-", label=case)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("|d q / d log p|")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(_results.RESULTS / "gradient_cost.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
