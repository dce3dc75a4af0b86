"""
The robot simulated by the MuJoCo physics engine: slip from contact friction (DESIGN 24).

:class:`MujocoPlant` has :class:`wmr_sim.plant.Plant`'s contract (the attributes and methods
the plant node and the offline closed loop use), so either one takes the other's place:
the state it reports is the 7-tuple ``(x, y, psi, phi_R, phi_L, w_R, w_L)`` of the
analytic plant, and :meth:`MujocoPlant.evaluate` returns the same
:class:`wmr_sim.model.PlantEval` of the true twist, accelerations, slip velocities and
disturbance torques. Underneath, the engine integrates its full state (the chassis' six
degrees of freedom and the two wheel hinges) with the scene of :mod:`wmr_sim.mujoco_scene`.

Time: a lockstep period is ``n`` engine steps of ``period / n`` (``n`` the least with a step
no longer than ``mujoco.timestep_s``), so steps land exactly on ``k period``. A real-time
interval runs the whole engine steps that fit into the accumulated time. The torque is held
over each step; the disturbance torque ``tau_d(t)`` (DESIGN 2.4) acts on the wheel hinges at
each engine step's midpoint, from the moment the plant is armed (DESIGN 8.4).

The slip velocities are defined as in the analytic model: the ground speed of wheel i's
centre along the heading is ``r w_i + delta_dot_i``; ``eta_dot`` is M's lateral speed.
"""
from __future__ import annotations

import math
from typing import Dict, Optional, Sequence, Tuple

import mujoco
import numpy as np

from wmr_sim.disturbance import disturbance_torque, DisturbanceParams
from wmr_sim.geometry import yaw_of_quaternion
from wmr_sim.model import PlantEval, PlantParams
from wmr_sim.mujoco_scene import MujocoParams, scene_mjcf
from wmr_sim.paramspec import ConfigError
from wmr_sim.plant_config import PlantConfig

__all__ = ['MujocoPlant', 'build_model', 'SETTLE_S']

SETTLE_S = 0.3          # [s] the robot settles on its contacts (at rest) before t = 0
_NO_DISTURBANCE = DisturbanceParams()
# The engine's warnings that reset its data (autoreset): the run is lost.
_W = mujoco.mjtWarning
_RESETS = (int(_W.mjWARN_BADQACC), int(_W.mjWARN_BADQPOS), int(_W.mjWARN_BADQVEL))
_ACC_STAGE = int(mujoco.mjtStage.mjSTAGE_VEL)    # mj_forwardSkip: redo from the forces on


def build_model(cfg: PlantConfig) -> mujoco.MjModel:
    """
    Compile the plant's scene (:func:`wmr_sim.mujoco_scene.scene_mjcf`).

    Raises
    ------
    ConfigError
        For parameters the scene or MuJoCo refuses (naming the key where it can).

    """
    xml = scene_mjcf(cfg.params.robot, cfg.mujoco, cfg.max_effort)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:       # MuJoCo's compiler error
        raise ConfigError(f'plant.mujoco: MuJoCo refused the model: {exc}') from exc


class MujocoPlant:
    """
    The MuJoCo robot at time ``t`` [s]; see the module docstring.

    Parameters
    ----------
    cfg : PlantConfig
        Robot, friction map (``cfg.mujoco``), disturbance, actuator limit, initial pose.
    period : float
        Lockstep control period [s] of :meth:`step`.

    Attributes
    ----------
    state : tuple of 7 floats
        ``(x, y, psi, phi_R, phi_L, w_R, w_L)`` of M and the wheels.
    armed, armed_at, halted, k, t, tau
        As :class:`wmr_sim.plant.Plant`.

    """

    def __init__(self, cfg: PlantConfig, period: float) -> None:
        self.cfg = cfg
        self.params: PlantParams = cfg.params
        self.period = period
        mp: MujocoParams = cfg.mujoco
        self.substeps = max(1, math.ceil(period / mp.timestep_s - 1e-9))
        self.mj_model = build_model(cfg)
        self.mj_model.opt.timestep = period / self.substeps
        self.h = self.mj_model.opt.timestep
        self.mj_data = mujoco.MjData(self.mj_model)
        self._rk4 = self.mj_model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        rb = cfg.params.robot
        self._r, self._b = rb.r, rb.b
        self.k = 0
        self.t = 0.0
        self._engine_steps = 0          # engine steps since t = 0
        self.tau: Tuple[float, float] = (0.0, 0.0)
        self.halted = False
        self.halt_reason = ''
        self.armed = False
        self.armed_at: Optional[float] = None
        self._place(cfg)
        self.state = self._read_state()
        self._eval_key = None
        self._eval: Optional[PlantEval] = None
        self._kin: Tuple[float, ...] = ()      # the torque-free part of the last evaluation

    # -- set-up -----------------------------------------------------------------------------
    def _place(self, cfg: PlantConfig) -> None:
        """
        Settle at rest at ``initial_pose`` on the contacts, then give M its twist.

        Raises ConfigError (naming ``plant.initial_pose``) for a start whose robot does not
        stand on the floor: M, both wheels and the front caster inside ``floor.extent``.
        """
        m, d = self.mj_model, self.mj_data
        x, y, psi = cfg.initial_pose
        c, s = math.cos(psi), math.sin(psi)
        x0, x1, y0, y1 = cfg.mujoco.floor_extent
        xf = cfg.mujoco.caster_x[0]
        feet = ((x, y), (x + s * self._b, y - c * self._b), (x - s * self._b, y + c * self._b),
                (x + c * xf, y + s * xf))
        if not all(x0 <= fx <= x1 and y0 <= fy <= y1 for fx, fy in feet):
            raise ConfigError(f'plant.initial_pose: [{x:g}, {y:g}, {psi:g}] puts the robot off '
                              f'the MuJoCo floor plant.mujoco.floor.extent = '
                              f'{list(cfg.mujoco.floor_extent)}')
        cw, sw = math.cos(0.5 * psi), math.sin(0.5 * psi)
        d.qpos[0:7] = (x, y, d.qpos[2], cw, 0.0, 0.0, sw)
        mujoco.mj_forward(m, d)
        for _ in range(int(round(SETTLE_S / self.h))):
            mujoco.mj_step(m, d)
        # Keep the settled height and attitude (roll and pitch about zero, yaw psi), not the
        # micrometres it crept.
        d.qpos[0:2] = (x, y)
        d.qpos[7:9] = 0.0
        chi, omega = cfg.initial_velocity
        d.qvel[:] = 0.0
        d.qvel[0:2] = (chi * math.cos(psi), chi * math.sin(psi))
        d.qvel[5] = omega
        d.qvel[6:8] = ((chi + self._b * omega) / self._r, (chi - self._b * omega) / self._r)
        d.time = 0.0
        d.qfrc_applied[:] = 0.0
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)

    # -- Plant's contract -------------------------------------------------------------------
    def arm(self) -> bool:
        """Switch the disturbance torque on from the current time; True the first time."""
        if self.armed:
            return False
        self.armed = True
        self.armed_at = self.t
        self._eval_key = None
        return True

    def step(self, tau: Sequence[float]) -> bool:
        """
        Integrate one period from ``t_k`` with ``tau`` [N m] held; ``t`` becomes ``(k+1) period``.

        Returns False (and halts, keeping the last good state) for a non-finite torque, when
        the engine's state goes non-finite or the robot leaves the floor.
        """
        self.tau = (float(tau[0]), float(tau[1]))
        ok = self._run(self.substeps)
        self.k += 1
        self.t = self.k * self.period
        return ok

    def advance(self, tau: Sequence[float], dt: float) -> bool:
        """Integrate ``dt`` [s] with ``tau`` held: the whole engine steps that fit (real time)."""
        self.tau = (float(tau[0]), float(tau[1]))
        target = int(math.floor((self.t + dt) / self.h + 1e-9))
        if not self._run(target - self._engine_steps):
            return False
        self.t += dt
        return True

    def evaluate(self, tau: Optional[Sequence[float]] = None) -> PlantEval:
        """
        Evaluate the robot at its current state under ``tau`` (default: the applied torque).

        The accelerations are the engine's forward dynamics there, contacts included. Its
        data holds them until the next step, which computes its own from the state (a step
        depends on the state, the torque it is given and the last step's accelerations, the
        solver's warm start; an evaluation changes none of these). A second torque at the
        same state recomputes the acceleration stage only.
        """
        if self.halted and self._eval is not None:
            return self._eval       # the engine's data is lost: the last good truth
        tau = self.tau if tau is None else (float(tau[0]), float(tau[1]))
        key = (self._engine_steps, tau, self.armed)
        if key == self._eval_key:
            return self._eval
        m, d = self.mj_model, self.mj_data
        d.ctrl[0], d.ctrl[1] = tau
        tdR, tdL = self._disturbance(d.time)
        d.qfrc_applied[6], d.qfrc_applied[7] = -tdR, -tdL
        same_state = self._eval_key is not None and self._eval_key[0] == self._engine_steps
        if same_state:
            mujoco.mj_forwardSkip(m, d, _ACC_STAGE, 0)   # positions, velocities as they were
        else:
            mujoco.mj_forward(m, d)
        self._eval = self._evaluation(d, tdR, tdL, same_state)
        self._eval_key = key
        return self._eval

    def contact_normal_forces(self) -> Dict[str, float]:
        """
        Return the normal force [N] each geom gets from its contacts now, by geom name.

        At the current state under the applied torque (a forward pass, no side effect on the
        run). The robot's geoms are ``right_wheel``, ``left_wheel``, ``caster_front`` and
        ``caster_rear`` (DESIGN 24.1); a geom without contact is absent.
        """
        self.evaluate()
        m, d = self.mj_model, self.mj_data
        out: Dict[str, float] = {}
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, f6)
            for g in (c.geom1, c.geom2):
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
                if name and not name.startswith('tile_'):
                    out[name] = out.get(name, 0.0) + float(f6[0])
        return out

    # -- internals ----------------------------------------------------------------------------
    def _disturbance(self, t: float) -> Tuple[float, float]:
        return disturbance_torque(t, self.params.disturbance if self.armed else _NO_DISTURBANCE)

    def _run(self, n: int) -> bool:
        if self.halted:
            return False
        if not all(map(math.isfinite, self.tau)):
            # MuJoCo would not fail: it zeroes a NaN control (a warning) and clamps an
            # infinite one to ctrlrange. The analytic plant's state goes non-finite: halt.
            self.halted, self.halt_reason = True, f'the torque {list(self.tau)} is non-finite'
            return False
        m, d = self.mj_model, self.mj_data
        d.ctrl[0], d.ctrl[1] = self.tau
        frc, h, step = d.qfrc_applied, self.h, mujoco.mj_step
        dist = self.params.disturbance
        # An evaluation at this state left its position and velocity stages in the data
        # (evaluate): the first step then needs only the rest of it (mj_step2, the same result).
        # Not with RK4: MuJoCo's mj_step2 integrates that one with Euler.
        staged = (n > 0 and self._eval_key is not None and not self._rk4
                  and self._eval_key[0] == self._engine_steps)
        if self.armed and dist != _NO_DISTURBANCE:
            t = d.time + 0.5 * h
            for i in range(n):
                tdR, tdL = disturbance_torque(t, dist)
                frc[6], frc[7] = -tdR, -tdL
                if i == 0 and staged:
                    mujoco.mj_step2(m, d)
                else:
                    step(m, d)
                t += h
        else:
            frc[6] = frc[7] = 0.0
            if staged:
                mujoco.mj_step2(m, d)
                n -= 1
                self._engine_steps += 1
            if n > 0:
                step(m, d, n)
        self._engine_steps += n
        state = self._read_state()
        reason = ('the state went non-finite' if not math.isfinite(sum(state))
                  else 'the engine found the state unstable and reset it'
                  if any(d.warning[w].number for w in _RESETS) else
                  'the robot fell off the floor (plant.mujoco.floor.extent)'
                  if d.qpos[2] < 0.5 * self._r else '')
        if reason:      # the engine's data is lost; the plant keeps its last good state
            self.halted, self.halt_reason = True, reason
            return False
        self.state = state
        return True

    def _read_state(self) -> Tuple[float, ...]:
        q, v = self.mj_data.qpos.tolist(), self.mj_data.qvel.tolist()
        return (q[0], q[1], yaw_of_quaternion(q[4], q[5], q[6], q[3]), q[7], q[8], v[6], v[7])

    def _evaluation(self, d, tdR: float, tdL: float, same_state: bool) -> PlantEval:
        """Return the truth of the forward dynamics in ``d`` (DESIGN 24.3)."""
        if same_state:      # only the accelerations depend on the torque
            c, s, r31, r32, r33, chi, eta_dot, omega, vx, vy, w_R, w_L, ddR, ddL = self._kin
        else:
            q, v = d.qpos.tolist(), d.qvel.tolist()
            qw, qx, qy, qz = q[3], q[4], q[5], q[6]
            psi = yaw_of_quaternion(qx, qy, qz, qw)
            c, s = math.cos(psi), math.sin(psi)
            # World-vertical components of the body-frame angular velocity and acceleration.
            r31, r32, r33 = (2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx),
                             1.0 - 2.0 * (qx * qx + qy * qy))
            omega = r31 * v[3] + r32 * v[4] + r33 * v[5]
            vx, vy, w_R, w_L = v[0], v[1], v[6], v[7]
            chi = c * vx + s * vy
            eta_dot = -s * vx + c * vy
            ddR = chi + self._b * omega - self._r * w_R
            ddL = chi - self._b * omega - self._r * w_L
            self._kin = (c, s, r31, r32, r33, chi, eta_dot, omega, vx, vy, w_R, w_L, ddR, ddL)
        a = d.qacc.tolist()
        ax, ay = a[0], a[1]
        return PlantEval((vx, vy, omega, w_R, w_L, a[6], a[7]), ddR, ddL, eta_dot, chi, omega,
                         c * ax + s * ay + omega * eta_dot, r31 * a[3] + r32 * a[4] + r33 * a[5],
                         -s * ax + c * ay - omega * chi, tdR, tdL)
