"""Named CasADi Functions of a spatial robot (the spatial twin of :mod:`dynamics.multibody`).

>>> from dynamics.spatial import SpatialMultibody
>>> mb = SpatialMultibody(robot, parametric=True)
>>> mb.fd(q=q, v=v, tau=tau, w_ext=w, theta=robot.parameter_values())["vdot"]

Symbols (README.md, "Spatial robots"):

q      [r_b (3), quaternion x y z w (4), q_1..q_n]; nq = 7 + n
v      [v_b (3), omega_b (3), dq_1..dq_n]: base frame origin velocity and base angular
       velocity, BASE axes; nv = 6 + n; dq/dt is the ``qdot`` Function
tau    actuator efforts in ``robot.actuated`` order (base axes for thrusters/wheels; N, N m)
w_ext  6 x (n+1): [F; N] on each body, inertial axes, force at the body's frame origin
       (base frame origin, joint i), moment about it
theta  the robot parameter vector (:meth:`SpatialRobot.parameter_values`), parametric only
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca

from ..errors import ModelError
from ..motion import ldl_factor
from . import dynamics as _dy
from .model import SpatialRobot


class SpatialMultibody:
    """The free-floating spatial dynamics of ``robot`` as named ``casadi.Function`` objects.

    Parameters
    ----------
    robot : SpatialRobot
    parametric : bool
        False: the numbers are folded into the graphs. True: every Function takes one more input,
        ``theta`` (last), and the generated code depends on :meth:`SpatialRobot.structure_key` only.
    """

    def __init__(self, robot: SpatialRobot, *, parametric: bool = False):
        self.robot = robot
        self.parametric = parametric
        n, nq, nv = robot.n, robot.nq, robot.nv
        self.q = ca.SX.sym("q", nq)
        self.v = ca.SX.sym("v", nv)
        self.vdot = ca.SX.sym("vdot", nv)
        self.tau = ca.SX.sym("tau", len(robot.actuated))
        self.w_ext = ca.SX.sym("w_ext", 6, n + 1)
        self.theta = ca.SX.sym("theta", robot.parameter_count) if parametric else None
        self.model = robot.with_parameters(self.theta) if parametric else robot
        self.params_in = {"theta": self.theta} if parametric else {}
        S = ca.DM.zeros(len(robot.actuated), nv)
        for r, c in enumerate(robot.actuated):
            S[r, c] = 1.0
        #: Selection matrix: tau -> generalized force S^T tau.
        self.S = S
        self._kin = _dy.Kinematics(self.model, self.q)
        self._cache: dict = {}

    def _function(self, name, inputs, outputs, names_in, names_out) -> ca.Function:
        if self.parametric:
            inputs, names_in = list(inputs) + [self.theta], list(names_in) + ["theta"]
        return ca.Function(name, inputs, outputs, names_in, names_out)

    # ----------------------------------------------------------- kinematics
    @cached_property
    def fk(self) -> ca.Function:
        """q -> R (3 x 3(n+1), body rotations side by side), origins (3 x n+1: base frame origin,
        joints), axes (3 x n, inertial), cms (3 x n+1), tool (3)."""
        k, r = self._kin, self.model
        Is = _dy.inertias(r)
        tool = k.point(r.n, _dy.tool_frame(r)[1])
        return self._function("fk", [self.q], [ca.horzcat(*[R for R, _ in k.world]), ca.horzcat(*[o for _, o in k.world]),
                                               ca.horzcat(*[k.world_axis(i) for i in range(1, r.n + 1)]),
                                               ca.horzcat(*[k.cm(j, I) for j, I in enumerate(Is)]), tool],
                              ["q"], ["R", "origins", "axes", "cms", "tool"])

    def point(self, k: int) -> ca.Function:
        """point_k: (q, p) -> r (3), J (3 x nv), Jw (3 x nv) for the point p (m, body-k frame):
        its inertial velocity is J v and body k's angular velocity Jw v."""
        self._check_body(k)
        key = ("point", k)
        if key not in self._cache:
            p = ca.SX.sym("p", 3)
            r = self._kin.point(k, p)
            J, Jw = self._kin.point_jacobian(k, r)
            self._cache[key] = self._function(f"point_{k}", [self.q, p], [r, J, Jw], ["q", "p"], ["r", "J", "Jw"])
        return self._cache[key]

    @cached_property
    def qdot(self) -> ca.Function:
        """(q, v) -> dq/dt (nq): the base position and quaternion rates and the joint rates."""
        return self._function("qdot", [self.q, self.v], [_dy.configuration_rate(self.q, self.v)], ["q", "v"], ["dq"])

    # ----------------------------------------------------------- inertia
    @cached_property
    def M(self) -> ca.Function:
        """q -> M (nv x nv), composite rigid bodies."""
        return self._function("M", [self.q], [_dy.crba(self.model, self._kin)], ["q"], ["M"])

    @cached_property
    def h(self) -> ca.Function:
        """(q, v) -> h: Coriolis, centrifugal and gyroscopic generalized force (no gravity in orbit)."""
        h, _ = _dy.rnea(self.model, self._kin, self.v, ca.SX.zeros(self.robot.nv))
        return self._function("h", [self.q, self.v], [h], ["q", "v"], ["h"])

    @cached_property
    def momentum(self) -> ca.Function:
        """(q, v) -> p (3), L (3, about the inertial origin), inertial axes."""
        p, L = _dy.momentum(self.model, self._kin, self.v)
        return self._function("momentum", [self.q, self.v], [p, L], ["q", "v"], ["p", "L"])

    @cached_property
    def energy(self) -> ca.Function:
        """(q, v) -> T, kinetic energy (J), summed body by body."""
        return self._function("energy", [self.q, self.v], [_dy.kinetic_energy(self.model, self._kin, self.v)],
                              ["q", "v"], ["T"])

    @cached_property
    def system_cm(self) -> ca.Function:
        return self._function("system_cm", [self.q], [_dy.system_cm(self.model, self._kin)], ["q"], ["c"])

    # ----------------------------------------------------------- motion
    @cached_property
    def fd(self) -> ca.Function:
        """(q, v, tau, w_ext) -> vdot, articulated bodies."""
        vdot = _dy.aba(self.model, self._kin, self.v, self.S.T @ self.tau, self.w_ext)
        return self._function("fd", [self.q, self.v, self.tau, self.w_ext], [vdot],
                              ["q", "v", "tau", "w_ext"], ["vdot"])

    def fd_derivatives(self, chunk: int = 3) -> ca.Function:
        """(q, v, tau, w_ext) -> vdot, dvdot_dq (nv x nq), dvdot_dv (nv x nv), dvdot_dtau (nv x n_act).

        From the implicit form M vdot + h - S^T tau - Q_ext = ID(q, v, vdot) - S^T tau = 0:
        d vdot = -M^-1 (dID/dq dq + dID/dv dv) + M^-1 S^T dtau, with dID the directional derivative
        of the RNEA at vdot = fd(...). The Function is an MX graph of five small SX Functions (ABA,
        CRBA, the RNEA tangent in ``chunk`` directions, an LDL^T factor, a solve of ``chunk`` columns) mapped
        over the directions, so its generated code stays a few short C functions whatever the size
        of the Jacobian (README, "Spatial robots": compile times).
        """
        key = ("fd_derivatives", chunk)
        if key in self._cache:
            return self._cache[key]
        r, nq, nv = self.robot, self.robot.nq, self.robot.nv
        th = [self.theta] if self.parametric else []
        th_n = ["theta"] if self.parametric else []
        a = ca.SX.sym("vdot", nv)
        dq, dv = ca.SX.sym("dq", nq, chunk), ca.SX.sym("dv", nv, chunk)
        ID, _ = _dy.rnea(self.model, self._kin, self.v, a, self.w_ext)
        tangent = ca.Function("fd_rnea_tangent", [self.q, self.v, a, self.w_ext, *th, dq, dv],
                              [ca.jtimes(ID, ca.vertcat(self.q, self.v), ca.vertcat(dq, dv))],
                              ["q", "v", "vdot", "w_ext", *th_n, "dq", "dv"], ["dID"])
        # M is factored once; the solve kernel takes the factor (L strictly lower, D) and a chunk of columns.
        Ms = ca.SX.sym("M", nv, nv)
        Lf, Df = ldl_factor(Ms)
        Lm = ca.SX.zeros(nv, nv)
        for r_ in range(nv):
            for c_ in range(r_):
                Lm[r_, c_] = Lf[r_][c_]
        factor = ca.Function("fd_ldl_factor", [Ms], [Lm, ca.vertcat(*Df)], ["M"], ["L", "D"])
        Ls, Ds, B = ca.SX.sym("L", nv, nv), ca.SX.sym("D", nv), ca.SX.sym("B", nv, chunk)
        Lrows = [[Ls[r_, c_] for c_ in range(nv)] for r_ in range(nv)]
        solve = ca.Function("fd_ldl_solve", [Ls, Ds, B], [_dy.ldl_solve_columns((Lrows, [Ds[i_] for i_ in range(nv)]), B)],
                            ["L", "D", "B"], ["X"])
        # MX graph. Directions: the unit vectors of q[3:] and v (the RNEA does not depend on the base
        # position: wrenches are given at the body origins, so dvdot/dr_b = 0), then S^T for tau.
        q, v = ca.MX.sym("q", nq), ca.MX.sym("v", nv)
        tau, w = ca.MX.sym("tau", len(r.actuated)), ca.MX.sym("w_ext", 6, r.n + 1)
        thm = [ca.MX.sym("theta", r.parameter_count)] if self.parametric else []
        vdot = self.fd(q, v, tau, w, *thm)
        L, D = factor(self.M(q, *thm))
        nqd = nq - 3
        ndir = nqd + nv
        E = ca.DM.zeros(nq + nv, ndir + (-ndir % chunk))
        for c_ in range(ndir):
            E[3 + c_, c_] = 1.0
        dID = tangent.map(E.shape[1] // chunk)(q, v, vdot, w, *thm, E[:nq, :], E[nq:, :])
        nact = len(r.actuated)
        rhs = ca.horzcat(-dID[:, :ndir], ca.DM(self.S.T), ca.DM.zeros(nv, -(ndir + nact) % chunk))
        X = solve.map(rhs.shape[1] // chunk)(L, D, rhs)
        f = ca.Function("fd_derivatives", [q, v, tau, w, *thm],
                        [vdot, ca.horzcat(ca.DM.zeros(nv, 3), X[:, :nqd]), X[:, nqd:ndir], X[:, ndir:ndir + nact]],
                        ["q", "v", "tau", "w_ext", *th_n], ["vdot", "dvdot_dq", "dvdot_dv", "dvdot_dtau"])
        self._cache[key] = f
        return f

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """(q, v, vdot, w_ext) -> Q, the generalized force M vdot + h - Q_ext (RNEA)."""
        Q, _ = _dy.rnea(self.model, self._kin, self.v, self.vdot, self.w_ext)
        return self._function("inverse_dynamics", [self.q, self.v, self.vdot, self.w_ext], [Q],
                              ["q", "v", "vdot", "w_ext"], ["Q"])

    @cached_property
    def id_residual(self) -> ca.Function:
        """(q, v, vdot, tau, w_ext) -> M vdot + h - S^T tau - Q_ext (zero on a trajectory), by RNEA."""
        Q, _ = _dy.rnea(self.model, self._kin, self.v, self.vdot, self.w_ext)
        return self._function("id_residual", [self.q, self.v, self.vdot, self.tau, self.w_ext],
                              [Q - self.S.T @ self.tau], ["q", "v", "vdot", "tau", "w_ext"], ["residual"])

    @cached_property
    def reactions(self) -> ca.Function:
        """(q, v, vdot, w_ext) -> N, T (3 x n, inertial axes), N_local, T_local (3 x n, link-i axes):
        the force and the moment about joint i that body i-1 sends into links i..n. ``T_local``
        along the axis is the motor torque; the rest of T is carried by the bearing."""
        _, f = _dy.rnea(self.model, self._kin, self.v, self.vdot, self.w_ext)
        N, T, Nl, Tl = [], [], [], []
        for i in range(1, self.robot.n + 1):
            R = self._kin.world[i][0]
            Nl.append(f[i][0:3])
            Tl.append(f[i][3:6])
            N.append(R @ f[i][0:3])
            T.append(R @ f[i][3:6])
        return self._function("reactions", [self.q, self.v, self.vdot, self.w_ext],
                              [ca.horzcat(*N), ca.horzcat(*Nl), ca.horzcat(*T), ca.horzcat(*Tl)],
                              ["q", "v", "vdot", "w_ext"], ["N", "N_local", "T", "T_local"])

    def generalized_jacobian(self, k: int) -> ca.Function:
        """gjac_k: (q, p) -> J_star (6 x n): linear velocity (inertial) of the point p of body k and
        body k's angular velocity per joint rate, at zero system momentum (Umetani-Yoshida)."""
        self._check_body(k)
        key = ("gjac", k)
        if key not in self._cache:
            p = ca.SX.sym("p", 3)
            P, L = _dy.momentum(self.model, self._kin, self.v)
            A = ca.jacobian(ca.vertcat(P, L), self.v)
            r = self._kin.point(k, p)
            J, Jw = self._kin.point_jacobian(k, r)
            Jp = ca.vertcat(J, Jw)
            Jstar = Jp[:, 6:] - Jp[:, 0:6] @ ca.solve(A[:, 0:6], A[:, 6:])
            self._cache[key] = self._function(f"gjac_{k}", [self.q, p], [Jstar], ["q", "p"], ["J_star"])
        return self._cache[key]

    def impact(self, k: int, modes="free") -> ca.Function:
        """impact_k_<modes>: exact impulsive impact at the point p of body k (:mod:`dynamics.spatial.impulse`).

        Inputs q, v (pre-impact), p (body-k frame, m), P (inertial impulse, N s), dtau (n_act, N m s:
        applied by the base actuators and by the ``actuated`` joints). ``modes``: one of free,
        locked, actuated, or one per joint. Outputs dv, N, N_local, T, T_local (reaction impulses,
        3 x n), lam (brake impulses), T_before, T_after, dp, dL, dv_base_world, point.
        """
        from . import impulse as _imp  # noqa: PLC0415

        self._check_body(k)
        if isinstance(modes, str):
            modes = (modes,) * self.robot.n
        modes = tuple(modes)
        if len(modes) != self.robot.n or any(m not in _imp.JOINT_MODES for m in modes):
            raise ModelError(f"joint modes must be {self.robot.n} of {', '.join(_imp.JOINT_MODES)}, got {modes!r}")
        key = ("impact", k, modes)
        if key not in self._cache:
            p, P = ca.SX.sym("p", 3), ca.SX.sym("P", 3)
            dtau = ca.SX.sym("dtau", len(self.robot.actuated))
            out = _imp.impact_response(self.model, self._kin, self.v, k, p, P, dtau, modes)
            tag = "".join(m[0] for m in modes)
            self._cache[key] = self._function(f"impact_{k}_{tag}", [self.q, self.v, p, P, dtau],
                                              [out[nm] for nm in _imp.IMPACT_OUTPUTS],
                                              ["q", "v", "p", "P", "dtau"], list(_imp.IMPACT_OUTPUTS))
        return self._cache[key]

    @cached_property
    def ic2(self) -> ca.Function:
        """ic2: (q, p, P) -> dtau, couple, P_s, s, omega, cop: the closed-form spatial IC2 rule for the impulse P
        (inertial, N s) at the point p of the last link (its frame, m) (:mod:`dynamics.spatial.ic2`).
        Apply dtau with :meth:`impact` (last link, every joint ``actuated``). Needs an actuated base
        and the last link's CM off its axis (rho > 0): otherwise the outputs are nan."""
        from . import ic2 as _ic2  # noqa: PLC0415

        p, P = ca.SX.sym("p", 3), ca.SX.sym("P", 3)
        out = _ic2.ic2_couple(self.model, self._kin, p, P)
        return self._function("ic2", [self.q, p, P], [out[nm] for nm in _ic2.IC2_OUTPUTS], ["q", "p", "P"],
                              list(_ic2.IC2_OUTPUTS))

    def ic2_ls(self, k: int) -> ca.Function:
        """ic2_ls_k: (q, v, p, P, mu) -> dtau, objective, objective_free and the :meth:`impact` outputs:
        the actuator impulses (every joint and base actuator) minimising sum |F_i|^2 + mu |dtau|^2
        (mu > 0, 1/m^2) for the impulse P at the point p of body k (:mod:`dynamics.spatial.ic2`)."""
        from . import ic2 as _ic2  # noqa: PLC0415

        self._check_body(k)
        key = ("ic2_ls", k)
        if key not in self._cache:
            p, P, mu = ca.SX.sym("p", 3), ca.SX.sym("P", 3), ca.SX.sym("mu")
            out = _ic2.least_squares(self.model, self._kin, self.v, k, p, P, mu)
            self._cache[key] = self._function(f"ic2_ls_{k}", [self.q, self.v, p, P, mu],
                                              [out[nm] for nm in _ic2.LS_OUTPUTS], ["q", "v", "p", "P", "mu"],
                                              list(_ic2.LS_OUTPUTS))
        return self._cache[key]

    def _check_body(self, k: int) -> None:
        if not (isinstance(k, int) and not isinstance(k, bool) and 0 <= k <= self.robot.n):
            raise ModelError(f"body index must be an integer in 0..{self.robot.n}, got {k!r}")


def parametric(robot: SpatialRobot) -> SpatialMultibody:
    """The parametric :class:`SpatialMultibody` shared by every robot of ``robot``'s structure."""
    from ..store import STORE  # noqa: PLC0415

    return STORE.get("spatial_multibody", robot.structure_key(), lambda: SpatialMultibody(robot, parametric=True))
