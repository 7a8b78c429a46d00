"""tools/mutations.toml stays applicable: each change's `old` text occurs exactly once in its
file (tools/mutation.py's own check, which refuses the whole list otherwise), so a refactor
that moves the code cannot quietly retire a mutation. Running them is `make mutation`."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_mutation_applies_once():
    spec = importlib.util.spec_from_file_location("mutation", ROOT / "tools" / "mutation.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    mutations = module.load(module.LIST)  # raises SystemExit naming the stale entry
    assert len(mutations) >= 40
    assert all(m["tests"] and m["tests"][0].startswith("tests/") for m in mutations)
