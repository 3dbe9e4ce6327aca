"""Random planar chains for the dynamics tests (hypothesis): wide parameter ranges,
CMs possibly beyond the link and off its axis, any base actuation."""

from __future__ import annotations

from hypothesis import strategies as st

from dynamics import planar_chain

fin = dict(allow_nan=False, allow_infinity=False)


def flt(lo, hi):
    return st.floats(lo, hi, **fin)


@st.composite
def robots(draw, n_min=2, n_max=6, actuation=None):
    n = draw(st.integers(n_min, n_max))
    return planar_chain(
        masses=draw(st.lists(flt(0.5, 60.0), min_size=n, max_size=n)),
        inertias=draw(st.lists(flt(0.01, 8.0), min_size=n, max_size=n)),
        cms=draw(st.lists(flt(0.05, 1.5), min_size=n, max_size=n)),
        joint_distances=draw(st.lists(flt(0.1, 2.0), min_size=n, max_size=n)),
        cm_offsets=draw(st.lists(flt(-0.4, 0.4), min_size=n, max_size=n)),
        base_mass=draw(flt(20.0, 600.0)), base_inertia=draw(flt(2.0, 150.0)),
        mount=(draw(flt(-1.0, 1.0)), draw(flt(-1.0, 1.0))),
        actuation=actuation or draw(st.sampled_from(["free", "reaction_wheel", "thrusters"])),
        name="random")
