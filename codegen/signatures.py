"""The checked C API functions that the binding loops over, with the shape of every argument.

This table is the one source of the binding's sizes: the generator writes the metadata
(prm_meta.json) from it, and the runtime reads its shapes from prm_meta.json, so no size of
the model is written by hand in Python. The batch loops it describes are hand-written C
(runtime/c/prm_batch.c, over the PRM_N_* sizes); tests/test_c_layers.py checks that their
declarations and row strides are the ones of this table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

Shape = tuple[int, ...]


@dataclass(frozen=True)
class Signature:
    """One API function `prm_<name>(model, rows..., [scalar,] shared..., outputs...)`.

    rows: per-state inputs; shared: inputs common to a batch (may be NULL: theta, wrench);
    outputs: per-state outputs; scalar_row: a per-state scalar passed by value (pose z).

    Examples
    --------
    >>> from prm_sync.codegen.signatures import signatures
    >>> sig = signatures(3, 4, 36, 18)[0]
    >>> sig.name, sig.rows, sig.outputs
    ('inverse_kinematics', (('X', (3,)),), (('q', (4,)), ('s', (4, 3))))
    """

    name: str
    rows: tuple[tuple[str, Shape], ...]
    shared: tuple[tuple[str, Shape], ...]
    outputs: tuple[tuple[str, Shape], ...]
    scalar_row: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """The signature as the metadata module stores it (``SIGNATURES`` of prm_meta.json).

        Returns
        -------
        dict
            rows, shared, outputs and scalar_row.

        Examples
        --------
        >>> from prm_sync.codegen.signatures import signatures
        >>> sorted(signatures(3, 4, 36, 18)[0].as_dict())
        ['outputs', 'rows', 'scalar_row', 'shared']
        """
        return {"rows": self.rows, "shared": self.shared, "outputs": self.outputs,
                "scalar_row": self.scalar_row}


def signatures(n_x: int, n_q: int, n_theta: int, n_base: int) -> tuple[Signature, ...]:
    """The batch table for a model with these sizes.

    Parameters
    ----------
    n_x, n_q, n_theta, n_base : int
        Task coordinates, actuators, standard and base parameters.

    Returns
    -------
    tuple of Signature
        One per ``prm_batch_*`` function.

    Examples
    --------
    >>> from prm_sync.codegen.signatures import signatures
    >>> [s.name for s in signatures(3, 4, 36, 18)][:3]
    ['inverse_kinematics', 'jacobian', 'jacobian_dot_times_xdot']
    """
    X, V = ("X", (n_x,)), ("Xdot", (n_x,))
    Vr, Ar = ("Xdot_r", (n_x,)), ("Xddot_r", (n_x,))
    F = ("F_X", (n_x,))
    theta, wrench = ("theta", (n_theta,)), ("wrench", (6,))
    return (
        Signature("inverse_kinematics", (X,), (), (("q", (n_q,)), ("s", (n_q, 3)))),
        Signature("jacobian", (X,), (), (("J0", (n_q, n_x)),)),
        Signature("jacobian_dot_times_xdot", (X, V), (), (("Jdot0_Xdot", (n_q,)),)),
        Signature("pose_from_rotation", (("R", (3, 3)),), (), (X,), scalar_row="z"),
        Signature("mass_matrix", (X,), (theta,), (("M", (n_x, n_x)),)),
        Signature("coriolis", (X, V), (theta,), (("C", (n_x, n_x)),)),
        Signature("gravity", (X,), (theta, wrench), (("N", (n_x,)),)),
        Signature("bias", (X, V), (theta, wrench), (("h", (n_x,)),)),
        Signature("forward_dynamics", (X, V, F), (theta, wrench), (("Xddot", (n_x,)),)),
        Signature("regressor", (X, V, Vr, Ar), (), (("Y", (n_x, n_theta)),)),
        Signature("actuator_forces", (X, F), (), (("tau_a", (n_q,)), ("cond", (1,)))),
        Signature("base_regressor", (X, V, Vr, Ar), (), (("Y_b", (n_x, n_base)),)),
        Signature("forward_dynamics_derivatives", (X, V, F), (theta, wrench),
                  (("dXddot_dX", (n_x, n_x)), ("dXddot_dXdot", (n_x, n_x)),
                   ("dXddot_dF", (n_x, n_x)), ("Xddot", (n_x,)))),
        Signature("actuator_forces_derivatives", (X, F), (),
                  (("dtau_dX", (n_q, n_x)), ("dtau_dF", (n_q, n_x)), ("tau_a", (n_q,)),
                   ("cond", (1,)))),
    )
