"""Offline identification: base parameters by least squares, physically consistent standard
parameters, validation on a second log.

The model is linear in the parameters: F_X = M Xddot + C Xdot + N = Y_b(X, Xdot, Xdot, Xddot)
beta, beta = P theta (n_base base parameters, combinations of the n_theta standard ones).
Stacking the samples of a log gives an over-determined linear system solved by (weighted)
least squares (Gautier and Khalil's inverse dynamic identification model).

Two kinds of log (`prepare`):

- exact: the simulator's own log holds, per sample, the plant's acceleration Xddot and the
  force F_X = J0^T tau_a - tau_d that produced it at that instant (see prm_control.h), so
  the regression holds to rounding;
- measured (a real robot: X or q, optionally Xdot or qdot, and tau_a, at a constant rate):
  velocities and accelerations are derived after a zero-phase low-pass filter, and the
  forces go through the same filter (parallel filtering), then both are decimated. See
  `prepare` for the choices and why.

The columns of a log, and the CSV a robot writes: `load_log`.

Then `identify` gives the least-squares estimate with standard errors, condition numbers and
warnings; `consistent_parameters` the standard parameters closest to it that are physical (a
QP solved by prm_sync.qp; with ten-parameter bodies a semidefinite program solved by
clarabel); `validate` the force prediction on another log.

Every size is the loaded model's (`Model.n_x` task coordinates, `Model.n_q` actuators,
`Model.n_theta` and `Model.n_base` parameters): the same code identifies the 2RPU-2SPR and any
robot of a description (docs/robots.md). Units: X in the task coordinates' units (the
2RPU-2SPR's [m, rad, rad]), Xdot and Xddot their rates, task-space forces F_X N per metre
coordinate and N m per radian one (`force_units`), actuator efforts tau_a N and actuated
coordinates q m (qdot m/s), or N m and rad (rad/s) for a rotary actuator
(`Model.actuator_units`), t s; masses kg,
inertias kg m^2 (each base parameter has the unit of the standard parameter that defines it).

The package's modules, each building only on those before it:

- `prm_sync.identification.log`: the log's columns and files (`Log`, `load_log`);
- `prm_sync.identification.filters`: the zero-phase FIR low-pass (`lowpass_kernel`,
  `zero_phase_fir`, `trajectory_bandwidth`);
- `prm_sync.identification.samples`: the regression's samples from a log (`prepare`,
  `Regression`);
- `prm_sync.identification.regression`: least squares (`base_regressor`, `least_squares`,
  `identify`, `Identification`);
- `prm_sync.identification.consistent`: the physically consistent parameters
  (`physical_constraints`, `pseudo_inertia_constraints`, `consistent_parameters`,
  `Consistent`; a robot with ten-parameter bodies needs clarabel: ``pip install
  'prm-sync[identify]'``);
- `prm_sync.identification.parameters`: their file (`save_parameters`, `load_parameters`);
- `prm_sync.identification.validation`: the prediction on another log (`validate`,
  `Validation`, `validation_figure`);
- `prm_sync.identification.pipeline`: all of it from a log file (`identify_log`).

Every name is importable from ``prm_sync.identification`` itself, as listed in ``__all__``.
"""

from __future__ import annotations

from .consistent import (
    Consistent,
    consistent_parameters,
    physical_constraints,
    pseudo_inertia_constraints,
)
from .filters import (
    FILTER_ATTENUATION_DB,
    FILTER_TRANSITION,
    lowpass_kernel,
    trajectory_bandwidth,
    zero_phase_fir,
)
from .log import COLUMNS, SCALARS, Log, load_log
from .parameters import load_parameters, save_parameters
from .pipeline import identify_log
from .regression import (
    COND_WARNING,
    KIND_UNITS,
    NUMERICAL_FLOOR,
    POOR_RELATIVE_SE,
    Identification,
    base_regressor,
    force_units,
    identify,
    least_squares,
    parameter_units,
)
from .samples import (
    CUTOFF_FACTOR,
    CUTOFF_MAX_FRACTION,
    FORCE_MODES,
    REVERSAL_WINDOW_FACTOR,
    VELOCITY_SOURCES,
    Regression,
    prepare,
)
from .validation import Validation, validate, validation_figure

#: The former name of `zero_phase_fir` (it was never scipy's forward-backward filtfilt);
#: kept so that code written against it runs unchanged.
filtfilt_valid = zero_phase_fir

__all__ = [
    # the log
    "COLUMNS", "SCALARS", "Log", "load_log",
    # the filter
    "FILTER_ATTENUATION_DB", "FILTER_TRANSITION", "lowpass_kernel", "zero_phase_fir",
    "trajectory_bandwidth",
    # the samples
    "CUTOFF_FACTOR", "CUTOFF_MAX_FRACTION", "FORCE_MODES", "REVERSAL_WINDOW_FACTOR",
    "VELOCITY_SOURCES", "Regression",
    "prepare",
    # least squares
    "COND_WARNING", "KIND_UNITS", "NUMERICAL_FLOOR", "POOR_RELATIVE_SE", "Identification",
    "base_regressor",
    "force_units", "parameter_units", "identify", "least_squares",
    # physically consistent parameters
    "Consistent", "physical_constraints", "pseudo_inertia_constraints",
    "consistent_parameters",
    # their file
    "save_parameters", "load_parameters",
    # validation
    "Validation", "validate", "validation_figure",
    # all of it from a file
    "identify_log",
]
