"""Mutation check: does the test suite catch small deliberate changes? (`make mutation`)

Each change of tools/mutations.toml is applied alone to a scratch copy of the repository
(the files git tracks, as they are in the working tree, in a git repository of its own), the
compiled extension of the copy is rebuilt when C changed, and the change's focused tests are
run against the copy. A change whose tests still pass "survives". Exit status: 0 if none
survives, 1 otherwise, 2 for a bad list (an `old` text that does not occur exactly once).

The copy imports as `prm_sync` through symlinks (runtime/ as the package, with config,
codegen and generated beside it) put first on PYTHONPATH, so this venv's interpreter runs it
without installing anything.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LIST = ROOT / "tools" / "mutations.toml"
REBUILD = ("runtime/c/", "runtime/ext/", "generated/")


def load(path: Path) -> list[dict]:
    data = tomllib.loads(path.read_text())
    mutations = data.get("mutation", [])
    for m in mutations:
        for key in ("id", "what", "file", "tests"):
            if key not in m:
                raise SystemExit(f"error: {path}: mutation {m.get('id', '?')}: missing {key!r}")
        if "replace_file" not in m:
            text = (ROOT / m["file"]).read_text()
            if text.count(m["old"]) != 1:
                raise SystemExit(f"error: {path}: mutation {m['id']}: `old` occurs "
                                 f"{text.count(m['old'])} times in {m['file']} (must be once)")
    return mutations


def scratch_copy(dest: Path) -> None:
    """The tracked files as in the working tree, and the package symlinks."""
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.splitlines()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)
    # A repository of its own, so that tests which ask git for the tracked files (e.g.
    # test_generated_holds_only_marked_emitter_output) work in the copy: without it they fail
    # for every change, and a change would count as caught when nothing caught it.
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"]):
        subprocess.run(cmd, cwd=dest, check=True, capture_output=True)
    for name, target in (("config", "robotconfig"), ("codegen", "codegen"),
                         ("generated", "generated")):
        (dest / "runtime" / name).symlink_to(dest / target, target_is_directory=True)
    (dest / "_pkg").mkdir()
    (dest / "_pkg" / "prm_sync").symlink_to(dest / "runtime", target_is_directory=True)


def run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 1800
        ) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def build(copy: Path, env: dict[str, str]) -> None:
    res = run([sys.executable, "-m", "prm_sync.build_ffi"], copy, env)
    if res.returncode != 0:
        raise RuntimeError(f"build failed:\n{res.stderr[-2000:]}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", type=Path, default=LIST, help="the mutations (TOML)")
    parser.add_argument("--only", action="append", default=None, help="run only these ids")
    parser.add_argument("--suite", choices=("focused", "check"), default="focused",
                        help="focused (default): each change's own tests; check: the C "
                        "changes only, each against `make check`'s tests (pytest -m check)")
    args = parser.parse_args(argv)
    mutations = load(args.list)
    if args.only:
        mutations = [m for m in mutations if m["id"] in args.only]
    if args.suite == "check":  # make check must catch every change of the C
        mutations = [dict(m, tests=["-m", "check", "-n", "2", "--dist", "loadfile"])
                     for m in mutations if m["file"].startswith(REBUILD)]
    with tempfile.TemporaryDirectory(prefix="prm-sync-mutation-") as tmp:
        copy = Path(tmp) / "repo"
        copy.mkdir()
        scratch_copy(copy)
        env = dict(os.environ, PYTHONPATH=str(copy / "_pkg"),
                   PRM_SYNC_CACHE=str(Path(tmp) / "cache"))
        build(copy, env)
        res = run([sys.executable, "-c", "import prm_sync, sys; print(prm_sync.__file__)"],
                  copy, env)
        if not res.stdout.strip().startswith(str(copy)):
            raise SystemExit(f"error: the scratch copy does not import as prm_sync: {res}")
        survived, rows = [], []
        for m in mutations:
            target = copy / m["file"]
            original = target.read_text()
            changed = (m["replace_file"] if "replace_file" in m
                       else original.replace(m["old"], m["new"], 1))
            target.write_text(changed)
            start = time.perf_counter()
            try:
                if m["file"].startswith(REBUILD):
                    build(copy, env)
                res = run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                           *m["tests"]], copy, env)
                # 1: tests failed (caught); 5: no test selected (a broken list entry);
                # 2 with failures: pytest-xdist's -x interrupting the other workers (caught)
                code = res.returncode
                last = res.stdout.strip().splitlines()[-1] if res.stdout.strip() else ""
                if code == 2 and " failed" in last:
                    code = 1
                verdict = {0: "SURVIVED", 1: "caught", 5: "no tests"}.get(
                    code, f"error {res.returncode}")
            except RuntimeError as exc:  # a change that does not even compile is caught
                verdict, res = "caught (build)", None
                print(exc, file=sys.stderr)
            finally:
                target.write_text(original)
            if m["file"].startswith(REBUILD):
                build(copy, env)
            if verdict in ("SURVIVED", "no tests") or verdict.startswith("error"):
                survived.append(m["id"])
                if res is not None:
                    print(res.stdout[-1500:], file=sys.stderr)
            rows.append((m["id"], verdict, time.perf_counter() - start, m["what"]))
            print(f"{m['id']:<32} {verdict:<15} {rows[-1][2]:6.1f} s  {m['what']}", flush=True)
    print(f"\n{len(rows)} mutations: {len(rows) - len(survived)} caught, "
          f"{len(survived)} survived" + (f" ({', '.join(survived)})" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
