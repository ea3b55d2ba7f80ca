"""The MJCF of a vehicle, built with ``mujoco.MjSpec`` from its ``QuadrotorParams`` (``models.vehicle``).

The model has what models/quadrotor.xml has, physics first: a free body "quadrotor" (joint "root") with the
vehicle's mass and principal inertia at its origin, one site per rotor at the rotor's position, and one
site motor per rotor with gear (0, 0, 1, 0, 0, -s_i d / b) and ctrlrange [0, b Omega_max^2]: ctrl is the
thrust T_i = b Omega_i^2 in N, MuJoCo applies it along the site's z axis and -s_i d Omega_i^2 about it
(Eq. 7's drag torque; models/quadrotor.xml derives the signs). RK4, contacts off, gravity -g z.

Visual elements (no mass, no collisions) follow the hand-written file, scaled to the vehicle's size: the
floor, light and skybox, a tracking camera named "track" (sims.output.render), a hub, two arms and four discs.
tests/test_vehicles.py compiles this model of the paper's file and models/quadrotor.xml and finds them equal.
"""

from __future__ import annotations

import math

import mujoco

from models.params import QuadrotorParams

__all__ = ["ROTOR_NAMES", "TIMESTEP", "vehicle_spec"]

#: Actuator and site names, in Eq. 7's order Omega_1..Omega_4 (as in models/quadrotor.xml).
ROTOR_NAMES: tuple[str, str, str, str] = ("rotor1", "rotor2", "rotor3", "rotor4")

#: s, the MuJoCo step: the paper's 0.01 s (models/quadrotor.xml says why).
TIMESTEP = 0.01

_PAPER_REACH = 0.04  # m, the paper's arm: the visual sizes and the camera of models/quadrotor.xml scale with it


def vehicle_spec(params: QuadrotorParams, *, timestep: float = TIMESTEP) -> mujoco.MjSpec:
    """An ``MjSpec`` of the vehicle ``params`` (compile with ``.compile()``)."""
    spec = mujoco.MjSpec()
    spec.modelname = "quadrotor_vehicle"
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = float(timestep)
    spec.option.gravity = [0.0, 0.0, -float(params.gravity)]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT

    positions = params.rotor_xyz
    reach = max(math.hypot(x, y) for x, y, _ in positions)
    scale = reach / _PAPER_REACH
    _visuals(spec, scale)

    body = spec.worldbody.add_body(name="quadrotor", pos=[0.0, 0.0, 0.0])
    body.add_freejoint(name="root")
    body.mass = float(params.mass)
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = [float(v) for v in params.inertia]
    body.explicitinertial = True
    grey = [0.2, 0.2, 0.2, 1.0]
    body.add_geom(name="hub", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012 * scale, 0.012 * scale, 0.004 * scale],
                  rgba=grey, contype=0, conaffinity=0, group=1)
    for i, (x, y, z) in enumerate(positions):
        body.add_geom(name=f"arm_{i + 1}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, x, y, z],
                      size=[0.002 * scale, 0.0, 0.0], rgba=[0.3, 0.3, 0.3, 1.0], contype=0, conaffinity=0, group=1)
        spin = params.rotor_spin_signs[i]
        body.add_geom(name=f"disc_{i + 1}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[x, y, z + 0.004 * scale],
                      size=[0.02 * scale, 0.0005 * scale, 0.0],
                      rgba=[0.2, 0.6, 1.0, 0.4] if spin > 0 else [1.0, 0.3, 0.3, 0.4],
                      contype=0, conaffinity=0, group=1)
    b, d = params.thrust_coefficient, params.drag_torque_coefficient
    ratio = d / b
    for name, (x, y, z), spin in zip(ROTOR_NAMES, positions, params.rotor_spin_signs):
        body.add_site(name=name, pos=[x, y, z], type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      size=[0.006 * scale, 0.002 * scale, 0.0], rgba=[0.9, 0.5, 0.1, 1.0])
        # A rotor spinning about +z (sign +1) pushes the body about -z: gear torque -d/b (Eq. 7).
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_SITE,
                          gear=[0.0, 0.0, 1.0, 0.0, 0.0, -spin * ratio],
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[0.0, params.thrust_max])
    return spec


def _visuals(spec: mujoco.MjSpec, scale: float) -> None:
    """The hand-written file's floor, light, skybox and tracking camera, the camera's offset scaled."""
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.quality.shadowsize = 2048
    spec.visual.map.znear = 0.05
    spec.visual.map.zfar = 500.0
    spec.add_texture(name="skybox", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.55, 0.7, 0.9], rgb2=[0.1, 0.15, 0.25],
                     width=512, height=3072)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.32, 0.36, 0.4], rgb2=[0.22, 0.26, 0.3], width=512, height=512,
                     mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.75, 0.75, 0.75])
    material = spec.add_material(name="grid", texrepeat=[1.0, 1.0], texuniform=True, reflectance=0.1)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    world = spec.worldbody
    world.add_light(name="sun", pos=[0.0, 0.0, 20.0], dir=[0.0, 0.0, -1.0], diffuse=[0.6, 0.6, 0.6],
                    castshadow=True, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0.0, 0.0, -0.05 * max(scale, 1.0)],
                   size=[0.0, 0.0, 0.05], material="grid", contype=0, conaffinity=0, group=1)
    world.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
                     pos=[0.0, -0.338 * scale, 0.123 * scale], fovy=45.0)
    camera = spec.camera("track")
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = [1.0, 0.0, 0.0, 0.0, 0.342, 0.940]
