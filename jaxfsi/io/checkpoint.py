"""Restart: a run's state written every so often (``--checkpoint-every T``) so that
``jaxfsi resume OUT`` (:func:`jaxfsi.resume`) continues it, ending bitwise where the run
uninterrupted ends.

``OUT/checkpoint/`` holds the state and the parameters (equinox's tree serialisation,
read back into the run's own structure), what the host kept for the summary (the frames
the metrics read and the per-chunk records, pickled numpy) and ``meta.json`` (the step,
the chunks done, the files written so far and the run's record). A new checkpoint is
written beside the last one and swapped in whole."""

import json
import pickle
import shutil
from pathlib import Path
from typing import NamedTuple

import equinox as eqx

FOLDER = "checkpoint"


class Checkpoint(NamedTuple):
    """A run's checkpoint read back: its state, params, the host's frames and records,
    the chunks and steps done, and ``meta`` (``meta.json``)."""

    state: object
    params: object
    frames: object
    records: list
    chunks_done: int
    steps_done: int
    meta: dict


def write(out, state, params, frames, records, *, chunks_done: int, steps_done: int, meta: dict) -> None:
    """Write the checkpoint after ``chunks_done`` chunks (``steps_done`` steps)."""
    out = Path(out)
    new, old, current = out / (FOLDER + ".new"), out / (FOLDER + ".old"), out / FOLDER
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir(parents=True)
    eqx.tree_serialise_leaves(new / "state.eqx", state)
    eqx.tree_serialise_leaves(new / "params.eqx", params)
    with open(new / "host.pkl", "wb") as f:
        host = {"fluid": frames.fluid, "solid": frames.solid, "crack": frames.crack, "records": records}
        pickle.dump(host, f)
    info = {**meta, "chunks_done": chunks_done, "steps_done": steps_done}
    (new / "meta.json").write_text(json.dumps(info, indent=2, allow_nan=False))
    shutil.rmtree(old, ignore_errors=True)
    if current.exists():
        current.rename(old)
    new.rename(current)
    shutil.rmtree(old, ignore_errors=True)


def meta(out) -> dict:
    """``meta.json`` of the run's last checkpoint (what rebuilds its scene)."""
    folder = _folder(out)
    return json.loads((folder / "meta.json").read_text())


def _folder(out) -> Path:
    out = Path(out)
    for name in (FOLDER, FOLDER + ".old"):  # .old: a swap cut short
        if (out / name / "meta.json").exists():
            return out / name
    raise FileNotFoundError(f"{out} holds no checkpoint (run with --checkpoint-every T to write them)")


def read(out, state_like, params_like, frames) -> Checkpoint:
    """The last checkpoint in ``out``, its state and params read into the structures
    ``state_like`` and ``params_like`` (the run's initial state and parameters); the host's
    frames put back into ``frames`` (:class:`jaxfsi.summary.Frames`)."""
    folder = _folder(out)
    info = json.loads((folder / "meta.json").read_text())
    state = eqx.tree_deserialise_leaves(folder / "state.eqx", state_like)
    params = eqx.tree_deserialise_leaves(folder / "params.eqx", params_like)
    with open(folder / "host.pkl", "rb") as f:
        host = pickle.load(f)
    frames.fluid, frames.solid, frames.crack = host["fluid"], host["solid"], host["crack"]
    return Checkpoint(state, params, frames, host["records"], info["chunks_done"], info["steps_done"], info)
