"""An independent reference of a mechanism's points at a pose, from its description's geometry.

Written from the description's definitions (docs/robots.md, the module docstring of
prm_sync.codegen.joints) in numpy, without the code generator: the pose p(X), R(X) by
evaluating the description's own expression text with numpy's functions (R the product of
the elementary rotations, intrinsic), each platform joint P = p + R a_A, each base joint b; a
slider's joint c = b + rho e with rho the root of |P - b - rho e| = l of the limb's branch; a
crank's elbow c = b + arm (cos q r0 + sin q (u x r0)) with q from |P - c| = l of the limb's
branch; a Delta's rod ends c +- w/2 u and P +- w/2 u (its platform does not turn). Only the
parsed numbers of the description (limb.base, limb.platform, the axes, lengths and branches)
are taken from `prm_sync.codegen.description`.
"""

from __future__ import annotations

import numpy as np

#: The functions and constant of a description's pose expressions, in numpy.
NUMPY = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "sqrt": np.sqrt, "atan2": np.arctan2,
         "pi": np.pi}


def elementary(axis: str, angle: float) -> np.ndarray:
    """The rotation by angle about the fixed x, y or z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def pose(desc, x) -> tuple[np.ndarray, np.ndarray]:
    """p(X) and R(X) by evaluating the description's expressions with numpy."""
    env = dict(NUMPY)
    env.update(zip(desc.coordinate_names, (float(v) for v in x)))

    def ev(text: str) -> float:
        return float(eval(text, {"__builtins__": {}}, env))  # noqa: S307 (the test's own files)

    for name, text in desc.defines:
        env[name] = ev(text)
    p = np.array([ev(e) for e in desc.position])
    if desc.matrix is not None:
        R = np.array([[ev(e) for e in row] for row in desc.matrix])
    else:
        R = np.eye(3)
        for axis, angle in desc.rotation or ():
            R = R @ elementary(axis, ev(angle))
    return p, R


def points(desc, x) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """The mechanism's points at X by name ("platform", "<limb>.<kind>") and each limb's
    actuated coordinate q (a limb length, a slider's travel, a crank angle)."""
    p, R = pose(desc, x)
    out = {"platform": p}
    q: dict[str, float] = {}
    for limb in desc.limbs:
        n, t = limb.name, limb.type
        b = np.array(limb.base, float)
        P = p + R @ np.array(limb.platform, float)
        out[f"{n}.base"], out[f"{n}.platform"] = b, P
        w = P - b
        if t.rotary:
            u, r0 = np.array(limb.base_axis, float), np.array(limb.arm_axis, float)
            v0 = np.cross(u, r0)
            A, B = w @ r0, w @ v0
            K = (w @ w + limb.arm ** 2 - limb.length ** 2) / (2 * limb.arm)
            angle = np.arctan2(B, A) + limb.branch * np.arccos(K / np.hypot(A, B))
            angle = float(np.angle(np.exp(1j * angle)))  # in (-pi, pi]
            c = b + limb.arm * (np.cos(angle) * r0 + np.sin(angle) * v0)
            out[f"{n}.elbow"], q[n] = c, angle
            if t.chain == "parallelogram":
                h = 0.5 * limb.width * u
                out[f"{n}.elbow_a"], out[f"{n}.elbow_b"] = c + h, c - h
                out[f"{n}.platform_a"], out[f"{n}.platform_b"] = P + h, P - h
        elif t.slider:
            e = np.array(limb.slider_axis, float)
            rho = w @ e + limb.branch * np.sqrt((w @ e) ** 2 - w @ w + limb.length ** 2)
            out[f"{n}.slider"], q[n] = b + rho * e, float(rho)
        else:
            q[n] = float(np.linalg.norm(w))
    return out, q
