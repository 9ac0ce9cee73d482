"""Linear analysis of the coupled twin at one instant of a run: its modes.

A hydraulic engineer asks of a design "which oscillation is that, how damped is it, and what
takes part in it?". This module answers with the eigenvalues of the coupled machine and
circuit, linearised at a state the run reached (frozen-time linearisation, as system-simulation
packages do at a chosen time of a transient run).

State of the linear model, ``w = (theta, theta_dot, x)``:

- ``theta`` - the independent joint angles (swing, boom, arm, bucket), rad; the passive joints
  of the bucket linkage follow from the loop closure (:meth:`Machine.project`), so the model has
  no constraint-drift modes of the Baumgarte stabilisation;
- ``theta_dot`` - their rates, rad/s;
- ``x`` - every state of the circuit (pressures Pa, spool positions m, swash angle rad, ...).

Equations, with the pilot pressures, the shaft speed and the soil force frozen at their values
in the run (open loop: the operator's correction and the engine's governor are not in it; the
soil force turns with the swing and carries no stiffness or damping of the soil)::

    d theta/dt     = theta_dot
    d theta_dot/dt = a(theta, theta_dot, F(x, L, L_dot))     constrained dynamics (Pinocchio)
    dx/dt          = f(x, u(L, L_dot))                       the circuit (CasADi)

with cylinder lengths and speeds ``L(theta)``, ``L_dot(theta, theta_dot)``. The circuit's own
derivatives (``A``, ``B``, ``C``) are CasADi's exact ones
(:meth:`Circuit.linearisation`); the mechanics' are central differences in the 8 mechanical
coordinates, and ``d a/dF`` is exact from one difference because ``a`` is linear in the
cylinder forces.

A mode is an eigenvalue ``lambda`` of the Jacobian: natural frequency ``|lambda| / 2 pi``,
damping ratio ``-Re(lambda) / |lambda|`` (an oscillation when ``Im(lambda) != 0``), time
constant ``-1 / Re(lambda)`` for a real one. Which states take part is told by the
participation factors ``p_ki = |l_ki r_ki| / sum_i |l_ki r_ki|`` (right eigenvector ``r_k``,
left ``l_k``; Perez-Arriaga, Verghese & Schweppe 1982): they do not depend on the units or
scaling of the states.

Read the modes as those of the frozen-time model. Away from rest a state in transit has a
Jacobian of its own making: a chamber whose pressure rises at dp/dt has the diagonal term
(beta'(p) / beta) dp/dt, positive while its bulk modulus grows with pressure (entrained air),
and it shows as a growing real mode without the machine being unstable. An oscillatory
mode with negative damping is a better sign of a self-excited oscillation, to be checked in
the run.

The twin's own soil works in the working plane and turns its force with the swing
(twin.cosim._soil_force); the linear model turns the frozen soil force with the swing too, so
that a swing perturbation does not meet the spring r F_x that a world-fixed force would make.

The frequency response from an input that can be varied (a pilot pressure, the shaft speed)
to a circuit output or a state is ``H(j w) = C (j w I - A)^-1 B + D``
(:meth:`LinearModel.frequency_response`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: central-difference steps of the mechanical coordinates (rad, rad/s): 1e-6 of a joint's
#: range keeps the truncation error (h^2) and round-off (eps/h) both below 1e-8 relative
THETA_STEP_RAD = 1e-6
RATE_STEP_RAD_S = 1e-6
#: eigenvalues smaller than this (1/s; a time constant of 11.6 days) are integrators: the
#: swing angle with nothing acting on it comes out as +-1e-14 1/s, its sign round-off
NEUTRAL_RATE_1_S = 1e-6


@dataclass(frozen=True)
class LinearModel:
    """``dw/dt ~ A dw + B du``, ``dy ~ C dw + D du`` at time ``t_s`` of a run.

    ``state_names`` name the entries of w, ``input_names`` the inputs that can be varied
    (the pilots and the shaft speed), ``output_names`` the circuit's outputs (SI units, as
    :attr:`twin.hydraulics.circuit.Circuit.output_names`). B, C and D are empty for a model
    built from A alone."""

    a: np.ndarray
    state_names: tuple[str, ...]
    t_s: float
    w0: np.ndarray
    b: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    input_names: tuple[str, ...] = ()
    c: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    d: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    output_names: tuple[str, ...] = ()

    def frequency_response(self, input_name: str, output_name: str,
                           freqs_hz: Sequence[float]) -> np.ndarray:
        """Complex gain ``dy/du`` (SI units of the output per SI unit of the input) at each
        frequency: ``H(j w) = C (j w I - A)^-1 B + D``. The output is a circuit output or a
        state of the model; KeyError names an unknown input or output."""
        j = _index(self.input_names, input_name, "input")
        if output_name in self.output_names:
            i = self.output_names.index(output_name)
            c_row, d_ij = self.c[i], self.d[i, j]
        else:
            c_row = np.zeros(len(self.state_names))
            c_row[_index(self.state_names, output_name, "output")] = 1.0
            d_ij = 0.0
        eye = np.eye(self.a.shape[0])
        return np.array([c_row @ np.linalg.solve(2j * math.pi * f * eye - self.a, self.b[:, j])
                         + d_ij for f in freqs_hz])

    def modes(self) -> list[Mode]:
        """Every mode, slowest natural frequency first (a complex pair counted once)."""
        return modes_of(self.a, self.state_names)

    def holding(self, names: Sequence[str]) -> LinearModel:
        """The model with these states held at their operating values (their rows and
        columns removed): "what if this spool did not move?". KeyError names an unknown one."""
        unknown = [n for n in names if n not in self.state_names]
        if unknown:
            raise KeyError(f"no state {unknown[0]!r}; states: {', '.join(self.state_names)}")
        keep = [i for i, n in enumerate(self.state_names) if n not in set(names)]
        b = self.b[keep] if self.b.size else self.b
        c = self.c[:, keep] if self.c.size else self.c
        return LinearModel(self.a[np.ix_(keep, keep)],
                           tuple(self.state_names[i] for i in keep), self.t_s, self.w0[keep],
                           b, self.input_names, c, self.d, self.output_names)


def _index(names: Sequence[str], name: str, kind: str) -> int:
    try:
        return list(names).index(name)
    except ValueError:
        raise KeyError(f"no {kind} {name!r}; {kind}s: {', '.join(names)}") from None


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of a linear model with what takes part in it."""

    eigenvalue: complex  # 1/s
    participation: tuple[tuple[str, float], ...] = field(repr=False)  # (state, share), summing to 1

    @property
    def neutral(self) -> bool:
        """An integrator (|lambda| below NEUTRAL_RATE_1_S: a free coordinate such as the
        swing angle with nothing acting on it); its sign is round-off."""
        return abs(self.eigenvalue) < NEUTRAL_RATE_1_S

    @property
    def kind(self) -> str:
        """``neutral``, ``oscillatory``, ``real`` (decaying) or ``growing``."""
        if self.neutral:
            return "neutral"
        if self.eigenvalue.real > 0.0:
            return "growing"
        return "oscillatory" if self.oscillatory else "real"

    @property
    def natural_frequency_hz(self) -> float:
        """|lambda| / 2 pi: a frequency for an oscillatory mode, a rate (1 / (2 pi tau)) for a
        real one."""
        return abs(self.eigenvalue) / (2.0 * math.pi)

    @property
    def damped_frequency_hz(self) -> float:
        return abs(self.eigenvalue.imag) / (2.0 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """-Re(lambda) / |lambda|: 1 for a real decaying mode, < 0 if it grows, NaN for a
        neutral one (undefined)."""
        if self.neutral:
            return math.nan
        return -self.eigenvalue.real / abs(self.eigenvalue)

    @property
    def oscillatory(self) -> bool:
        return abs(self.eigenvalue.imag) > 1e-9 * max(abs(self.eigenvalue), 1.0)

    @property
    def time_constant_s(self) -> float:
        """-1 / Re(lambda): inf for a neutral mode, negative if it grows."""
        if self.neutral or self.eigenvalue.real == 0.0:
            return math.inf
        return -1.0 / self.eigenvalue.real

    def __repr__(self) -> str:
        """What a mode is at a glance (the dataclass repr showed the eigenvalue alone):
        ``Mode(oscillatory, 10 Hz, damping ratio 0.6, eigenvalue -37.7+50.27j 1/s)``."""
        zeta = "n/a" if self.neutral else f"{self.damping_ratio:.3g}"
        lam = self.eigenvalue
        return (f"Mode({self.kind}, {self.natural_frequency_hz:.4g} Hz, damping ratio {zeta}, "
                f"eigenvalue {lam.real:.4g}{lam.imag:+.4g}j 1/s)")

    def dominant(self, share: float = 0.1) -> tuple[tuple[str, float], ...]:
        """The states with at least ``share`` of the participation, largest first."""
        return tuple((n, p) for n, p in self.participation if p >= share)

    def to_json(self) -> dict[str, Any]:
        """Edge units in the keys; an undefined figure (a neutral mode's damping) is NaN,
        which strict JSON output writes as null."""
        return {"kind": self.kind, "natural_frequency_hz": self.natural_frequency_hz,
                "damped_frequency_hz": self.damped_frequency_hz,
                "damping_ratio": self.damping_ratio,
                "time_constant_s": self.time_constant_s,
                "eigenvalue_re_1_s": self.eigenvalue.real,
                "eigenvalue_im_1_s": abs(self.eigenvalue.imag),
                "dominant_states": {n: round(p, 4) for n, p in self.dominant()}}


def modes_of(a: np.ndarray, names: Sequence[str]) -> list[Mode]:
    """Modes of ``dw/dt = A w`` (module docstring): one per real eigenvalue and per complex
    pair (the one with positive imaginary part), sorted by natural frequency."""
    lam, right = np.linalg.eig(a)
    left = np.linalg.inv(right)  # rows: left eigenvectors, normalised so that L R = I
    out = []
    for k in np.argsort(np.abs(lam), kind="stable"):
        if lam[k].imag < -1e-9 * max(abs(lam[k]), 1.0):
            continue  # the conjugate of a pair already listed
        p = np.abs(left[k, :] * right[:, k])
        p = p / p.sum() if p.sum() > 0 else p
        order = np.argsort(-p, kind="stable")
        out.append(Mode(complex(lam[k]), tuple((names[i], float(p[i])) for i in order)))
    return out


def model_names(model: Any) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """Names the linear model of ``model`` (a :class:`twin.cosim.TwinModel`) will have, known
    before any run: (states, inputs that can be varied, circuit outputs)."""
    m, c = model.machine, model.circuit
    joints = [m.joint_names[i] for i in _independent(m)]
    states = tuple([f"{j}.angle" for j in joints] + [f"{j}.rate" for j in joints]
                   + list(c.state_names))
    inputs = tuple(c.input_names[i] for i in _free_inputs(model))
    return states, inputs, tuple(c.output_names)


def _independent(machine: Any) -> list[int]:
    """Positions in q of the independent joints (every joint not passive), in q order."""
    return [i for i in range(machine.model.nq)
            if machine.joint_names[i] not in machine.passive_joints]


def _free_inputs(model: Any) -> list[int]:
    """Circuit inputs that can be varied: the pilots and the shaft speed (the cylinders'
    lengths and speeds are not inputs of the coupled model: they follow from its joints)."""
    pilots = set(model.u_pilot.tolist())
    return [i for i in range(len(model.circuit.input_names))
            if i in pilots or i == model.u_shaft]


class CoupledRates:
    """The coupled equations of the module docstring as a function of ``w = (theta,
    theta_dot, x)``, with the inputs of ``state`` frozen: ``rates(w) -> dw/dt``.

    ``model`` is a :class:`twin.cosim.TwinModel`, ``state`` a :class:`twin.cosim.TwinState`
    of a run of it (pilots, engine speed and soil force are taken from it)."""

    def __init__(self, model: Any, state: Any) -> None:
        m = model.machine
        self.model, self.state = model, state
        self.independent = _independent(m)
        self.u0 = np.array(state.u, dtype=float)
        self.u0[model.u_shaft] = state.omega.omega_rad_s
        #: the world tip force (soil and payload, N) the run's last step applied, held
        self.tip = None if state.tip_force_world is None else np.array(
            state.tip_force_world, dtype=float)
        self.swing_iq = m.q_index(m.swing_joint)
        self.names = model_names(model)[0]
        ind = self.independent
        self.w0 = np.concatenate([state.mech.q[ind], state.mech.v[ind], state.x])

    @property
    def n_mech(self) -> int:
        """Number of independent joints (the first 2 n_mech entries of w are mechanical)."""
        return len(self.independent)

    def mech_point(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and rates (every joint, loop closed) of w's mechanical part."""
        n = self.n_mech
        q, v = self.state.mech.q.copy(), self.state.mech.v.copy()
        q[self.independent], v[self.independent] = w[:n], w[n:2 * n]
        s = self.model.machine.project(q, v)
        return s.q, s.v

    def inputs(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Circuit inputs: the frozen ones with the cylinder lengths and speeds at (q, v)."""
        kin = self.model.machine.cylinder_kinematics(q, v)
        u = self.u0.copy()
        self.model.set_mechanics_inputs(u, v, kin)
        return u

    def forces(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Cylinder forces (N) from the circuit, then the swing drive's torque (N m)."""
        return self.model.outputs(x, u)[self.model.actuator_idx]

    def accel(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Independent joints' accelerations (rad/s^2) from the constrained dynamics, for
        the actuators' outputs of :meth:`forces`."""
        n = len(self.model.functions)
        torque = float(forces[n]) if len(forces) > n else 0.0
        return self.model.machine.forward_dynamics(q, v, forces[:n], self._tip_at(q),
                                                   swing_torque=torque)[self.independent]

    def _tip_at(self, q: np.ndarray) -> np.ndarray | None:
        """The frozen tip force turned with the swing: soil and payload act in the
        working plane of the boom. Held fixed in the world instead, a swing of the machine
        would put the digging force at a lever about the swing axis, a stiffness (r F_x)
        that no soil has."""
        if self.tip is None:
            return None
        turn = q[self.swing_iq] - self.state.mech.q[self.swing_iq]
        c, s = math.cos(turn), math.sin(turn)
        fx, fy, fz = self.tip
        return np.array([c * fx - s * fy, s * fx + c * fy, fz])

    def evaluate(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dw/dt, y)`` at w: the rates and the circuit's outputs (inputs frozen but for
        the cylinders' lengths and speeds), from one loop closure and one output call."""
        n = self.n_mech
        x = w[2 * n:]
        q, v = self.mech_point(w)
        u = self.inputs(q, v)
        y = self.model.outputs(x, u)
        xdot = np.asarray(self.model.circuit.f(x, u), dtype=float)
        return np.concatenate([w[n:2 * n], self.accel(q, v, y[self.model.actuator_idx]),
                               xdot]), y

    def __call__(self, w: np.ndarray) -> np.ndarray:
        return self.evaluate(w)[0]


def linearise(model: Any, state: Any) -> LinearModel:
    """The coupled twin (a :class:`twin.cosim.TwinModel`) linearised at ``state`` (a
    :class:`twin.cosim.TwinState` of a run of it), module docstring."""
    rates = CoupledRates(model, state)
    n_th, w0 = rates.n_mech, rates.w0
    x0 = w0[2 * n_th:]
    q0, v0 = rates.mech_point(w0)
    u_op = rates.inputs(q0, v0)
    a_h, b_h, c_h, d_h = model.circuit.linearisation(x0, u_op)
    # columns of the mechanical coordinates: central differences of the whole composite
    # (kinematics -> circuit inputs -> forces and xdot -> accelerations, and outputs), x held
    mech_cols, out_cols = [], []
    for j in range(2 * n_th):
        h = THETA_STEP_RAD if j < n_th else RATE_STEP_RAD_S
        e = np.zeros_like(w0)
        e[j] = h
        (up, y_up), (down, y_down) = rates.evaluate(w0 + e), rates.evaluate(w0 - e)
        mech_cols.append((up - down) / (2 * h))
        out_cols.append((y_up - y_down) / (2 * h))
    # d accel / dF: exact from one difference per force (accel is linear in F)
    f0 = rates.forces(x0, u_op)
    a_base = rates.accel(q0, v0, f0)
    d_acc_d_force = np.column_stack([
        (rates.accel(q0, v0, f0 + 1e3 * e) - a_base) / 1e3 for e in np.eye(f0.size)])
    n = w0.size
    a = np.zeros((n, n))
    a[:, :2 * n_th] = np.column_stack(mech_cols)
    a[n_th:2 * n_th, 2 * n_th:] = d_acc_d_force @ c_h[model.actuator_idx, :]
    a[2 * n_th:, 2 * n_th:] = a_h
    free = _free_inputs(model)
    b = np.zeros((n, len(free)))
    b[n_th:2 * n_th] = d_acc_d_force @ d_h[model.actuator_idx][:, free]
    b[2 * n_th:] = b_h[:, free]
    c = np.hstack([np.column_stack(out_cols), c_h])
    return LinearModel(a, rates.names, float(state.t), w0, b,
                       tuple(model.circuit.input_names[i] for i in free), c, d_h[:, free],
                       tuple(model.circuit.output_names))

