"""A block cut free by a crack falls away in water (water entering an
opening crack).

A block hangs in a tank of water from a rigid support along its top edge; a crack right
through it cuts its lower part free, which falls (steel: heavy enough to fall although
its top face is dry while the crack is closed, rho_s t > rho_w d at its bottom's depth
d). Once the crack is open wider than the particle spacing its faces carry virtual
particles (:func:`jaxfsi.coupling.with_crack_faces`) and the water runs into the gap.
"""

import math

import numpy as np

from ..nmm import cover as nmm_cover
from ..nmm import dynamics, elastic, fracturing
from ..nmm import scene as nmm_scene
from ..nmm.model import SolidModel
from ..options import InterfaceOptions, SPHOptions
from ..params import Params
from ..scene import make_scene, make_solid_scene, rectangle
from ..sph.walls import VirtualParticles

#: the tank (width, water depth, walls' top), the block (x0, x1, y0, y1) and its crack's height [m]
TANK = (0.8, 0.8, 0.9)
BLOCK = (0.24, 0.54, 0.4, 0.7)
CRACK = 0.55
#: the block's probes, on the falling part's middle line: its centre, and 5 cm in from each side [m]
PROBES = {"block": 0.39, "block_left": 0.29, "block_right": 0.49}


def hanging_block(dx=0.02, *, t_end=0.25, rho_s=7800.0, E=1e9, nu=0.3, rho_w=1000.0, g=9.81, c0=None,
                  alpha=0.05, crack_faces=True):
    """The tank ``TANK`` of water (spacing ``dx`` [m], 0.02 / k, Wendland C2, delta-SPH, the paper's
    virtual particles, eq. 9 as printed, eq. 10 loads, c0 default 10 sqrt(g depth)) with the
    block ``BLOCK`` (E [Pa], nu, rho_s [kg/m^3]; plane strain, constant covers of 0.1 m
    with the crack mid-cell) held along its top, a crack across it at ``CRACK`` (strong:
    it does not grow), its faces passing through each other (no contact: they only part);
    Newmark gamma 0.6 at the fluid's dt to ``t_end`` [s]. ``crack_faces``: the crack's
    faces get virtual particles where it opens wider than dx (False: the water is kept
    out of the crack by nothing). Probes ``PROBES`` (their translation and the block's
    rotation)."""
    if not (dx > 0 and abs(0.02 / dx - round(0.02 / dx)) < 1e-9):
        raise ValueError(f"dx must be 0.02 m over a whole number (the tank's and the block's edges on the "
                         f"lattice's cell edges), got {dx}")
    width, depth, top = TANK
    x0, x1, y0, y1 = BLOCK
    mesh = nmm_cover.structured_mesh((x0, y0), (x1, y1), 0.1, origin=(x0, y0))
    body = nmm_cover.build_cover(mesh, rectangle(x0, y0, x1, y1))
    material = elastic.Material(E=E, nu=nu, rho=rho_s, gravity=(0.0, -g), t0=1e15, cohesion=1e15, phi=0.5)
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (x0, y1), (x1, y1))] = True
    solid = make_solid_scene(
        "hanging-block", cover=body, model=SolidModel(order=0, plane="strain"), material=material,
        fixed=fixed, probes=[(name, (x, 0.5 * (y0 + CRACK))) for name, x in PROBES.items()],
        scheme=dynamics.dissipative(0.6),
        cracks=[np.array([[x0 - 0.05, CRACK], [x1 + 0.05, CRACK]])],
        growth_rule=fracturing.GrowthRule(0.15, 0.4, 1e-9), spare_elements=8, spare_patches=12)
    fluid = [rectangle(0, 0, width, y0), rectangle(0, y0, x0, y1), rectangle(x1, y0, width, y1),
             rectangle(0, y1, width, depth)]
    c0 = 10.0 * math.sqrt(g * depth) if c0 is None else c0
    return make_scene(
        "hanging-block", dx=dx, fluid=fluid, walls=[np.array([[0, top], [0, 0], [width, 0], [width, top]])],
        lower=(-0.1, -0.1), upper=(width + 0.1, top + 0.1),
        params=Params(rho0=rho_w, c0=c0, alpha=alpha, gravity=(0.0, -g)),
        initial_pressure=lambda x: rho_w * g * (depth - x[:, 1]), v_ref=math.sqrt(2.0 * g * depth),
        t_end=t_end,
        sph=SPHOptions("wendland", wall_model=VirtualParticles(hydrostatic=False)),
        solid=solid, wetted=[np.array([[x0, y0], [x0, y1], [x1, y1], [x1, y0], [x0, y0]])],
        interface=InterfaceOptions("pressure", crack_faces=crack_faces),
        info={"dx": dx, "rho_s": rho_s, "crack_faces": crack_faces})
