"""A Python subscriber attached to a paced run receives every telemetry tick from the one it
attached at to the last, and each carries the values `dp run` wrote into timeseries.csv."""

import csv
import gc
import os
import subprocess
import tempfile
import time

import dp_client


def test_telemetry_of_a_paced_run_arrives_complete(dp):
    name = f"pysub{os.getpid()}"
    out = tempfile.mkdtemp(prefix="dp-pysub")
    duration = 30.0
    run = subprocess.Popen(
        [dp, "run", "sea_state_2", "--mode", "paced", "--speed", "10", "--duration", str(duration),
         "--name", name, "--out", out, "--no-plots"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + 30
        client = None
        while client is None:
            try:
                client = dp_client.Run(name, node_name="pytest-subscriber")
                tel = client.subscriber("telemetry")
            except Exception:
                client = None
                if run.poll() is not None or time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        samples = []
        last_tick = int(duration * 10) - 1
        while time.monotonic() < deadline and not (samples and samples[-1].tick == last_tick):
            tel.wait(0.2)
            samples.extend(tel.drain())
        # Leave before the run ends, as a well-behaved client does: the run then removes its
        # shared memory with nothing of this process's node left in it.
        del tel, client
        gc.collect()
        _, err = run.communicate(timeout=30)
        assert run.returncode == 0, err
    finally:
        if run.poll() is None:
            run.kill()
    left = [f for f in os.listdir("/dev/shm") if f.startswith(f"dp_{name}.")]
    assert not left, f"shared memory left behind in /dev/shm: {left}"
    ticks = [s.tick for s in samples]
    assert ticks, "no telemetry received"
    assert ticks[-1] == last_tick, f"the last tick received is {ticks[-1]}"
    assert ticks == list(range(ticks[0], last_tick + 1)), "every tick from the first received on, in order"
    # Attached well before the end (the run takes 3 s of wall-clock time).
    assert len(ticks) > 100, f"only {len(ticks)} ticks"
    with open(os.path.join(out, "timeseries.csv")) as f:
        rows = list(csv.DictReader(f))
    for s in samples:
        row = rows[s.tick]
        assert float(row["t"]) == s.t
        assert float(row["x"]) == s.truth[0] and float(row["y"]) == s.truth[1] and float(row["psi"]) == s.truth[2]
        assert float(row["meas_x"]) == s.meas[0]
        assert float(row["est_x"]) == s.est[0] and float(row["tension"]) == s.tension
