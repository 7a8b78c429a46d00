"""The controller's settings: the variant, its gains and the adaptive law's Gamma."""

from __future__ import annotations

from dataclasses import dataclass

VARIANTS = ("smc", "high_gain", "high_frequency")
EPSDDOT_MODES = ("backward_difference", "zero")
PARAMETER_SETS = ("standard", "base")
#: AS-SMC's robust term: rho S/norm(S) (Euclidean norm) or rho sign(S_i) per component.
SMC_NORMS = ("euclidean", "componentwise")
#: How the controllers map their task force to actuator efforts (PRM_DISTRIBUTION_* of
#: prm_distribute.h, in order): the minimum-norm pseudo-inverse, or within limits and a preload.
DISTRIBUTIONS = ("pseudo-inverse", "limits")


@dataclass(frozen=True)
class ControllerGains:
    """The controller's settings (docs/model.md section 6).

    Parameters
    ----------
    variant : {"smc", "high_gain", "high_frequency"}
        The robust term: AS-SMC, AS-High-Gain, AS-High-Frequency.
    P, Q : tuple of 3 floats
        Synchronization gains (diagonal; Q in 1/s).
    K : tuple of 3 floats
        Feedback gain on S (diagonal; N s/m, N m s/rad).
    Lambda : tuple of 3 floats
        Sliding-surface gain (diagonal; 1/s).
    rho : float
        Robust gain (N, N m).
    delta : float
        Boundary term of AS-High-Gain and AS-High-Frequency.
    Gamma : tuple of floats
        Adaptation gain (diagonal), 36 values in the order of `THETA_NAMES`.
    epsddot : {"backward_difference", "zero"}
        How the second derivative of eps is estimated.
    smc_s_min : float
        Guard of the AS-SMC switching term at S = 0.
    parameters : {"standard", "base"}, optional
        Adapt the 36 standard or the 18 base parameters.
    actuator_parameters : {"adapt", "fixed", "none"}, optional
        A robot with actuator models (friction, rotor inertia; docs/robots.md): their
        parameters adapt, are held at the initial estimate, or are left out of the model.
    Gamma_actuator, Gamma_damping : tuple of float, optional
        Their adaptation gains (Ia, Fv, Fc, Fo) and (Db, Dp), as given (None: defaults).
    distribution : {"pseudo-inverse", "limits"}, optional
        How the task force becomes actuator efforts (docs/redundancy.md).
    preload, force_min : tuple of float, optional
        With "limits": the efforts the norm is measured from, and the lower limits (one per
        actuator; None: 0 and -force_max).

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.controller.variant, cfg.controller.K, len(cfg.controller.Gamma)
    ('smc', (600.0, 300.0, 300.0), 36)
    """

    variant: str
    P: tuple[float, float, float]
    Q: tuple[float, float, float]
    K: tuple[float, float, float]
    Lambda: tuple[float, float, float]
    rho: float
    delta: float
    Gamma: tuple[float, ...]  # 36 values, parameter order of THETA_NAMES
    epsddot: str
    smc_s_min: float
    parameters: str = "standard"  # adapt the 36 standard or the 18 base parameters
    #: Leakage of the adaptive law (1/s): theta_hat_dot = Gamma Y^T S - sigma (theta_hat -
    #: theta_hat(0)); 0 is the paper's law.
    sigma: float = 0.0
    smc_norm: str = "euclidean"   # AS-SMC: S/|S| ("euclidean") or sign(S_i) ("componentwise")
    #: The actuators' and passive joints' parameters (friction, rotor inertia): adapted
    #: ("adapt"), compensated at their initial estimate ("fixed") or left out ("none");
    #: prm_sync.theta_layout.ACTUATOR_MODES
    actuator_parameters: str = "adapt"
    #: Their gains as given ((Ia, Fv, Fc, Fo) and (Db, Dp)); None: the defaults of
    #: prm_sync.theta_layout.expand_gamma (already in Gamma)
    Gamma_actuator: tuple[float, ...] | None = None
    Gamma_damping: tuple[float, ...] | None = None
    #: How u becomes tau_a: DISTRIBUTIONS; with "limits", the preload and the lower limits
    #: (one per actuator; None: 0 and -force_max)
    distribution: str = "pseudo-inverse"
    preload: tuple[float, ...] | None = None
    force_min: tuple[float, ...] | None = None
