"""The symbols of a robot's model, named as in the seed study.

Joint ``i`` (1-based) has its coordinate ``q<i>``, its error ``dq<i>``, its
velocity ``q_dot_<i>`` and its acceleration ``q_ddot_<i>``; every geometric
parameter ``p`` has its error ``dp``; ``g`` is gravity, used only when the model
is prepared for a dynamic analysis. All symbols are built from their names, so
two models of the same robot share equal symbols without any global registry.

Angles are in radians inside the expressions; lengths are in mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se

from kinerr.robot import error_name, joint_symbol_names


@dataclass(frozen=True)
class ModelSymbols:
    """All symbols of one robot's model, in a fixed order.

    Attributes
    ----------
    q, dq, qd, qdd : tuple of symengine.Symbol, length n
        Joint coordinates, joint errors, joint velocities, joint accelerations.
    params : tuple of symengine.Symbol
        Geometric parameters, in file order.
    dparams : tuple of symengine.Symbol
        The geometric errors of the robot's error model, in model order
        (:mod:`kinerr.robot.errormodels`): ``d<p>`` for each parameter ``p`` in the
        ``"parameters"`` model, DH cell errors or frame errors otherwise.
    g : symengine.Symbol
        Gravity (mm/s^2), present in the model only with the gravity option.
    """

    q: tuple
    dq: tuple
    qd: tuple
    qdd: tuple
    params: tuple
    dparams: tuple
    g: se.Symbol

    @property
    def errors(self) -> tuple:
        """Every error symbol: ``dq1..dqn`` then the geometric errors."""
        return self.dq + self.dparams


def make_symbols(
    n_joints: int, parameter_names: tuple[str, ...], error_names: tuple[str, ...] | None = None
) -> ModelSymbols:
    """Symbols for a chain of ``n_joints`` joints, the given parameters and
    geometric errors (default: ``d<p>`` for each parameter ``p``)."""
    if error_names is None:
        error_names = tuple(error_name(p) for p in parameter_names)
    names = [joint_symbol_names(i) for i in range(1, n_joints + 1)]
    return ModelSymbols(
        q=tuple(se.Symbol(n[0]) for n in names),
        dq=tuple(se.Symbol(n[1]) for n in names),
        qd=tuple(se.Symbol(n[2]) for n in names),
        qdd=tuple(se.Symbol(n[3]) for n in names),
        params=tuple(se.Symbol(p) for p in parameter_names),
        dparams=tuple(se.Symbol(e) for e in error_names),
        g=se.Symbol("g"),
    )
