"""Named CasADi Functions of one robot, built once and cached on the object.

>>> from dynamics import Multibody, load_robot
>>> mb = Multibody(load_robot("problems/table1_planar.yaml"))
>>> M = mb.M(q)              # casadi.Function("M", [q], [M], ["q"], ["M"])

Symbols and their meaning (README.md, "Conventions"):

q      generalized coordinates [x_b, y_b, theta_b, q_1..q_n] (m, m, rad, rad...)
v      dq/dt: inertial base CM velocity, base rate, joint rates
tau    actuator efforts, in the order of ``robot.actuated`` (N, N m)
w_ext  external wrenches (3 x (n+1)): [F_x, F_y, M_z] on each body at its frame origin
M, h   mass matrix and Coriolis/centrifugal vector
J_c    Jacobian of a contact point
P      impact impulse (N s), dtau actuator torque impulses (N m s)
Omega  reaction impulse through a joint; omega = |Omega| / |P| (eq. 9)
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca

from . import impulse as _imp
from . import inertia as _in
from . import kinematics as _kin
from . import motion as _mo
from .errors import ModelError
from .reactions import backward_pass
from .robot import Robot


class Multibody:
    """The symbolic free-floating dynamics of ``robot`` as named ``casadi.Function`` objects.

    Parameters
    ----------
    robot : Robot
    parametric : bool
        False (default): the robot's numbers are folded into every Function. True: they are
        not; every Function takes one more input, ``theta`` (the robot parameter vector,
        :meth:`Robot.parameter_values` order, last), so its graph and generated code depend on
        the robot's structure only (:meth:`Robot.structure_key`) and one compiled library
        serves every robot of that structure. :func:`parametric` shares one per structure.
    """

    def __init__(self, robot: Robot, *, parametric: bool = False):
        self.robot = robot
        self.parametric = parametric
        n, nv = robot.n, robot.nv
        self.q = ca.SX.sym("q", nv)
        self.v = ca.SX.sym("v", nv)
        self.vdot = ca.SX.sym("vdot", nv)
        self.tau = ca.SX.sym("tau", len(robot.actuated))
        self.w_ext = ca.SX.sym("w_ext", 3, n + 1)
        #: The robot parameter symbols (None when the numbers are folded in).
        self.theta = ca.SX.sym("theta", robot.parameter_count) if parametric else None
        #: The robot the expressions are built on: ``robot`` itself, or its parametric stand-in
        #: whose numeric fields are the entries of ``theta``.
        self.model = robot.with_parameters(self.theta) if parametric else robot
        #: Keyword arguments that hand this Multibody's own parameter symbols to its Functions
        #: when they are called on symbols: ``{"theta": theta}``, or ``{}`` when not parametric.
        self.params_in = {"theta": self.theta} if parametric else {}
        self.S = _mo.selection_matrix(robot)
        self._cache: dict = {}

    def _function(self, name: str, inputs: list, outputs: list, names_in: list, names_out: list,
                  opts: dict | None = None) -> ca.Function:
        """``casadi.Function`` with ``theta`` appended to the inputs when parametric."""
        if self.parametric:
            inputs, names_in = list(inputs) + [self.theta], list(names_in) + ["theta"]
        return ca.Function(name, inputs, outputs, names_in, names_out, opts or {})

    # ----------------------------------------------------------- kinematics
    @cached_property
    def fk(self) -> ca.Function:
        """q -> joints (2 x n), cms (2 x n+1), angles (n+1), tool (2)."""
        r, q = self.model, self.q
        return self._function("fk", [q], [ca.horzcat(*_kin.body_origins(r, q)[1:]), ca.horzcat(*_kin.cm_positions(r, q)),
                                       ca.vertcat(*_kin.body_angles(r, q)), _kin.tool_point(r, q)],
                           ["q"], ["joints", "cms", "angles", "tool"])

    def point(self, k: int) -> ca.Function:
        """Function point_k: (q, p) -> (r, J, Jw) for a point p given in body k's frame."""
        self._check_body(k)
        key = ("point", k)
        if key not in self._cache:
            p = ca.SX.sym("p", 2)
            r = _kin.body_point(self.model, self.q, k, p)
            self._cache[key] = self._function(f"point_{k}", [self.q, p],
                                           [r, ca.jacobian(r, self.q), _kin.angular_jacobian(self.model, k)],
                                           ["q", "p"], ["r", "J", "Jw"])
        return self._cache[key]

    # ----------------------------------------------------------- inertia
    @cached_property
    def M(self) -> ca.Function:
        return self._function("M", [self.q], [_in.mass_matrix(self.model, self.q)], ["q"], ["M"])

    @cached_property
    def h(self) -> ca.Function:
        return self._function("h", [self.q, self.v], [_in.nonlinear_effects(self.model, self.q, self.v)],
                           ["q", "v"], ["h"])

    @cached_property
    def momentum(self) -> ca.Function:
        p, L = _in.momentum(self.model, self.q, self.v)
        return self._function("momentum", [self.q, self.v], [p, L], ["q", "v"], ["p", "L"])

    @cached_property
    def energy(self) -> ca.Function:
        return self._function("energy", [self.q, self.v], [_in.kinetic_energy(self.model, self.q, self.v)],
                           ["q", "v"], ["T"])

    @cached_property
    def system_cm(self) -> ca.Function:
        return self._function("system_cm", [self.q], [_in.system_cm(self.model, self.q)], ["q"], ["c"])

    # ----------------------------------------------------------- motion
    def _qext(self):
        return _mo.generalized_wrench_force(self.model, self.q, self.w_ext)

    @cached_property
    def fd(self) -> ca.Function:
        """Forward dynamics vdot = M^-1 (S^T tau + Q_ext - h), solved by an unrolled LDL^T."""
        r, q, v = self.model, self.q, self.v
        M = _in.mass_matrix(r, q)
        rhs = self.S.T @ self.tau + self._qext() - _in.nonlinear_effects(r, q, v)
        return self._function("fd", [q, v, self.tau, self.w_ext], [_mo.ldl_solve(M, rhs)],
                           ["q", "v", "tau", "w_ext"], ["vdot"])

    @cached_property
    def id_residual(self) -> ca.Function:
        """Implicit form M vdot + h - S^T tau - Q_ext (zero on a trajectory); no inverse of M."""
        r, q, v = self.model, self.q, self.v
        res = _in.mass_matrix(r, q) @ self.vdot + _in.nonlinear_effects(r, q, v) - self.S.T @ self.tau - self._qext()
        return self._function("id_residual", [q, v, self.vdot, self.tau, self.w_ext], [res],
                           ["q", "v", "vdot", "tau", "w_ext"], ["residual"])

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """Generalized force on every DOF that produces vdot: M vdot + h - Q_ext."""
        r, q, v = self.model, self.q, self.v
        Q = _in.mass_matrix(r, q) @ self.vdot + _in.nonlinear_effects(r, q, v) - self._qext()
        return self._function("inverse_dynamics", [q, v, self.vdot, self.w_ext], [Q],
                           ["q", "v", "vdot", "w_ext"], ["Q"])

    @cached_property
    def reactions(self) -> ca.Function:
        """Newton-Euler joint reactions: (q, v, vdot, w_ext) -> N, N_local (2 x n), T (1 x n)."""
        r, q, v, a = self.model, self.q, self.v, self.vdot
        a_cm = []
        for c in _kin.cm_positions(r, q):
            Jv = ca.jacobian(c, q)
            a_cm.append(Jv @ a + ca.jtimes(Jv @ v, q, v))
        alpha = [_kin.angular_jacobian(r, k) @ a for k in range(r.n + 1)]
        N, Nl, T = backward_pass(r, q, a_cm, alpha, self.w_ext)
        return self._function("reactions", [q, v, a, self.w_ext], [N, Nl, T],
                           ["q", "v", "vdot", "w_ext"], ["N", "N_local", "T"])

    def generalized_jacobian(self, k: int) -> ca.Function:
        """Generalized Jacobian J* (2 x n) of a point of body k at zero system momentum.

        With no external force and zero momentum, [p; L] = A_b v_b + A_m v_m = 0 fixes the
        base velocity, so the point moves with v_point = J* v_m (Umetani-Yoshida).
        """
        self._check_body(k)
        key = ("gjac", k)
        if key not in self._cache:
            p = ca.SX.sym("p", 2)
            r, q, v = self.model, self.q, self.v
            P, L = _in.momentum(r, q, v)
            A = ca.jacobian(ca.vertcat(P, L), v)
            Ab, Am = A[:, 0:3], A[:, 3:]
            J = ca.jacobian(_kin.body_point(r, q, k, p), q)
            Jstar = J[:, 3:] - J[:, 0:3] @ ca.solve(Ab, Am)
            self._cache[key] = self._function(f"gjac_{k}", [q, p], [Jstar], ["q", "p"], ["J_star"])
        return self._cache[key]

    # ----------------------------------------------------------- impulse
    IMPACT_OUTPUTS = ("dv", "N", "N_local", "T", "omega", "omega_eq7", "lam", "T_before", "T_after", "dp")
    ANALYSIS_OUTPUTS = IMPACT_OUTPUTS + ("point", "dtau_applied", "dL", "c_id", "phi", "r_tilde", "omega_single")

    def impact(self, k: int, modes: tuple[str, ...] | str = "free") -> ca.Function:
        """Function impact_k_<modes>: exact impulsive impact at point p of body k.

        Inputs q, v (pre-impact), p (body-k frame, m), P (inertial impulse, N s),
        dtau (actuator torque impulses, n_act, N m s; used where the mode is actuated).
        Outputs dv, N, N_local, T, omega, omega_eq7, lam, T_before, T_after, dp.
        """
        self._check_body(k)
        modes = self._modes(modes)
        return self._impulse_function("impact", k, modes, _imp.impact_response, self.IMPACT_OUTPUTS)

    @cached_property
    def ic2(self) -> ca.Function:
        """IC2 torque impulses (n_act) for an impulse P at point p of the last link."""
        p = ca.SX.sym("p", 2)
        P = ca.SX.sym("P", 2)
        return self._function("ic2", [self.q, p, P], [_imp.ic2_torque_impulse(self.model, self.q, p, P)],
                           ["q", "p", "P"], ["dtau"])

    def impact_analysis(self, k: int, joints: tuple[str, ...] | str = "free") -> ca.Function:
        """Function analysis_k_<modes>: :meth:`impact` plus what ``preimpact analyze`` reports.

        ``joints`` is as for :meth:`impact`, or ``"ic2"`` (impact on the last link; every joint
        actuated with the IC2 torque impulses of :attr:`ic2` added to the input dtau).
        Inputs q, v, p (body-k frame, m), P (inertial, N s), dtau (n_act, N m s).
        Outputs those of :meth:`impact` and point (inertial impact point, m), dtau_applied (the actuator
        torque impulses applied), dL (angular momentum jump about the origin, N m s), c_id, phi
        (rad, from the joint-to-CM line to P), r_tilde and omega_single (eq. 7 for link k alone
        on a fixed joint).
        """
        self._check_link(k)
        modes = "ic2" if joints == "ic2" else self._modes(joints)
        if modes == "ic2" and k != self.model.n:
            raise ModelError(f"IC2 compensates an impact on the last link ({self.model.n}), got link {k}")
        return self._impulse_function("analysis", k, modes, _imp.analysis_response, self.ANALYSIS_OUTPUTS)

    def _impulse_function(self, kind: str, k: int, modes, response, names) -> ca.Function:
        """The Function ``<kind>_<k>_<modes>`` (q, v, p, P, dtau) -> ``names`` of ``response``, built once."""
        key = (kind, k, modes)
        if key not in self._cache:
            p = ca.SX.sym("p", 2)
            P = ca.SX.sym("P", 2)
            dtau = ca.SX.sym("dtau", len(self.model.actuated))
            out = response(self.model, self.q, self.v, k, p, P, dtau, modes)
            tag = "ic2" if modes == "ic2" else "_".join(m[0] for m in modes)
            self._cache[key] = self._function(f"{kind}_{k}_{tag}", [self.q, self.v, p, P, dtau],
                                           [out[nm] for nm in names], ["q", "v", "p", "P", "dtau"], list(names))
        return self._cache[key]

    def impact_direction(self, k: int) -> ca.Function:
        """Function direction_k: (q, phi) -> u, the inertial unit vector at angle phi (rad, CCW) from
        link k's joint-to-CM line (phi = pi/2: a normal impact towards the link's local +y)."""
        self._check_link(k)
        key = ("direction", k)
        if key not in self._cache:
            phi = ca.SX.sym("phi")
            self._cache[key] = self._function(f"direction_{k}", [self.q, phi],
                                           [_imp.impact_direction(self.model, self.q, k, phi)], ["q", "phi"], ["u"])
        return self._cache[key]

    def impact_scan(self, k: int, joints: tuple[str, ...] | str = "free") -> ca.Function:
        """Function scan_k_<modes>: Omega~ of an impact at distance s along link k's joint-to-CM line.

        Inputs q, v, s (m from the joint), phi (rad from that line, CCW), impulse (N s), dtau.
        Outputs omega (n, exact), omega_eq7 (n, fixed-pivot chain) and omega_single (eq. 7 for
        link k). Cheap to ``map`` over a grid of (s, phi).
        """
        f = self.impact_analysis(k, joints)
        key = ("scan", k, f.name())
        if key not in self._cache:
            s, phi, mag = ca.SX.sym("s"), ca.SX.sym("phi"), ca.SX.sym("impulse")
            dtau = ca.SX.sym("dtau", len(self.model.actuated))
            p = s * _imp.cm_line(self.model, k)
            P = mag * _imp.impact_direction(self.model, self.q, k, phi)
            out = f(q=self.q, v=self.v, p=p, P=P, dtau=dtau, **self.params_in)
            self._cache[key] = self._function(f"scan_{f.name()}", [self.q, self.v, s, phi, mag, dtau],
                                           [out["omega"], out["omega_eq7"], out["omega_single"]],
                                           ["q", "v", "s", "phi", "impulse", "dtau"],
                                           ["omega", "omega_eq7", "omega_single"])
        return self._cache[key]

    # ----------------------------------------------------------- helpers
    def _check_body(self, k: int) -> None:
        if not (isinstance(k, int) and 0 <= k <= self.robot.n):
            raise ModelError(f"body index must be an integer in 0..{self.robot.n}, got {k!r}")

    def _check_link(self, k: int) -> None:
        if not (isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= self.robot.n):
            raise ModelError(f"link index must be an integer in 1..{self.robot.n}, got {k!r}")

    def _modes(self, modes) -> tuple[str, ...]:
        if isinstance(modes, str):
            modes = (modes,) * self.robot.n
        modes = tuple(modes)
        if len(modes) != self.robot.n or any(m not in _imp.JOINT_MODES for m in modes):
            raise ModelError(f"joint modes must be {self.robot.n} of {', '.join(_imp.JOINT_MODES)}, got {modes!r}")
        return modes


def parametric(robot: Robot) -> Multibody:
    """The parametric :class:`Multibody` of ``robot``'s structure, shared by every robot with the
    same :meth:`Robot.structure_key` (its Functions take the numbers as the ``theta`` input; the
    ``robot`` it holds only fixes the structure)."""
    from .store import STORE  # noqa: PLC0415

    return STORE.get("multibody", robot.structure_key(), lambda: Multibody(robot, parametric=True))
