"""
The physics-engine plant's robot and floor as an MJCF document (DESIGN 24.1, 24.2).

Pure text, no MuJoCo import: :func:`mujoco_params` builds :class:`MujocoParams` from the
validated ``plant.mujoco.*`` values, :func:`scene_mjcf` writes the model from them and the
plant's ``robot.*`` (paper Table 1) and ``max_effort``. The robot:

* a free chassis whose frame is the axle midpoint M at axle height, x forward, z up; its mass
  ``m_G`` at G, ``a`` ahead of M (and ``com_height`` above the axle), inertia ``I_G`` about
  the vertical and ``body_inertia`` about the forward and lateral axes;
* two sphere wheels of radius ``r`` on hinges about the lateral axis at ``y = -+b`` (right,
  left), mass ``m_W``, inertia ``I_W`` about the spin axis and ``I_D`` about the other two
  (a wheel's vertical and forward axes); a positive wheel speed drives forward;
* frictionless sphere casters at ``caster.x`` on the centre line, ``caster.clearance`` above
  the floor: by default the front one carries the body with the wheels (at 0.714 m the
  wheels carry 0.8 of the weight, the traction model's share, DESIGN 2.6) and the rear one
  only stops a tip backwards;
* torque motors on the wheel hinges, limited to ``+-max_effort``;
* a floor of friction tiles (:mod:`wmr_sim.friction_map`) whose top is ``z = 0``.

The contact friction and dimension are the tile's: the wheels carry none of their own
(friction 0, condim 1; MuJoCo takes the larger of the two geoms'), so a frictionless tile's
contact is normal-only; the casters take precedence with a frictionless contact.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Tuple

from wmr_sim.friction_map import friction_at, Patch, tiles
from wmr_sim.interfaces import WHEEL_JOINTS
from wmr_sim.paramspec import ConfigError, ParamSpec
from wmr_sim.robot import RobotParams

__all__ = ['MUJOCO_SPECS', 'MujocoParams', 'mujoco_params', 'scene_mjcf', 'check_inertia',
           'TILE_THICKNESS']

TILE_THICKNESS = 0.1          # [m] of the floor boxes below z = 0

MUJOCO_SPECS = (
    ParamSpec('timestep_s', 0.0025, 'MuJoCo time step; a lockstep period is a whole number of '
              'them [s]', 1e-5, 0.01),
    ParamSpec('integrator', 'implicitfast', 'MuJoCo integrator',
              choices=('Euler', 'implicitfast', 'implicit', 'RK4')),
    ParamSpec('gravity', 9.81, 'gravitational acceleration [m/s^2]', 0.0, 100.0),
    ParamSpec('floor.mu', 0.9, 'floor friction coefficient outside the patches', 0.0, 5.0),
    ParamSpec('floor.extent', [-20.0, 20.0, -20.0, 20.0],
              'floor rectangle [x_min, x_max, y_min, y_max] [m]', -1e4, 1e4, length=4),
    ParamSpec('patches.enabled', True, 'rectangular floor patches of their own friction'),
    ParamSpec('patches.rectangles', [1.0, 3.0, -1.0, 1.0, 0.03],
              'patches, 5 numbers each: x_min, x_max, y_min, y_max [m], mu; a later one covers '
              'an earlier one', -1e4, 1e4),
    ParamSpec('contact.time_constant_s', 0.005,
              'contact stiffness: the time constant of MuJoCo solref (>= 2 timestep_s) [s]',
              1e-5, 1.0),
    ParamSpec('contact.damping_ratio', 1.0, 'damping ratio of MuJoCo solref', 0.01, 10.0),
    ParamSpec('body_inertia', [2.5, 2.5],
              'chassis inertia about the forward and lateral axes through G [kg m^2] '
              '(robot.I_G is the vertical)', 1e-6, 1e4, length=2),
    ParamSpec('com_height', 0.0, 'height of G above the axle [m]', -1.0, 10.0),
    ParamSpec('caster.radius', 0.05, 'radius of the frictionless sphere casters [m]', 1e-3, 1.0),
    ParamSpec('caster.x', [0.714, -0.3],
              'caster positions ahead of M on the centre line [front m, rear m]', -10.0, 10.0,
              length=2),
    ParamSpec('caster.clearance', [0.0, 0.005],
              'height of each caster above the floor at rest [front m, rear m]: the robot '
              'stands on the wheels and the front caster; the rear one stops a tip backwards',
              0.0, 1.0, length=2),
)


@dataclass(frozen=True)
class MujocoParams:
    """
    What the MJCF needs besides ``robot.*``: validated ``plant.mujoco.*`` (see MUJOCO_SPECS).

    Lengths in metres, times in seconds, inertias in kg m^2.
    """

    timestep_s: float = 0.0025
    integrator: str = 'implicitfast'
    gravity: float = 9.81
    floor_mu: float = 0.9
    floor_extent: Tuple[float, float, float, float] = (-20.0, 20.0, -20.0, 20.0)
    patches: Tuple[Patch, ...] = (Patch(1.0, 3.0, -1.0, 1.0, 0.03),)
    contact_time_constant_s: float = 0.005
    contact_damping_ratio: float = 1.0
    body_inertia: Tuple[float, float] = (2.5, 2.5)
    com_height: float = 0.0
    caster_radius: float = 0.05
    caster_x: Tuple[float, float] = (0.714, -0.3)
    caster_clearance: Tuple[float, float] = (0.0, 0.005)

    def friction_at(self, x: float, y: float) -> float:
        """Friction coefficient of the floor at ``(x, y)`` [m]."""
        return friction_at(x, y, self.floor_mu, self.patches)


def mujoco_params(v: Mapping[str, Any], prefix: str = 'mujoco') -> MujocoParams:
    """
    Build :class:`MujocoParams` from validated values ``{prefix}.*``.

    Raises
    ------
    ConfigError
        Naming the key (``plant.mujoco...``): a patch list that is not 5 numbers per patch,
        a patch with ``min >= max`` or a negative mu, a floor extent with ``min >= max``, a
        contact time constant under two time steps, casters that do not straddle G.

    """
    def key(name):
        return v[f'{prefix}.{name}']

    where = f'plant.{prefix}'
    ext = key('floor.extent')
    if not (ext[0] < ext[1] and ext[2] < ext[3]):
        raise ConfigError(f'{where}.floor.extent: needs x_min < x_max and y_min < y_max, '
                          f'got {list(ext)}')
    patches: Tuple[Patch, ...] = ()
    if key('patches.enabled'):
        flat = key('patches.rectangles')
        if not flat or len(flat) % 5:
            raise ConfigError(f'{where}.patches.rectangles: expected 5 numbers per patch '
                              f'(x_min, x_max, y_min, y_max, mu), got {len(flat)}')
        patches = tuple(Patch(*flat[i:i + 5]) for i in range(0, len(flat), 5))
        for i, p in enumerate(patches):
            if not (p.x_min < p.x_max and p.y_min < p.y_max) or not 0.0 <= p.mu <= 5.0:
                raise ConfigError(f'{where}.patches.rectangles: patch {i} needs x_min < x_max, '
                                  f'y_min < y_max and 0 <= mu <= 5, got {list(p)}')
    h = key('timestep_s')
    tc = key('contact.time_constant_s')
    if tc < 2.0 * h:
        raise ConfigError(f'{where}.contact.time_constant_s: {tc:g} s is under two time steps '
                          f'(2 x {h:g} s): MuJoCo would stiffen it; raise it or lower '
                          f'{prefix}.timestep_s')
    front, rear = key('caster.x')
    return MujocoParams(
        timestep_s=h, integrator=key('integrator'), gravity=key('gravity'),
        floor_mu=key('floor.mu'), floor_extent=tuple(ext), patches=patches,
        contact_time_constant_s=tc, contact_damping_ratio=key('contact.damping_ratio'),
        body_inertia=tuple(key('body_inertia')), com_height=key('com_height'),
        caster_radius=key('caster.radius'), caster_x=(front, rear),
        caster_clearance=tuple(key('caster.clearance')))


def check_inertia(robot: RobotParams, mp: MujocoParams) -> None:
    """
    Refuse inertias MuJoCo would refuse, naming the keys (DESIGN 24.1).

    A rigid body's principal moments satisfy ``A + B >= C`` for every ordering; MuJoCo
    refuses any other. The wheel's are ``(I_D, I_W, I_D)``, the chassis's
    ``(body_inertia[0], body_inertia[1], I_G)``.

    Raises
    ------
    ConfigError
        Naming the plant's keys.

    """
    def bad(a, b, c):
        return a + b < c or a + c < b or b + c < a

    if bad(robot.I_D, robot.I_W, robot.I_D):
        raise ConfigError(
            f'plant.robot.I_D: the wheel inertia (I_D, I_W, I_D) = ({robot.I_D:g}, '
            f'{robot.I_W:g}, {robot.I_D:g}) kg m^2 is not that of a rigid body (needs '
            '2 I_D >= I_W; a thin disk has 2 I_D = I_W): MuJoCo refuses it')
    ix, iy = mp.body_inertia
    if bad(ix, iy, robot.I_G):
        raise ConfigError(
            f'plant.mujoco.body_inertia: the chassis inertia ({ix:g}, {iy:g}, I_G = '
            f'{robot.I_G:g}) kg m^2 is not that of a rigid body (each moment at most the sum '
            'of the other two; robot.I_G is the vertical): MuJoCo refuses it')


def _f(x: float) -> str:
    return repr(float(x))


def scene_mjcf(robot: RobotParams, mp: MujocoParams, max_effort: float) -> str:
    """
    Return the MJCF text of the robot on its floor; see the module docstring.

    The chassis starts at the origin; the plant places it (``initial_pose``). Raises
    :class:`ConfigError` for inertias MuJoCo refuses (:func:`check_inertia`) and for casters
    that cannot carry the body (the front one must be ahead of G, the rear one behind M).
    """
    check_inertia(robot, mp)
    front, rear = mp.caster_x
    if not (front > robot.a and rear < 0.0):
        raise ConfigError(f'plant.mujoco.caster.x: the front caster must be ahead of G '
                          f'(> robot.a = {robot.a:g} m) and the rear one behind M (< 0), got '
                          f'[{front:g}, {rear:g}]')
    r, b, rc, t = robot.r, robot.b, mp.caster_radius, TILE_THICKNESS
    solref = f'{_f(mp.contact_time_constant_s)} {_f(mp.contact_damping_ratio)}'
    floor = []
    for i, tile in enumerate(tiles(mp.floor_extent, mp.floor_mu, mp.patches)):
        cx, cy = 0.5 * (tile.x_min + tile.x_max), 0.5 * (tile.y_min + tile.y_max)
        sx, sy = 0.5 * (tile.x_max - tile.x_min), 0.5 * (tile.y_max - tile.y_min)
        # A frictionless tile: a normal-only contact (MuJoCo's least friction is not zero).
        condim = 3 if tile.mu > 0.0 else 1
        floor.append(f'    <geom name="tile_{i}" type="box" pos="{_f(cx)} {_f(cy)} {_f(-t / 2)}" '
                     f'size="{_f(sx)} {_f(sy)} {_f(t / 2)}" friction="{_f(tile.mu)} 0 0" '
                     f'condim="{condim}" solref="{solref}"/>')
    wheels = []
    for (name, joint), side in zip((('right', WHEEL_JOINTS[0]), ('left', WHEEL_JOINTS[1])),
                                   (-1.0, 1.0)):
        wheels.append(f"""      <body name="{name}_wheel" pos="0 {_f(side * b)} 0">
        <joint name="{joint}" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="{_f(max(robot.m_W, 1e-9))}" diaginertia="{_f(robot.I_D)} {_f(robot.I_W)} {_f(robot.I_D)}"/>
        <geom name="{name}_wheel" type="sphere" size="{_f(r)}" friction="0 0 0" condim="1" solref="{solref}"/>
      </body>""")   # noqa: E501 - one MJCF element per line
    casters = [f'      <geom name="caster_{n}" type="sphere" size="{_f(rc)}" '
               f'pos="{_f(x)} 0 {_f(rc - r + up)}" friction="0 0 0" condim="1" priority="1" '
               f'solref="{solref}"/>'
               for n, x, up in zip(('front', 'rear'), (front, rear), mp.caster_clearance)]
    ix, iy = mp.body_inertia
    nl = '\n'
    return f"""<mujoco model="wmr">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(mp.timestep_s)}" integrator="{mp.integrator}" cone="elliptic" gravity="0 0 {_f(-mp.gravity)}"/>
  <worldbody>
{nl.join(floor)}
    <body name="chassis" pos="0 0 {_f(r)}">
      <freejoint name="base"/>
      <inertial pos="{_f(robot.a)} 0 {_f(mp.com_height)}" mass="{_f(robot.m_G)}" diaginertia="{_f(ix)} {_f(iy)} {_f(robot.I_G)}"/>
{nl.join(casters)}
{nl.join(wheels)}
    </body>
  </worldbody>
  <actuator>
    <motor name="right_motor" joint="{WHEEL_JOINTS[0]}" ctrlrange="{_f(-max_effort)} {_f(max_effort)}"/>
    <motor name="left_motor" joint="{WHEEL_JOINTS[1]}" ctrlrange="{_f(-max_effort)} {_f(max_effort)}"/>
  </actuator>
</mujoco>
"""   # noqa: E501
