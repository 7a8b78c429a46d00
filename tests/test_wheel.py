"""The built wheel, as a user gets it: sdist -> wheel -> a fresh virtual environment, used
from an empty directory outside the repository.

- the wheel and the sdist hold one package, its C, and the examples (package data);
- ``prm-sync examples DIR`` copies the examples; every tutorial (examples/tutorial_*.py, by
  glob) runs from that copy;
- the README's shell commands (the lines of its ```sh blocks that start with ``prm-sync``)
  run there, but for those `EXCLUDED` names with the reason;
- the C examples build and run against an exported kit of the 3-RPS
  (`make -C examples KIT=DIR`).

The wheel is built and installed once per session of this module (49 s with the codegen,
sweep and design extras); the tutorials and the README commands share one model cache. The
whole module took 175 s of one worker of `make test` on the idle 2-core machine (2026-12-25).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from test_examples import WRITES

from prm_sync.cli_tools import EXAMPLE_PATTERNS, example_files

EXAMPLES = ROOT / "examples"
TUTORIALS = sorted(p.name for p in EXAMPLES.glob("tutorial_*.py"))
#: README commands not run here: a pattern (re.search on the command line) -> the reason.
#: Each pattern must still match a README command (test_readme_exclusions_are_current).
EXCLUDED = {
    r"^prm-sync sweep examples/sweep_noise\.toml":
        "90 runs of 8 s (a minute of both cores); a sweep from the wheel runs in "
        "tutorial_sweep.py, and it exits 1 by design (its noise-80 runs saturate)",
    r"^prm-sync sweep-figures results/sweep\.csv": "needs the table of the sweep above",
    r"^prm-sync sweep-export results/sweep\.sqlite":
        "needs a sweep's SQLite table and the parquet extra (pyarrow)",
    r"^prm-sync study\b": "dozens of 8-s runs (minutes); tests/test_claims.py runs it",
    r"^prm-sync excitation\b": "IPOPT, 30-100 s; tests/test_identification.py designs one",
    r"--config my\.toml\b": "my.toml is a placeholder (the README's Python block with "
                             "my_robot.toml generates one; test_c_examples_from_the_wheel "
                             "exports the 3-RPS's kit)",
    r"^prm-sync export DIR\b": "DIR is a placeholder (`prm-sync export kit/` runs)",
    r"6ups_config\.toml": "the 6-UPS's kernels take minutes to compile",
}
#: README commands the `workdir` fixture has run already (a second run would find examples/
#: not empty).
SETUP = ("prm-sync examples examples",)
#: README commands that exit non-zero by design: command -> (exit code, text of stderr).
EXPECTED_EXIT = {
    # the scenario's noise-40 run of AS-High-Frequency exceeds force_max at t = 1.3 s
    "prm-sync demo --config examples/robots/3rps_config.toml --out out/3rps":
        (1, "stopped early (PRM_ERR_SATURATED)"),
}


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def readme_commands() -> list[str]:
    """The README's ``prm-sync`` command lines (```sh blocks), comments and optional
    ``[...]`` parts removed, in order."""
    out = []
    for block in re.findall(r"```sh\n(.*?)```", (ROOT / "README.md").read_text(), re.S):
        for line in block.splitlines():
            line = re.sub(r"\s*\[[^\]]*\]", "", line.split("#")[0]).strip()
            if line.startswith("prm-sync"):
                out.append(line)
    return out


def shipped_examples() -> set[str]:
    """The example files the repository holds (git's list; else the folder, build outputs
    aside), relative to examples/: what the wheel must ship."""
    res = run(["git", "-C", str(ROOT), "ls-files", "examples"]) if shutil.which("git") \
        else None
    if res is not None and res.returncode == 0 and res.stdout.strip():
        names = {line.removeprefix("examples/") for line in res.stdout.splitlines()}
    else:
        names = {p.relative_to(EXAMPLES).as_posix() for p in EXAMPLES.rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts and "bin" not in p.parts}
    return names - {"__init__.py"}


# -- what ships ----------------------------------------------------------------------------

def test_the_example_patterns_are_pyprojects_and_cover_the_examples():
    """One list of patterns: the package data of pyproject.toml is EXAMPLE_PATTERNS (*.py are
    modules by setuptools' rule), and every file of examples/ the repository holds matches."""
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert data["package-dir"]["prm_sync.examples"] == "examples"
    assert "prm_sync.examples" in data["packages"]
    assert set(data["package-data"]["prm_sync.examples"]) | {"*.py"} == set(EXAMPLE_PATTERNS)
    assert set(example_files()) == shipped_examples()
    assert {"robots/3rps.toml", "robots/3rps_config.toml", "excitation.toml", "Makefile",
            "control_loop.c", "embedded_loop.c", "sweep_noise.toml"} <= shipped_examples()


def excluded(line: str) -> bool:
    return line in SETUP or any(re.search(p, line) for p in EXCLUDED)


def test_readme_exclusions_are_current():
    commands = readme_commands()
    assert len(commands) >= 10, commands
    stale = [p for p in EXCLUDED if not any(re.search(p, c) for c in commands)]
    assert not stale, f"exclusions that match no README command: {stale}"
    assert all(c in commands and not excluded(c) for c in EXPECTED_EXIT)
    assert sum(not excluded(c) for c in commands) >= 8  # most of them run


# -- sdist -> wheel -> fresh environment --------------------------------------------------------

#: The models this module compiles (the wheel's built-in one, those the README and the
#: tutorials generate) have the baseline kernels only: the x86-64-v3 build of the run-time
#: dispatch doubles every compile, and tests/test_dispatch.py tests it.
NO_DISPATCH = {"PRM_SYNC_DISPATCH": "0"}

@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel built from the sdist, installed with the codegen and sweep extras (the
    tutorials use both) and the design extra (scipy: test_design_from_the_wheel) into a new
    venv."""
    pytest.importorskip("build")
    tmp = tmp_path_factory.mktemp("package")
    dist = tmp / "dist"
    res = run([sys.executable, "-m", "build", "--sdist", "--outdir", str(dist), str(ROOT)])
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (sdist,) = dist.glob("prm_sync-*.tar.gz")
    res = run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(sdist)],
              env=dict(os.environ, **NO_DISPATCH))
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (wheel,) = dist.glob("prm_sync-*.whl")
    venv = tmp / "venv"
    assert run([sys.executable, "-m", "venv", str(venv)]).returncode == 0
    res = run([str(venv / "bin" / "pip"), "install", "--quiet", "--disable-pip-version-check",
               f"{wheel}[codegen,sweep,design]"])
    assert res.returncode == 0, res.stderr[-3000:]
    return {"sdist": sdist, "wheel": wheel, "bin": venv / "bin", "tmp": tmp}


def user_env(installed, cache: Path) -> dict[str, str]:
    """A user's shell with the venv active: its commands first on PATH, no PYTHONPATH, a
    model cache of its own, figures without a display."""
    env = dict(os.environ, PRM_SYNC_CACHE=str(cache), MPLBACKEND="Agg",
               PATH=f"{installed['bin']}{os.pathsep}{os.environ['PATH']}", **NO_DISPATCH)
    env.pop("PYTHONPATH", None)
    return env


@pytest.fixture(scope="module")
def workdir(installed, tmp_path_factory):
    """An empty directory where `prm-sync examples examples` was run, and the environment
    (one model cache for every test here)."""
    where = tmp_path_factory.mktemp("user")
    env = user_env(installed, tmp_path_factory.mktemp("cache"))
    res = run(["prm-sync", "examples", "examples"], cwd=where, env=env, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "copied" in res.stdout
    return where, env, installed["bin"]


def test_wheel_installs_one_top_level_package(installed):
    with zipfile.ZipFile(installed["wheel"]) as z:
        names = {n.split("/")[0] for n in z.namelist()}
        top = z.read(next(n for n in z.namelist() if n.endswith("top_level.txt"))).decode() \
            if any(n.endswith("top_level.txt") for n in z.namelist()) else "prm_sync\n"
        members = z.namelist()
    assert {n for n in names if not n.endswith(".dist-info")} == {"prm_sync"}
    assert top.split() == ["prm_sync"]
    for needed in ("prm_sync/c/prm.h", "prm_sync/c/prm_control.c",
                   "prm_sync/generated/prm_meta.json", "prm_sync/generated/prm_kernels.c",
                   "prm_sync/config/robot.toml",
                   # the kit's C++ wrapper and CMake package (tests/test_cxx.py)
                   "prm_sync/cpp/prm.hpp", "prm_sync/templates/package-config.cmake.in",
                   "prm_sync/templates/controller_example.cpp.in",
                   "prm_sync/py.typed"):  # PEP 561: type checkers read the package's hints
        assert needed in members, needed
    assert not any(m.startswith("prm_sync/bench") for m in members)
    # the compiled extensions: the built-in model (cffi) and the fast caller
    assert any(m.startswith("prm_sync/_prm.") for m in members)
    assert any(m.startswith("prm_sync/_fastcall.") for m in members)
    # the examples, exactly the repository's
    in_wheel = {m.removeprefix("prm_sync/examples/") for m in members
                if m.startswith("prm_sync/examples/")}
    assert in_wheel - {"__init__.py"} == shipped_examples()
    with tarfile.open(installed["sdist"]) as t:
        files = {"/".join(n.split("/")[1:]) for n in t.getnames()}
    assert {"runtime/c/prm.h", "runtime/c/prm_batch.h", "generated/prm_kernels.h",
            "generated/prm_meta.json", "docs/model.md", "LICENSE",
            "runtime/ext/_fastcall.c", "runtime/cpp/prm.hpp"} <= files
    assert {f"examples/{n}" for n in shipped_examples()} <= files


def test_the_installed_package_works_outside_the_tree(installed, tmp_path):
    bin_ = installed["bin"]
    env = dict(os.environ, PRM_SYNC_CACHE=str(tmp_path / "cache"))
    env.pop("PYTHONPATH", None)

    def cli(*args, ok=0):
        res = run([str(bin_ / "prm-sync"), *args], cwd=tmp_path, env=env, timeout=600)
        assert res.returncode == ok, f"prm-sync {' '.join(args)}:\n{res.stdout}\n{res.stderr}"
        return res.stdout

    from prm_sync import __version__

    assert cli("--version").strip() == f"prm-sync {__version__}"
    assert "operation counts" in cli("model")
    out = cli("simulate", "--duration", "0.5", "--controller", "high_frequency",
              "--out", "runs")
    assert "completed" in out and (tmp_path / "runs" / "high_frequency.npz").exists()
    # the run drawn in 3-D (docs/viewing.md): 0 and 0.25 s of it at 4 frames per second
    out = cli("animate", "runs", "--controller", "high_frequency", "--out", "run.gif",
              "--fps", "4", "--dpi", "20")
    assert out.startswith("wrote run.gif (2 frames")
    from PIL import Image

    with Image.open(tmp_path / "run.gif") as im:
        assert im.n_frames == 2
    res = run([str(bin_ / "python"), "-m", "prm_sync", "identify", "runs/high_frequency.npz"],
              cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert "m_platform" in res.stdout
    # the run's time series as data: CSV with nothing more; Parquet needs pyarrow (an extra)
    out = cli("series", "runs/high_frequency.npz", "--out", "runs/hf.csv", "-q")
    assert out.startswith("wrote runs/hf.csv (500 samples, ")
    assert (tmp_path / "runs" / "hf.csv").read_text().startswith("t [s],X_z [m],X_alpha [rad],")
    has_arrow = run([str(bin_ / "python"), "-c", "import pyarrow"], cwd=tmp_path,
                    env=env).returncode == 0
    res = run([str(bin_ / "prm-sync"), "series", "runs/high_frequency.npz", "--out",
               "runs/hf.parquet"], cwd=tmp_path, env=env)
    if has_arrow:
        assert res.returncode == 0, res.stderr
    else:
        assert res.returncode == 2 and res.stderr.startswith("error: --out runs/hf.parquet: ")
        assert "pip install 'prm-sync[parquet]'" in res.stderr and "Traceback" not in res.stderr
    code = ("from prm_sync import simulate\nimport prm_sync, sys\n"
            "r = simulate(duration=0.2, parameters='base')\n"
            "assert r.ok and r.beta_hat.shape[1] == r.base_P.shape[0], r.reason\n"
            # the wheel's lane kernels: runs in lockstep, each its single run to rounding
            "import numpy as np\nfrom prm_sync import simulate_many\n"
            "runs = [dict(duration=0.05, variant=v) for v in ('smc', 'high_gain', 'smc')]\n"
            "for a, kw in zip(simulate_many(runs), runs):\n"
            "    np.testing.assert_allclose(a.tau_a, simulate(**kw).tau_a, rtol=1e-9)\n"
            # the wheel's fast caller serves the single-state calls
            "from prm_sync import Model\nm = Model()\nassert m._fastcall\n"
            "X = np.array([0.75, 0.01, 0.0])\n"
            "assert np.array_equal(m.mass_matrix(X), m.mass_matrix(X[None])[0])\n"
            # the wheel's force distribution with limits (prm_distribute.c), and in a run
            "from prm_sync.distribute import distribute_at\n"
            "d = distribute_at(m, [0.75, 0, 0], m.gravity([0.75, 0, 0]), tau_min=0.0,\n"
            "                  preload=[-100.0, 100.0, -100.0, 100.0])\n"
            "assert d.active == 2 and d.tau.min() == 0.0, d\n"
            "r = simulate(duration=0.05, distribution='limits', force_min=-2000.0)\n"
            "assert r.ok and r.tau_a.min() >= -2000.0, r.reason\n"
            "print(prm_sync.__file__)")
    res = run([str(bin_ / "python"), "-c", code], cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert str(ROOT) not in res.stdout and "site-packages" in res.stdout
    # Another geometry: generate, compile, load from the cache and from the directory.
    raw = (ROOT / "robotconfig" / "robot.toml").read_text()
    (tmp_path / "my.toml").write_text(raw.replace("r_a = 0.2 ", "r_a = 0.21"))
    res = run([str(bin_ / "python"), "-c", "from prm_sync import Model; Model('my.toml')"],
              cwd=tmp_path, env=env)
    assert res.returncode == 1 and "prm-sync generate --config my.toml" in res.stderr
    cli("generate", "--config", "my.toml", "--out", "mymodel", "--derivatives")
    code = ("from prm_sync import Model\nm = Model('my.toml')\nprint(m.library.origin)\n"
            # a generated model has the fast caller's trampolines too
            "import numpy as np\nX = np.array([0.75, 0.0, 0.0])\nassert m._fastcall\n"
            "assert np.array_equal(m.inverse_kinematics(X)[0], m.inverse_kinematics([X]).q[0])\n"
            # the generated model's points for the drawing: the platform origin first
            "assert np.allclose(m.joint_points(X)[0], [0, 0, 0.75])\n"
            # generated with --derivatives: dXddot/dF = M^-1
            "d = m.forward_dynamics_derivatives(X, [0, 0, 0], [90.0, 0, 0])\n"
            "assert np.allclose(d.dXddot_dF @ m.mass_matrix(X), np.eye(3))\n"
            "print(Model('my.toml', library='mymodel').inverse_kinematics([0.75, 0, 0])[0]"
            ".tolist())")
    res = run([str(bin_ / "python"), "-c", code], cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    origin, q = res.stdout.splitlines()
    assert origin == str(tmp_path / "mymodel")
    # The limb lengths of the new geometry, from the definition (docs/model.md section 2).
    r_a, r_b, z = 0.21, 0.339, 0.75
    np.testing.assert_allclose(np.array(q.strip("[]").split(","), float),
                               np.hypot(r_b - r_a, z), rtol=1e-15, atol=0)


# -- the examples from the wheel -------------------------------------------------------------

def test_examples_command_copies_the_shipped_examples(installed, workdir, tmp_path):
    where, env, _ = workdir
    copied = {p.relative_to(where / "examples").as_posix()
              for p in (where / "examples").rglob("*") if p.is_file()}
    assert copied == shipped_examples()
    for name in copied:  # byte for byte the repository's
        assert (where / "examples" / name).read_bytes() == (EXAMPLES / name).read_bytes(), name
    res = run(["prm-sync", "examples", "--list"], cwd=where, env=env)
    assert res.returncode == 0 and set(res.stdout.split()) == copied
    # not into a non-empty directory, unless --force (which keeps the other files)
    (tmp_path / "mine.txt").write_text("mine")
    res = run(["prm-sync", "examples", str(tmp_path)], cwd=where, env=env)
    assert res.returncode == 2 and res.stderr.startswith(f"error: DIR {tmp_path}: is not empty")
    assert "Traceback" not in res.stderr and sorted(os.listdir(tmp_path)) == ["mine.txt"]
    res = run(["prm-sync", "examples", str(tmp_path), "--force"], cwd=where, env=env)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "mine.txt").read_text() == "mine"
    assert (tmp_path / "robots" / "3rps.toml").is_file()


@pytest.mark.parametrize("name", TUTORIALS)
def test_tutorial_runs_from_the_wheel(workdir, name):
    """Each tutorial, from the copied examples, with the installed package only."""
    if name in ("tutorial_firmware.py", "tutorial_own_geometry.py", "tutorial_own_robot.py") \
            and shutil.which("gcc") is None:
        pytest.skip("platform: no gcc")
    where, env, bin_ = workdir
    out = where / "tutorials" / Path(name).stem
    res = run([str(bin_ / "python"), str(Path("examples") / name), str(out)], cwd=where,
              env=env, timeout=900)
    assert res.returncode == 0, f"{name}:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    assert res.stdout.strip(), f"{name} printed nothing"
    for f in WRITES.get(name, []):
        assert (out / f).exists(), f"{name} did not write {f}"


def test_readme_commands_run_from_the_wheel(workdir):
    """The README's prm-sync command lines, in order, in the directory of the copied examples
    (`EXCLUDED` lists those not run, and why)."""
    where, env, _ = workdir
    ran = []
    for line in readme_commands():
        if excluded(line):
            continue
        code, text = EXPECTED_EXIT.get(line, (0, ""))
        res = run(line.split(), cwd=where, env=env, timeout=900)
        assert res.returncode == code and text in res.stderr, (
            f"README: {line}\nexit {res.returncode}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}")
        assert "Traceback" not in res.stderr, line
        ran.append(line)
    assert len(ran) >= 8, ran
    assert (where / "results" / "high_frequency.npz").exists()
    assert (where / "kit" / "prm_params.h").exists()


def test_c_examples_from_the_wheel(workdir):
    """examples/Makefile outside the repository: against the exported kit of the 3-RPS
    (export --config: its sizes and scenario), in double and float."""
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("platform: no gcc or make")
    where, env, _ = workdir
    # without a kit, the Makefile says what to do (there is no generated/ beside it)
    res = run(["make", "-C", "examples"], cwd=where, env=env)
    assert res.returncode != 0 and "prm-sync export DIR" in res.stderr, res.stderr
    # The 3-RPS (the built-in robot's control_loop.c against a kit: tutorial_firmware.py):
    # (task coordinates, actuators) by the mechanism's definition, z, alpha, beta with 3 limbs.
    for kit, args, n_x, n_q in (
            ("kit_3rps", ["--config", "examples/robots/3rps_config.toml"], 3, 3),):
        res = run(["prm-sync", "export", kit, *args], cwd=where, env=env, timeout=600)
        assert res.returncode == 0, res.stderr
        # the C++ wrapper, the ros2_control-shaped example and the CMake package's config
        assert {"prm.hpp", "controller_example.cpp", "package-config.cmake"} <= {
            p.name for p in (where / kit).iterdir()}
        res = run(["make", "-s", "-j2", "-C", "examples", f"KIT=../{kit}", f"OUT=../bin_{kit}"],
                  cwd=where, env=env, timeout=600)
        assert res.returncode == 0, res.stdout + res.stderr
        for program in ("control_loop", "control_loop_float", "embedded_loop",
                        "embedded_loop_float"):
            res = run([str(where / f"bin_{kit}" / program)], timeout=120)
            assert res.returncode == 0, f"{kit} {program}: {res.stderr}"
            lines = res.stdout.splitlines()
            if program.startswith("control_loop"):
                first, last = (line.split() for line in (lines[0], lines[-1]))
                assert len(first) == 4 + n_x + n_q  # t <t> e <n_x values> tau <n_q values>
                e0, e1 = (np.abs(np.array(f[3:3 + n_x], float)) for f in (first, last))
                assert np.all(e1 < e0 / 10), (kit, program, e0, e1)  # it converges
            else:
                q = [line.split()[3:] for line in lines if line.split()[2] == "q"]
                assert q and all(len(v) == n_q for v in q), (kit, program)


def test_design_from_the_wheel(workdir):
    """prm-sync workspace and prm_sync.design (docs/design.md) from the wheel: the built-in
    robot and the 3-RPS of the copied examples, their files, the measures, the force
    capability (scipy, the design extra) and a bad option's exit 2."""
    where, env, bin_ = workdir

    def cli(*args, ok=0):
        res = run([str(bin_ / "prm-sync"), *args], cwd=where, env=env, timeout=900)
        assert res.returncode == ok, f"prm-sync {' '.join(args)}:\n{res.stdout}\n{res.stderr}"
        assert "Traceback" not in res.stderr
        return res

    files = ["slice.png", "view3d.png", "workspace.csv", "workspace.md", "workspace.npz"]
    assert "| volume |" in cli("workspace", "--samples", "2000", "--out", "ws/paper").stdout
    assert sorted(p.name for p in (where / "ws" / "paper").iterdir()) == files
    cfg = "examples/robots/3rps_config.toml"
    cli("generate", "--config", cfg)  # into the cache (a no-op compile if the README's ran)
    out = cli("workspace", cfg, "--no-box", "--range", "z=0.05:1.1", "--range", "alpha=-1:1",
              "--range", "beta=-1:1", "--samples", "2000", "--out", "ws/3rps").stdout
    assert "| workspace box | lifted |" in out and "| status PRM_ERR_STROKE |" in out
    assert sorted(p.name for p in (where / "ws" / "3rps").iterdir()) == files
    bad = cli("workspace", cfg, "--axes", "gamma", "--out", "ws/bad", ok=2)
    assert "error: " in bad.stderr and "'gamma' is not a task coordinate" in bad.stderr
    code = ("import numpy as np\nfrom prm_sync import Model\n"
            "from prm_sync.design import force_capability, singularity\n"
            "m = Model()\nassert singularity(m, [0.0, 0.0, 0.0])[0] == 0.0\n"
            "fc = force_capability(m, [0.75, 0.0, 0.0], force_max=1000.0)\n"
            "r = Model('examples/robots/3rps_config.toml')\n"
            "X = [0.6, 0.1, -0.05]\nJ = r.jacobian(X)\n"
            "t = force_capability(r, X, force_max=500.0).axis_max\n"
            # the non-redundant closed form: t_k = min_i f / |(J0^-T e_k)_i|
            "ref = np.min(500.0 / np.abs(np.linalg.inv(J.T)), axis=0)\n"
            "assert np.allclose(t, ref, rtol=1e-8), (t, ref)\n"
            "print(fc.axis_max.round(3).tolist(), len(fc.vertices))")
    res = run([str(bin_ / "python"), "-c", code], cwd=where, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    axis, vertices = res.stdout.strip().rsplit(" ", 1)
    assert int(vertices) == 14 and np.all(np.array(axis.strip("[],").split(","), float) > 0)
