"""Long runs stop on Ctrl-C: SIGINT to a running 600-s simulation returns within 0.2 s with the
samples logged until then and a status saying it was interrupted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

SCRIPT = """
import signal, sys, time
# Ctrl-C raises KeyboardInterrupt even if this process inherited SIGINT ignored (as a
# background job of a non-interactive shell, e.g. `nohup make test &`, does).
signal.signal(signal.SIGINT, signal.default_int_handler)
from prm_sync import simulate
print("start", time.monotonic(), flush=True)
# sigma = 0.1: a run that cannot end before the signal (with the defaults AS-SMC saturates
# at t = 50.07 s, about 1 s of wall time with the current kernels; with the leakage it
# completes 600 s, benchmarks/soak.py)
r = simulate(duration=600.0, log_every=100, sigma=0.1)
print("done", time.monotonic(), r.status_name, r.t.size, r.stop_time, r.reason, flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="platform: POSIX signals")
def test_sigint_stops_a_long_simulation_with_its_partial_result():
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith("start"), (line, proc.stderr.read())
    time.sleep(1.0)  # well into the run (600 s of simulated time take 10-20 s of wall time)
    sent = time.monotonic()
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    done, when, status, samples, stop_time, *reason = out.split()
    assert done == "done" and status == "PRM_ERR_INTERRUPTED", out
    assert float(when) - sent <= 0.2, f"returned {float(when) - sent:.3f} s after SIGINT"
    # The samples logged until then: one per 100 periods (10 ms) up to the stop.
    assert 0.1 < float(stop_time) < 600.0
    assert int(samples) == int(round(float(stop_time) / 0.01)) or \
        abs(int(samples) - float(stop_time) / 0.01) <= 1
    assert "interrupted" in " ".join(reason)


MANY = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
from prm_sync import Model, simulate_many
# 600 runs of 1 s (10,000 periods each, under simulate's own threshold for a stoppable
# call): one C call of 1.5 million lockstep periods, about 9 s of wall time on an idle
# 2-core machine, after about 0.8 s of setup in Python (one Model for all: a model per run
# would read the configuration 600 times, over 3 s on a loaded machine).
model = Model()
runs = [dict(model=model, duration=1.0, seed=s, log_every=100) for s in range(600)]
print("start", time.monotonic(), flush=True)
rs = simulate_many(runs)
print("done", time.monotonic(), sum(r.status_name == "PRM_ERR_INTERRUPTED" for r in rs),
      sum(r.ok for r in rs), flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="platform: POSIX signals")
def test_sigint_stops_many_short_runs_in_lockstep():
    proc = subprocess.Popen([sys.executable, "-c", MANY], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith("start"), (line, proc.stderr.read())
    time.sleep(3.0)  # past the runs' setup in Python, inside the C call (twice as slow too)
    sent = time.monotonic()
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err  # the results come back (no KeyboardInterrupt)
    done, when, interrupted, completed = out.split()
    assert done == "done" and float(when) - sent <= 0.2, out
    # the runs under way stop, those not yet begun are reported interrupted at step 0
    assert int(interrupted) >= 1 and int(interrupted) + int(completed) == 600, out
