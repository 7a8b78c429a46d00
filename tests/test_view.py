"""The robot in 3-D: the drawing (prm_sync.drawing), the animation of a run (prm_sync.animate,
``prm-sync animate``) and the meshcat viewer (prm_sync.viewer).

The references are independent of the code generator (tests/view_reference.py): each point
from the description's geometry in numpy (the pose by evaluating the description's own
expressions, P = p + R a_A, a crank's elbow and a slider's joint from their loop equations of
the limb's branch). Checked against it:

- the emitted ``joint_points`` kernel (the CasADi Function the generator turns into C) of
  every description in examples/robots/ and the built-in robot, at sampled poses;
- the drawing's lines, markers and platform polygon, for every description (drawn from the
  symbolic kernel: `SymbolicModel`) and for compiled models (the built-in 2RPU-2SPR, the 3-RPS
  and the Delta: the C kernel through `prm_sync.Model.joint_points`), and the lengths of the
  links drawn against the description's (arm, rod, link, width, limb length);
- the animation's frames (their points, captions, number read back with Pillow) and the
  meshcat scene's transforms (a window that records the commands: no server, no browser).

The compiled 3-RPS and Delta are built once into build/test-models/ (tests/example_robots.py,
shared with the other test files; 5 s and 4 s of CPU on this machine when not there yet).
"""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import view_reference as ref
from example_robots import robot

from prm_sync import Model, ModelError, SimulationResult, config, simulate
from prm_sync.animate import frames
from prm_sync.cli import build_parser, main
from prm_sync.drawing import RobotDrawing, draw_robot

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
#: The descriptions of examples/robots/ (not their scenarios or sweeps), and the built-in.
DESCRIPTIONS = ["builtin"] + sorted(p.stem for p in ROBOTS.glob("*.toml")
                                    if not p.stem.endswith(("_config", "_sweep")))
#: Compiled models whose C kernel is drawn: the built-in, a prismatic and a Delta.
COMPILED = ["builtin", "3rps", "delta"]
TOL = 1e-12  # m: the kernel against the reference (both double precision, m-sized)


def description(name: str):
    from prm_sync.codegen import description as d

    return d.from_config(config.load()) if name == "builtin" else d.load(ROBOTS / f"{name}.toml")


def sample_poses(desc, n: int, seed: int = 3, model=None) -> np.ndarray:
    """Poses uniform in the description's box where the reference is real (every limb
    reaches) and, given a model, that the model accepts."""
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in desc.coordinates])
    hi = np.array([c.upper for c in desc.coordinates])
    out = [np.array([c.home for c in desc.coordinates])]
    while len(out) < n:
        x = lo + (hi - lo) * rng.uniform(size=len(lo))
        pts, _ = ref.points(desc, x)
        if not all(np.all(np.isfinite(v)) for v in pts.values()):
            continue
        if model is not None:
            try:
                model.joint_points(x)
            except ModelError:
                continue
        out.append(x)
    return np.array(out)


class SymbolicModel:
    """What `draw_robot` takes of a `prm_sync.Model`, from a description's symbolic
    ``joint_points`` (the Function the generator emits to C): every description drawn
    without compiling it."""

    def __init__(self, desc) -> None:
        from prm_sync.codegen import joint_points, pipeline

        self.fn = pipeline.build(desc, only=("joint_points",), check=False) \
            .functions["joint_points"]
        points, links = joint_points.table(desc)
        self.joint_point_names = tuple(tuple(p.as_list()) for p in points)
        self.joint_links = tuple(links)
        self.task_coordinates = desc.coordinate_names
        self.coordinate_units = tuple(c.unit for c in desc.coordinates)
        self.library = SimpleNamespace(meta=SimpleNamespace(ROBOT=desc.name))
        self.n_x = desc.n_x

    def joint_points(self, X) -> np.ndarray:
        x = np.asarray(X, dtype=float)
        if x.ndim == 2:
            return np.array([self.joint_points(row) for row in x])
        return np.array(self.fn(x), dtype=float).reshape(len(self.joint_point_names), 3)


_SYMBOLIC: dict[str, SymbolicModel] = {}


def symbolic(name: str) -> SymbolicModel:
    if name not in _SYMBOLIC:
        _SYMBOLIC[name] = SymbolicModel(description(name))
    return _SYMBOLIC[name]


def compiled(name: str) -> Model:
    return Model() if name == "builtin" else robot(name)[1]


def check_drawing(d: RobotDrawing, model, desc, x) -> None:
    """The drawing's lines, markers and platform polygon at the reference's points, and each
    link drawn with the description's length."""
    pts, q = ref.points(desc, x)
    names = [n[0] for n in model.joint_point_names]
    assert set(names) == set(pts)  # the drawing's points are exactly the mechanism's
    expected = np.array([pts[n] for n in names])
    np.testing.assert_allclose(d.points, expected, rtol=0, atol=TOL)
    assert len(d.links) == len(model.joint_links)
    limbs = {limb.name: limb for limb in desc.limbs}
    for line, (i, j, kind) in zip(d.links, model.joint_links):
        drawn = np.array(line.get_data_3d()).T  # 2 x 3: its two ends
        np.testing.assert_allclose(drawn, expected[[i, j]], rtol=0, atol=TOL)
        limb = limbs[names[i].split(".")[0]]
        assert names[j].split(".")[0] == limb.name  # a link joins points of one limb
        length = float(np.linalg.norm(drawn[1] - drawn[0]))
        want = {"limb": q[limb.name], "crank": limb.arm, "rod": limb.length,
                "link": limb.length, "axle": limb.width}.get(kind)
        if want is not None:  # a slider's travel has no fixed length
            assert length == pytest.approx(want, abs=1e-12), (names[i], names[j], kind)
    # each point once among the markers, those of each joint type with its marker
    for joint, line in d.joints.items():
        idx = [k for k, n in enumerate(model.joint_point_names) if n[3] == joint]
        np.testing.assert_allclose(np.array(line.get_data_3d()).T, expected[idx], rtol=0,
                                   atol=TOL)
    assert sum(len(line.get_data_3d()[0]) for line in d.joints.values()) == len(names)
    # the platform polygon: its vertices are the platform's joints
    platform = [k for k, n in enumerate(model.joint_point_names) if n[2].startswith("platform")]
    if d.platform_vertices is not None:
        np.testing.assert_allclose(np.unique(d.platform_vertices, axis=0),
                                   np.unique(expected[platform], axis=0), rtol=0, atol=TOL)
    else:  # fewer than three platform joints not on one line (a point platform)
        assert np.linalg.matrix_rank(expected[platform] - expected[platform].mean(axis=0),
                                     tol=1e-9) < 2


# -- the kernel and the drawing against the geometry -------------------------------------------

@pytest.mark.parametrize("name", DESCRIPTIONS)
def test_kernel_points_equal_the_description_geometry(name):
    desc = description(name)
    model = symbolic(name)
    names = [n[0] for n in model.joint_point_names]
    for x in sample_poses(desc, 8):
        pts, _ = ref.points(desc, x)
        assert set(names) == set(pts)
        got = model.joint_points(x)
        np.testing.assert_allclose(got, np.array([pts[n] for n in names]), rtol=0, atol=TOL,
                                   err_msg=f"{name} at X = {x.tolist()}")


@pytest.mark.parametrize("name", DESCRIPTIONS)
def test_drawing_of_every_description(name):
    desc = description(name)
    model = symbolic(name)
    x0, x1 = sample_poses(desc, 2, seed=5)
    d = draw_robot(model, x0)
    check_drawing(d, model, desc, x0)
    assert d.ax.get_title().startswith(desc.name)
    d.update(x1)  # moved to another pose: the same artists, at the new points
    check_drawing(d, model, desc, x1)
    ghost = draw_robot(model, x0, ax=d.ax, ghost=True)
    check_drawing(ghost, model, desc, x0)
    assert all(line.get_alpha() < 1 and line.get_linestyle() == "--" for line in ghost.links)


@pytest.mark.parametrize("name", COMPILED)
def test_drawing_equals_the_compiled_kinematics(name):
    desc = description(name)
    model = compiled(name)
    assert model.joint_point_names == symbolic(name).joint_point_names
    poses = sample_poses(desc, 4, model=model)
    for x in poses:
        pts, q = ref.points(desc, x)
        check_drawing(draw_robot(model, x), model, desc, x)
        # the drawing's kinematics are the model's: its actuated coordinates too
        np.testing.assert_allclose(model.inverse_kinematics(x)[0],
                                   [q[limb.name] for limb in desc.limbs], rtol=0, atol=1e-12)
    # a batch of poses at once, as the animation computes them
    batch = model.joint_points(poses)
    for x, P in zip(poses, batch):
        np.testing.assert_array_equal(P, model.joint_points(x))


@pytest.mark.parametrize("name", ["builtin", "delta"])
def test_c_joint_points(name):
    """prm_joint_points of the C API: point k at points[3k .. 3k + 2] (row-major, the
    reference's), PRM_N_JOINT_POINTS rows, and the statuses of a pose function."""
    from prm_sync import Status

    model, desc = compiled(name), description(name)
    ffi, lib = model.ffi, model.lib
    assert lib.PRM_N_JOINT_POINTS == len(model.joint_point_names)
    x = sample_poses(desc, 2, seed=11, model=model)[1]
    X = ffi.new("double[]", list(x))
    out = ffi.new("double[]", 3 * lib.PRM_N_JOINT_POINTS)
    assert lib.prm_joint_points(model.c_model, X, out) == Status.OK
    pts, _ = ref.points(desc, x)
    np.testing.assert_allclose(np.array(ffi.unpack(out, 3 * lib.PRM_N_JOINT_POINTS)),
                               np.ravel([pts[n[0]] for n in model.joint_point_names]),
                               rtol=0, atol=TOL)
    n = ffi.NULL
    assert lib.prm_joint_points(n, X, out) == Status.ERR_NULL
    assert lib.prm_joint_points(model.c_model, n, out) == Status.ERR_NULL
    assert lib.prm_joint_points(model.c_model, X, n) == Status.ERR_NULL
    X[0] = float("nan")
    assert lib.prm_joint_points(model.c_model, X, out) == Status.ERR_NONFINITE
    with pytest.raises(ModelError, match="not finite") as exc:
        model.joint_points(np.array(ffi.unpack(X, desc.n_x)))
    assert exc.value.status == Status.ERR_NONFINITE


def test_robot_figure_is_a_figure_with_the_ghost():
    from matplotlib.figure import Figure

    from prm_sync.drawing import robot_figure

    model, desc = compiled("3rps"), description("3rps")
    x, x_d = sample_poses(desc, 2, seed=13, model=model)
    fig = robot_figure(model, x, X_d=x_d)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    ax = fig.axes[0]
    n = len(model.joint_links)
    k = len({m[3] for m in model.joint_point_names})  # marker lines, one per joint type
    names = [m[0] for m in model.joint_point_names]
    # drawn in order: the links and markers at X, then those of the ghost at X_d
    for lines, pose, style in ((ax.lines[:n], x, "-"), (ax.lines[n + k:2 * n + k], x_d, "--")):
        pts, _ = ref.points(desc, pose)
        for line, (i, j, _) in zip(lines, model.joint_links):
            assert line.get_linestyle() == style
            np.testing.assert_allclose(np.array(line.get_data_3d()).T,
                                       [pts[names[i]], pts[names[j]]], rtol=0, atol=TOL)
    assert fig._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"


def test_drawing_refuses_bad_input():
    model = Model()
    with pytest.raises(ModelError, match="X"):
        draw_robot(model, [0.75, 0.0])  # a pose of two coordinates
    with pytest.raises(ModelError):
        draw_robot(model, [0.75, 1.4, 0.0])  # alpha beyond alpha_max
    from matplotlib.figure import Figure

    with pytest.raises(ValueError, match="3-D axes"):
        draw_robot(model, [0.75, 0.0, 0.0], ax=Figure().add_subplot())
    d = draw_robot(model, [0.75, 0.0, 0.0])
    with pytest.raises(ModelError, match="shape"):
        d.update(points=np.zeros((3, 3)))


def test_workspace_box_holds_the_platform_origins():
    model = compiled("delta")
    lo, hi = model.workspace
    d = draw_robot(model, 0.5 * (lo + hi), workspace=True)
    edges = [line for line in d.ax.lines if line.get_linestyle() == ":"]
    assert len(edges) == 12
    corners = np.unique(np.vstack([np.array(e.get_data_3d()).T for e in edges]), axis=0)
    # the Delta's platform origin is its position x, y, z: the box is the workspace box
    np.testing.assert_allclose(corners.min(axis=0), lo, atol=1e-12)
    np.testing.assert_allclose(corners.max(axis=0), hi, atol=1e-12)


# -- the animation ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 1-s run of the built-in robot saved as `prm-sync simulate --out` does."""
    d = tmp_path_factory.mktemp("run")
    r = simulate(duration=1.0)
    assert r.ok, r.reason
    r.save(d / "smc.npz")
    return d


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_animation_of_a_one_second_run(run_dir, tmp_path):
    from PIL import Image

    out = tmp_path / "run.gif"
    fps = 8
    code, stdout, stderr = cli("animate", run_dir, "--out", out, "--fps", fps, "--dpi", 20)
    assert code == 0, stderr
    r = SimulationResult.load(run_dir / "smc.npz")
    # real time at 8 frames per second: the samples at 0, 1/8, 2/8, ... s of the run
    expected = int(np.floor((r.t[-1] - r.t[0]) * fps + 1e-9)) + 1
    assert expected == 8
    assert f"({expected} frames at 8 fps" in stdout
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == expected
        assert im.size == (round(5.5 * 20), round(5.0 * 20))
        # GIF frame delays are whole centiseconds: 125 ms is stored as 120 or 130
        assert im.info["duration"] == pytest.approx(1000 / fps, abs=10)
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]  # no temporary left


def test_animation_of_a_description_robot(tmp_path):
    """A Delta's run, simulated and animated from the command line with its configuration:
    the frames' points are the Delta's geometry at the run's poses."""
    from PIL import Image

    model = compiled("delta")
    cfg = ["--config", ROBOTS / "delta_config.toml", "--library", model.library.origin]
    code, _, stderr = cli("simulate", *cfg, "--duration", 0.4, "--controller", "smc",
                          "--out", tmp_path)
    assert code == 0, stderr
    out = tmp_path / "delta.gif"
    code, stdout, stderr = cli("animate", tmp_path, *cfg, "--out", out, "--fps", 10,
                               "--dpi", 20, "--workspace")
    assert code == 0, stderr
    with Image.open(out) as im:
        assert im.n_frames == 4  # 0, 0.1, 0.2 and 0.3 s of a 0.4-s run
    r = SimulationResult.load(tmp_path / "smc.npz")
    f = frames(r, model, fps=10)
    desc = description("delta")
    names = [n[0] for n in model.joint_point_names]
    for k, i in enumerate(f.index):
        pts, _ = ref.points(desc, r.X[i])
        np.testing.assert_allclose(f.measured[k], [pts[n] for n in names], rtol=0, atol=TOL)
    assert "x +" in f.captions[1] or "x -" in f.captions[1]


def test_frames_hold_the_poses_and_errors(run_dir):
    r = SimulationResult.load(run_dir / "smc.npz")
    desc = description("builtin")
    f = frames(r, Model(), fps=4)
    assert f.index.tolist() == [0, 250, 500, 750]
    np.testing.assert_array_equal(f.t, r.t[f.index])
    for k, i in enumerate(f.index):
        for what, P in (("X", f.measured[k]), ("X_d", f.desired[k])):
            pts, _ = ref.points(desc, getattr(r, what)[i])
            np.testing.assert_allclose(P, [pts[n[0]] for n in Model().joint_point_names],
                                       rtol=0, atol=TOL)
        # the caption: the time and X_d - X in mm and mrad, as printed
        caption = f.captions[k]
        assert caption.startswith(f"t = {r.t[i]:.3f} s")
        shown = [float(v) for v in re.findall(r"([+-]\d+\.\d+) m(?:m|rad)", caption)]
        np.testing.assert_allclose(shown, 1e3 * (r.X_d[i] - r.X[i]), rtol=0, atol=6e-4)
        assert re.findall(r"(\w+) [+-]\d", caption) == ["z", "alpha", "beta"]
    assert frames(r, Model(), stride=300).index.tolist() == [0, 300, 600, 900]


def test_mp4_with_ffmpeg(run_dir, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")  # the extra video
    out = tmp_path / "run.mp4"
    code, stdout, stderr = cli("animate", run_dir / "smc.npz", "--out", out, "--stride", 400,
                               "--dpi", 20)
    assert code == 0, stderr
    assert out.read_bytes()[4:8] == b"ftyp"
    n, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n == 3  # samples 0, 400 and 800


def test_mp4_without_ffmpeg_is_a_clear_error(run_dir, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    code, _, stderr = cli("animate", run_dir, "--out", tmp_path / "run.mp4")
    assert code == 2
    assert stderr.startswith("error: ") and "ffmpeg" in stderr and "prm-sync[video]" in stderr
    assert "Traceback" not in stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_inputs_are_clear_errors(run_dir, tmp_path):
    def error(*args):
        code, _, stderr = cli("animate", *args)
        assert code == 2 and stderr.startswith("error: ") and "Traceback" not in stderr, stderr
        return stderr

    gif = tmp_path / "run.gif"
    assert "no such file" in error(tmp_path / "missing.npz", "--out", gif)
    assert "missing.npz" in error(tmp_path / "missing.npz", "--out", gif)
    msg = error(run_dir, "--out", tmp_path / "run.avi")
    assert "--out" in msg and "'.avi'" in msg and ".gif" in msg
    assert "--out" in error(run_dir, "--out", tmp_path / "nowhere" / "run.gif")
    assert "no controller's run" in error(tmp_path, "--out", gif)
    assert "high_gain" in error(run_dir, "--controller", "high_gain", "--out", gif)
    (tmp_path / "bad.npz").write_bytes(b"not a result")
    assert "bad.npz" in error(tmp_path / "bad.npz", "--out", gif)
    msg = error(run_dir, "--out", gif, "--config", tmp_path / "nope.toml")
    assert "nope.toml" in msg and "cannot read configuration" in msg
    # a run of the 2RPU-2SPR animated with the Delta's model
    model = compiled("delta")
    msg = error(run_dir, "--out", gif, "--config", ROBOTS / "delta_config.toml",
                "--library", model.library.origin)
    assert "task coordinates (z, alpha, beta)" in msg and "Delta" in msg and "--config" in msg
    # a pose the model refuses: named by its sample and time
    r = SimulationResult.load(run_dir / "smc.npz")
    r.series["X"][500, 1] = 1.4  # alpha beyond alpha_max
    r.save(tmp_path / "refused.npz")
    msg = error(tmp_path / "refused.npz", "--out", gif, "--fps", 4)
    assert "refused.npz: sample 500 (t = 0.5 s): X = " in msg
    assert not gif.exists()
    for bad in (["--fps", "0"], ["--fps", "x"], ["--stride", "0"], ["--dpi", "-3"]):
        with pytest.raises(SystemExit) as exc, contextlib.redirect_stderr(io.StringIO()) as e:
            main(["animate", str(run_dir), "--out", str(gif), *bad])
        assert exc.value.code == 2 and bad[0] in e.getvalue()


def test_an_interrupted_animation_leaves_the_old_file(run_dir, tmp_path, monkeypatch):
    out = tmp_path / "run.gif"
    out.write_bytes(b"the previous animation")
    calls = []

    def interrupted(self, X=None, *, points=None):
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
    monkeypatch.setattr(RobotDrawing, "update", interrupted)
    code, _, stderr = cli("animate", run_dir, "--out", out, "--fps", 5, "--dpi", 20)
    assert code == 130 and len(calls) == 5
    assert out.read_bytes() == b"the previous animation"
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


def test_every_option_has_help_and_its_default():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    animate = sub.choices["animate"]
    for action in animate._actions:
        if action.dest == "help":
            continue
        assert action.help, action.dest
        if action.option_strings:
            assert "default" in action.help or action.required, action.option_strings


# -- the meshcat viewer -------------------------------------------------------------------------

class Recorder:
    """A meshcat window that keeps the commands instead of sending them to a server."""

    def __init__(self) -> None:
        self.sent: list[dict] = []

    def send(self, command) -> None:
        self.sent.append(command.lower())


def _ends(T: np.ndarray) -> np.ndarray:
    """The ends of a unit cylinder along y placed by T (2 x 3)."""
    return np.array([(T @ [0.0, h, 0.0, 1.0])[:3] for h in (-0.5, 0.5)])


def _from_tracks(position, quaternion, scale) -> np.ndarray:
    x, y, z, w = quaternion  # three.js' order
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3] = R @ np.diag(scale)
    T[:3, 3] = position
    return T


@pytest.mark.parametrize("name", ["builtin", "delta"])
def test_viewer_scene_places_the_parts_at_the_points(name):
    meshcat = pytest.importorskip("meshcat")  # the extra viewer
    from prm_sync.viewer import parts, show

    model, desc = compiled(name), description(name)
    x, x_d = sample_poses(desc, 2, seed=7, model=model)
    window = Recorder()
    show(model, x, X_d=x_d, vis=meshcat.Visualizer(window=window), prefix="robot3d")
    names = [n[0] for n in model.joint_point_names]
    transforms = {c["path"]: np.array(c["matrix"], float).reshape(4, 4).T
                  for c in window.sent if c["type"] == "set_transform"}
    objects = {c["path"]: c["object"] for c in window.sent if c["type"] == "set_object"}
    assert window.sent[0] == {"type": "delete", "path": "/meshcat/robot3d"}
    for what, pose, opacity in (("robot", x, 1.0), ("desired", x_d, 0.3)):
        pts, _ = ref.points(desc, pose)
        P = np.array([pts[n] for n in names])
        items = parts(model, P)
        n_links = len(model.joint_links)
        assert sum(p.path.startswith("links/") for p in items) == n_links
        assert sum(p.kind == "sphere" for p in items) == len(names)
        for part in items:
            path = f"/meshcat/robot3d/{what}/{part.path}"
            T = transforms[path]
            assert objects[path]["materials"][0]["opacity"] == opacity
            if part.kind == "sphere":
                np.testing.assert_allclose(T[:3, 3], P[part.a], rtol=0, atol=TOL)
            else:
                np.testing.assert_allclose(_ends(T), P[[part.a, part.b]], rtol=0, atol=TOL)
        for n, (i, j, _) in enumerate(model.joint_links):  # a cylinder per link, its ends
            T = transforms[f"/meshcat/robot3d/{what}/links/{n}"]
            np.testing.assert_allclose(_ends(T), P[[i, j]], rtol=0, atol=TOL)


def test_viewer_animation_of_a_run(run_dir):
    meshcat = pytest.importorskip("meshcat")
    from prm_sync.viewer import play

    r = SimulationResult.load(run_dir / "smc.npz")
    model, desc = Model(), description("builtin")
    window = Recorder()
    play(r, model, vis=meshcat.Visualizer(window=window), fps=4, repetitions=2)
    (anim,) = [c for c in window.sent if c["type"] == "set_animation"]
    assert anim["options"] == {"play": True, "repetitions": 2}
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    idx = [0, 250, 500, 750]  # real time at 4 frames per second
    for what, series in (("robot", r.X), ("desired", r.X_d)):
        for n, (i, j, _) in enumerate(model.joint_links):
            clip = clips[f"/meshcat/prm_sync/{what}/links/{n}"]
            assert clip["fps"] == 4
            tracks = {t["name"]: t["keys"] for t in clip["tracks"]}
            assert [k["time"] for k in tracks[".position"]] == [0, 1, 2, 3]
            for k, sample in enumerate(idx):
                pts, _ = ref.points(desc, series[sample])
                T = _from_tracks(*(tracks[f".{p}"][k]["value"]
                                   for p in ("position", "quaternion", "scale")))
                names = [m[0] for m in model.joint_point_names]
                np.testing.assert_allclose(_ends(T), [pts[names[i]], pts[names[j]]],
                                           rtol=0, atol=1e-9)


def test_viewer_without_meshcat_names_the_extra(monkeypatch):
    from prm_sync.viewer import show

    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(ModelError, match=r"prm-sync\[viewer\]"):
        show(Model(), [0.75, 0.0, 0.0])


def test_meshcat_is_imported_by_the_viewer_only():
    code = ("import sys, prm_sync, prm_sync.cli, prm_sync.drawing, prm_sync.animate, "
            "prm_sync.viewer\n"
            "assert not [m for m in sys.modules if m.split('.')[0] in "
            "('meshcat', 'imageio_ffmpeg')], 'imported'\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
