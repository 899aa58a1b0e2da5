"""The names of a robot's symbols, as in the seed study.

Joint ``i`` (1-based) has its coordinate ``q<i>``, its error ``dq<i>``, its
velocity ``q_dot_<i>`` and its acceleration ``q_ddot_<i>``; every geometric
parameter ``p`` has its error ``dp``; ``g`` is gravity. A robot file's
parameters may not take these names. The symbols themselves are made from
the names in :mod:`kinerr.symbolic.symbols`.
"""

from __future__ import annotations


def joint_symbol_names(i: int) -> tuple[str, str, str, str]:
    """Names of joint ``i``'s symbols: coordinate, error, velocity, acceleration.

    >>> joint_symbol_names(2)
    ('q2', 'dq2', 'q_dot_2', 'q_ddot_2')
    """
    return f"q{i}", f"dq{i}", f"q_dot_{i}", f"q_ddot_{i}"


def error_name(parameter: str) -> str:
    """Name of the dimensional error of ``parameter``.

    >>> error_name("l1")
    'dl1'
    """
    return "d" + parameter


def reserved_names(n_joints: int) -> set[str]:
    """Names a parameter may not take: the joint symbols, ``g`` and ``pi``."""
    names = {"g", "pi"}
    for i in range(1, n_joints + 1):
        names.update(joint_symbol_names(i))
    return names
