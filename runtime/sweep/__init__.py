"""Robustness sweeps and Monte-Carlo studies of the closed loop, run on Dask (issue 7).

`prm-sync sweep SPEC.toml` expands a spec into runs (`spec`, `runs`), runs them as Dask tasks
(closed-loop simulations in C, several short runs per task; every worker process imports
`prm_sync` and loads the compiled library itself; `execute`) and writes one row per run as the
runs complete (`table`, `csvtable`, `db`): a CSV table, or SQLite for ``--out *.sqlite``.
Running the same spec again runs only the run ids not yet in the table. The expansion is lazy
and the runs are submitted in bounded chunks, so a study of millions of runs starts at once in
bounded memory.
`prm-sync sweep-figures TABLE` draws metric-versus-setting plots per controller
(`figures`). The modules:

- settings: what a run may set (SETTINGS), validation of values, defaults from a configuration
- spec: the spec format, parse_spec / load_spec, the draws of [random] settings
- errors: SpecError, TableError (below every other module: each raises them)
- plant: the robot configuration of a spec and plant_model (its Model with scaled masses),
  model_meta (its compiled model's sizes and names: the built-in robot's or a description's)
- runs: run ids, expand (spec -> tasks), simulate_task, summarize, run_one
- tableformat: what a table is: its columns (Layout: a robot's metrics and the spec's
  per-parameter scales; COLUMNS, METRICS of the built-in robot), statuses, cells, the
  interface of both formats (Table), resolve_duplicates and latest_rows (the one policy for
  a run id present twice)
- table: open_table (either format), read_table, locked (one sweep per table at a time)
- csvtable: CsvTable, the table as a CSV file (appended to, a cut-off last line repaired)
- execute: dask import, local_cluster, progress lines, run_tasks, run_sweep
- figures: sweep_figures (matplotlib Figure objects), save_figures, draw_figures
- cli: cli_sweep, cli_figures, cli_export, behind `prm-sync sweep`, `sweep-figures` and
  `sweep-export`
- ids: IdSet, a compact set of run ids (8 bytes each) for resumes and de-duplication
- db: SqliteTable, the table as an SQLite database (``--out *.sqlite``)
- clusters: TLS to remote schedulers and its warning, batch clusters (dask-jobqueue: SLURM,
  PBS) and SSH clusters
- cluster_settings: the [cluster] section and the cluster options, resolved to a plan
- export: export_table (sweep-export), CSV or Parquet

Importing this package imports neither dask (until a sweep runs on it) nor matplotlib (until
figures are drawn), casadi or sympy.
"""

from .cli import cli_export, cli_figures, cli_sweep
from .clusters import TLSFiles, is_loopback, job_script, scheduler_warning
from .csvtable import CsvTable
from .db import SqliteTable, is_sqlite
from .errors import SpecError, TableError
from .execute import (
    DEFAULT_TABLE,
    INSTALL_HINT,
    DaskMissing,
    Progress,
    cores,
    import_distributed,
    local_cluster,
    run_sweep,
    run_tasks,
)
from .export import export_table
from .figures import (
    DEFAULT_FIGURE_METRICS,
    default_metrics,
    draw_figures,
    save_figures,
    sweep_figures,
)
from .ids import IdSet
from .plant import model_meta, plant_model
from .runs import (
    config_digest,
    count_runs,
    error_row,
    expand,
    iter_tasks,
    run_chunk,
    run_id,
    run_one,
    simulate_task,
    summarize,
    task_layout,
)
from .settings import (
    SCALES,
    SETTINGS,
    Setting,
    canonical,
    defaults,
    parameter_scales,
    robot_settings,
)
from .spec import DISTRIBUTIONS, MAX_RUNS, Spec, draws, iter_draws, load_spec, parse_spec
from .table import open_table, read_table
from .tableformat import (
    BUILTIN,
    COLUMNS,
    MASSES,
    METRICS,
    STATUS_COLUMNS,
    Layout,
    Selection,
    Table,
    latest_rows,
    layout_for,
    layout_of,
    resolve_duplicates,
)

__all__ = [
    "BUILTIN", "COLUMNS", "DEFAULT_FIGURE_METRICS", "Layout", "default_metrics", "layout_for",
    "layout_of", "model_meta", "parameter_scales", "robot_settings", "task_layout",
    "DEFAULT_TABLE", "DISTRIBUTIONS", "INSTALL_HINT",
    "MASSES", "MAX_RUNS", "METRICS", "SCALES", "SETTINGS", "STATUS_COLUMNS", "CsvTable",
    "Selection", "Table", "TableError",
    "DaskMissing", "IdSet", "Progress", "Setting", "Spec", "SpecError", "SqliteTable",
    "TLSFiles", "canonical", "cli_export", "cli_figures", "cli_sweep", "config_digest",
    "cores", "count_runs", "defaults", "draw_figures", "draws", "error_row", "expand",
    "export_table", "import_distributed", "is_loopback", "is_sqlite", "iter_draws",
    "iter_tasks", "job_script", "latest_rows", "load_spec", "local_cluster", "open_table",
    "parse_spec", "plant_model", "read_table", "resolve_duplicates", "run_chunk", "run_id",
    "run_one", "run_sweep",
    "run_tasks", "save_figures", "scheduler_warning", "simulate_task", "summarize",
    "sweep_figures",
]
