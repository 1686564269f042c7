"""Is a campaign as fast as its engine? Measures, in one invocation, `hexarotor bench`'s batch rate (its batch of 256
on every core, flown for 1 s, best of its repeats) before and after a campaign, and the campaign itself as a user
runs it (`hexarotor campaign FILE --out A_NEW_FOLDER`, in its own process):

    .venv/bin/python benchmarks/campaign_speed.py                        # benchmarks/campaign_circle.toml
    .venv/bin/python benchmarks/campaign_speed.py FILE [campaign options, e.g. --workers 2]

Prints the bench's vehicle-steps/s (1 / batch_vehicle_step_us), the campaign's own printed rate (its vehicle-steps
over its wall time from the first shard's start to the last shard written) and its rate over the whole command
(process start to exit, the statistics, report and plots included), each as a ratio to the mean of the two bench
figures, and the machine's load average before and after. The machine is often shared: compare the ratios, not
the rates, and repeat.
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEXAROTOR = [sys.executable, "-m", "hexarotor"]


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def bench_rate() -> float:
    """`hexarotor bench`'s batch figure as vehicle-steps per second."""
    done = subprocess.run([*HEXAROTOR, "bench", "--no-record", "--duration", "1", "--json"], capture_output=True,
                          text=True, check=True)
    return 1e6 / json.loads(done.stdout)["batch_vehicle_step_us"]


def main(argv: list[str]) -> int:
    campaign = argv[0] if argv and not argv[0].startswith("-") else str(ROOT / "benchmarks" / "campaign_circle.toml")
    options = argv[1:] if argv and not argv[0].startswith("-") else argv
    print(f"before: {load()}", flush=True)
    before = bench_rate()
    print(f"bench batch (before): {before:,.0f} vehicle-steps/s", flush=True)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "campaign"
        start = time.perf_counter()
        done = subprocess.run([*HEXAROTOR, "campaign", campaign, "--out", str(out), *options], capture_output=True,
                              text=True)
        whole = time.perf_counter() - start
        if done.returncode != 0:
            print(done.stdout, done.stderr, sep="\n", file=sys.stderr)
            return done.returncode
        manifest = json.loads((out / "manifest.json").read_text())
    after = bench_rate()
    print(f"bench batch (after):  {after:,.0f} vehicle-steps/s", flush=True)
    bench = (before + after) / 2
    rate = manifest["vehicle_steps_per_s"]
    overall = manifest["vehicle_steps"] / whole
    print(f"campaign: {manifest['total_runs']} runs × {len(manifest['allocations'])} allocation(s), "
          f"{manifest['vehicle_steps']:,} vehicle-steps on {manifest['executor']}")
    print(f"campaign (printed):   {rate:,.0f} vehicle-steps/s in {manifest['wall_time_s']:.1f} s: "
          f"{rate / bench:.3f} of the bench's batch")
    print(f"campaign (command):   {overall:,.0f} vehicle-steps/s in {whole:.1f} s from process start to exit: "
          f"{overall / bench:.3f} of the bench's batch")
    print(f"after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
