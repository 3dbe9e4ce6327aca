"""The ``robust:`` section of a planning problem (issue 13, item 4): what a robust plan is asked.

::

    robust:
      uncertain: {...}          # the uncertainty description of planner.uncertainty (as in campaign:)
      scenarios: 64             # K samples the robust NLP optimises over (1..256)
      seed: 0                   # seed of those K samples
      objective: cvar           # expected | worst_case | cvar
      alpha: 0.9                # cvar only: CVaR level in (0, 1)
      evaluation_cases: 10000   # M fresh samples both poses are evaluated on (1..200000)
      evaluation_seed: 1        # their seed (default seed + 1; must differ from seed)
      omega_bound_alpha: 0.95   # optional: CVaR form of guidelines.omega_bound over the K scenarios

Read once here; every bad value is one :class:`ConfigError` line naming the file and the key.
The section is stored on :class:`planner.problem.PlanProblem` as ``robust``.
"""

from __future__ import annotations

from dataclasses import dataclass

from dynamics.schema import Node

#: Risk measures of the robust objective (planner.robust's module docstring defines them).
OBJECTIVES = ("expected", "worst_case", "cvar")
#: Most scenarios K in the robust NLP: each one adds a mapped copy of the exact impulse model to
#: every Ipopt iteration (and n constraint rows for worst_case and cvar).
MAX_SCENARIOS = 256
#: Most cases of the fresh evaluation (one batched evaluation of the impulse model each).
MAX_EVALUATION_CASES = 200_000
#: Largest seed (numpy's SeedSequence takes any non-negative integer; 2^63 - 1 keeps it one word).
MAX_SEED = 2 ** 63 - 1


@dataclass(frozen=True)
class RobustSpec:
    """A validated ``robust:`` section.

    Attributes
    ----------
    uncertain : planner.uncertainty.Uncertainty
        The uncertainty description (the campaign's format and sampler).
    scenarios : int
        K, the number of samples the robust NLP optimises over (-).
    seed : int
        Seed of the K samples (-).
    objective : str
        ``expected``, ``worst_case`` or ``cvar`` (:data:`OBJECTIVES`).
    alpha : float
        CVaR level (-), in (0, 1); used by ``cvar`` only.
    evaluation_cases : int
        M, the number of fresh samples both poses are evaluated on (-).
    evaluation_seed : int
        Seed of the M fresh samples (-), different from ``seed``.
    omega_bound_alpha : float or None
        beta in (0, 1): impose CVaR_beta of max_i Omega~_ik^2 / (bound_i + tolerance)^2 <= 1 over
        the K scenarios (at least a share beta of them then meets every omega_bound); None: off.
    """

    uncertain: object
    scenarios: int = 64
    seed: int = 0
    objective: str = "cvar"
    alpha: float = 0.9
    evaluation_cases: int = 10_000
    evaluation_seed: int = 1
    omega_bound_alpha: float | None = None


def read_robust(node: Node | None, robot, guidelines: dict | None = None) -> RobustSpec | None:
    """The ``robust:`` section of a problem file as a :class:`RobustSpec` (None when absent).

    ``guidelines``: the problem's (``omega_bound_alpha`` needs an ``omega_bound`` among them)."""
    if node is None:
        return None
    node.mapping()
    unc_node = node.child("uncertain")
    k_node = node.child("scenarios", RobustSpec.scenarios)
    k = k_node.integer(lo=1)
    if k > MAX_SCENARIOS:
        raise k_node.error(f"an integer in [1, {MAX_SCENARIOS}] (each scenario adds a copy of the impulse "
                           "model to every Ipopt iteration)")
    seed = node.child("seed", RobustSpec.seed).integer(lo=0, hi=MAX_SEED)
    obj = node.child("objective", RobustSpec.objective).string(OBJECTIVES)
    a_node = node.optional("alpha")
    if a_node is not None and obj != "cvar":
        raise a_node.error(f"no alpha unless objective is cvar (it is {obj})")
    alpha = a_node.number(lo=0.0, hi=1.0) if a_node is not None else RobustSpec.alpha
    if a_node is not None and not 0.0 < alpha < 1.0:
        raise a_node.error("a CVaR level alpha strictly between 0 and 1")
    m_node = node.child("evaluation_cases", RobustSpec.evaluation_cases)
    m = m_node.integer(lo=1)
    if m > MAX_EVALUATION_CASES:
        raise m_node.error(f"an integer in [1, {MAX_EVALUATION_CASES}] (fresh evaluation cases)")
    e_node = node.child("evaluation_seed", seed + 1 if seed < MAX_SEED else 0)
    eseed = e_node.integer(lo=0, hi=MAX_SEED)
    if eseed == seed:
        raise e_node.error(f"a seed other than robust.seed = {seed} (the evaluation samples must be fresh)")
    b_node = node.optional("omega_bound_alpha")
    beta = None
    if b_node is not None:
        beta = b_node.number(lo=0.0, hi=1.0)
        if not 0.0 < beta < 1.0:
            raise b_node.error("a CVaR level strictly between 0 and 1")
        g = (guidelines or {}).get("omega_bound")
        if g is None:
            raise b_node.error("no omega_bound_alpha without a guidelines.omega_bound (it bounds that guideline)")
        if min(g.bound) + g.tolerance <= 0.0:
            raise b_node.error("no omega_bound_alpha with a zero omega_bound (a share of the scenarios at "
                               "Omega~ = 0 exactly is no chance constraint)")
    uncertain = _read_uncertain(unc_node, robot)
    node.done()
    return RobustSpec(uncertain=uncertain, scenarios=k, seed=seed, objective=obj, alpha=alpha,
                      evaluation_cases=m, evaluation_seed=eseed, omega_bound_alpha=beta)


#: Samples columns of the inputs that do not enter the impulsive stage 1: the impact timing and
#: duration act in the time domain, the approach velocity and the target only scale |P| (Omega~
#: is the reaction per unit impulse, eq. 9).
STAGE1_REFUSED = {"start_s": "the impact timing acts in the time domain only",
                  "duration_rel": "the impact duration acts in the time domain only",
                  "approach_velocity_rel": "the approach velocity only scales |P|, and Omega~ is per unit impulse",
                  "target_mass_rel": "the target only scales |P|, and Omega~ is per unit impulse",
                  "target_inertia_rel": "the target only scales |P|, and Omega~ is per unit impulse",
                  "target_velocity_m_s": "the target velocity only scales |P|, and Omega~ is per unit impulse"}
#: The keys of ``uncertain:`` that a robust plan takes.
STAGE1_INPUTS = "contact_along_m, contact_across_m, direction_deg, impulse_rel, q_deg, robot"


def _read_uncertain(node: Node, robot):
    """The ``uncertain:`` mapping through the campaign's reader (:func:`planner.uncertainty.parse`),
    without the inputs that do not act on the impulsive stage 1 (:data:`STAGE1_REFUSED`)."""
    from dynamics.errors import ConfigError  # noqa: PLC0415

    from .uncertainty import parse  # noqa: PLC0415 - the campaign's reader, where it is used

    u = parse(node, robot)
    for inp in u.inputs:
        why = STAGE1_REFUSED.get(inp.column)
        if why is not None:
            raise ConfigError(node.source, inp.key, f"an input of the impulsive stage 1 ({STAGE1_INPUTS})",
                              raw=f"expected an input of the impulsive stage 1 ({STAGE1_INPUTS}), got "
                                  f"{inp.key.rsplit('.', 1)[-1]} ({why}; a campaign takes it)")
    return u
