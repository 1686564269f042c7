"""The campaign's table (printed and in report.md) and its plots (PNG, matplotlib, no display needed):
survival and error against fault severity per allocation, the CDF of post-fault RMS per allocation, and error
against the weakest rotor's Λ with feasible and infeasible faults marked."""

import itertools
from pathlib import Path
from typing import Any

import numpy as np

SEVERITY_BINS = np.linspace(0.0, 1.0, 11)


def _rate(entry: dict[str, Any]) -> str:
    if entry["value"] is None:
        return "—"
    return f"{100 * entry['value']:.1f} % [{100 * entry['low']:.1f}, {100 * entry['high']:.1f}]"


def _runs(runs: list[int], shown: int = 6) -> str:
    """A count and the first run indices (`--scenario I` prints one)."""
    if not runs:
        return "0"
    listed = ", ".join(str(r) for r in runs[:shown]) + (", …" if len(runs) > shown else "")
    return f"{len(runs)} (runs {listed})"


def _mm(entry: dict[str, Any]) -> str:
    if entry["value"] is None:
        return "—"
    low = f"{1e3 * entry['low']:.3g}" if entry["low"] is not None else "?"
    high = f"{1e3 * entry['high']:.3g}" if entry["high"] is not None else "?"
    return f"{1e3 * entry['value']:.3g} [{low}, {high}]"


def _seconds(entry: dict[str, Any]) -> str:
    if entry["value"] is None:
        return "—"
    return f"{entry['value']:.2f}"


#: The row groups of the table: every flight, then split by feasibility (LP) and by the sign of the ACAI.
GROUPS = ("all", "feasible", "infeasible", "acai_positive", "acai_not_positive")


def _by_rotor(by_rotor: dict[str, Any]) -> str:
    """Single-rotor faults: per lost rotor, its ACAI and each allocation's recovered rate (with its interval)."""
    allocations = list(next(iter(by_rotor.values()))["allocations"])
    lines = ["| rotor | ACAI p50 | " + " | ".join(f"{a}: recovered" for a in allocations) + " |",
             "|---:|---:|" + "---|" * len(allocations)]
    for rotor, entry in by_rotor.items():
        acai = "—" if entry["acai_p50"] is None else f"{entry['acai_p50']:.3f}"
        rates = " | ".join(f"{_rate(g['recovered'])} of {g['flights']}" for g in entry["allocations"].values())
        lines.append(f"| {rotor} | {acai} | {rates} |")
    return "\n".join(lines)


def _by_kind(by_kind: dict[str, Any]) -> str:
    """Faults of several kinds: per kind, each allocation's recovered and diverged rates and median post-fault RMS."""
    allocations = list(next(iter(by_kind.values()))["allocations"])
    lines = ["| fault kind | ACAI p50 | " + " | ".join(f"{a}: recovered / diverged / crashed / RMS p50 [mm]"
                                                      for a in allocations)
             + " |", "|---|---:|" + "---|" * len(allocations)]
    for kind, entry in by_kind.items():
        acai = "—" if entry["acai_p50"] is None else f"{entry['acai_p50']:.3f}"
        cells = []
        for g in entry["allocations"].values():
            rms = g["post_fault_rms_m"]["p50"]["value"]
            shown = "—" if rms is None else f"{rms * 1e3:.3g}"
            cells.append(f"{_rate(g['recovered'])} / {_rate(g['diverged'])} / {_rate(g['crashed'])} / {shown} "
                         f"({g['flights']})")
        lines.append(f"| {kind} | {acai} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table(stats: dict[str, Any]) -> str:
    """The per-cell, per-allocation table (Markdown)."""
    lines = []
    for cell in stats["cells"]:
        sweep = ", ".join(f"{k} = {v}" for k, v in cell["sweep"].items())
        if sweep:
            lines += [f"**{sweep}**", ""]
        lines += ["| allocation | faults | flights | ACAI p50 | diverged | crashed | recovered | "
                  "post-fault RMS p50 [mm] | p90 | p99 | max error p90 [mm] | recovery p50 [s] | saturated |",
                  "|---|---|---:|---:|---|---|---|---|---|---|---|---:|---:|"]
        for allocation, groups in cell["allocations"].items():
            for group in GROUPS:
                g = groups[group]
                if g["flights"] == 0 and group != "all":
                    continue
                saturated = g["saturated_fraction_mean"]
                acai = "—" if g.get("acai_p50") is None else f"{g['acai_p50']:.3f}"
                lines.append(
                    f"| {allocation} | {group.replace('_', ' ')} | {g['flights']} | {acai} | {_rate(g['diverged'])} | "
                    f"{_rate(g['crashed'])} | {_rate(g['recovered'])} | "
                    f"{_mm(g['post_fault_rms_m']['p50'])} | {_mm(g['post_fault_rms_m']['p90'])} | "
                    f"{_mm(g['post_fault_rms_m']['p99'])} | {_mm(g['post_fault_max_m']['p90'])} | "
                    f"{_seconds(g['recovery_time_s']['p50'])} | "
                    f"{'—' if saturated is None else f'{100 * saturated:.1f} %'} |")
        if "by_rotor" in cell:
            lines += ["", _by_rotor(cell["by_rotor"])]
        if "by_kind" in cell:
            lines += ["", _by_kind(cell["by_kind"])]
        if cell["paired"]:
            lines += ["", "| paired | A beats B | median RMS A/B | A lost (diverged or crashed), B did not | B lost, A "
                          "did not |", "|---|---|---|---|---|"]
            for name, pair in cell["paired"].items():
                ratio = pair["median_rms_ratio"]
                shown = "—" if ratio["value"] is None else (
                    f"{ratio['value']:.3f}" + (f" [{ratio['low']:.3f}, {ratio['high']:.3f}]"
                                               if ratio["low"] is not None else ""))
                lines.append(f"| {name} | {_rate(pair['a_beats_b'])} | {shown} | "
                             f"{_runs(pair['a_lost_b_completed'])} | {_runs(pair['b_lost_a_completed'])} |")
        lines.append("")
    return "\n".join(lines)


def plots(rows: dict[str, np.ndarray], allocations: list[str], folder: Path) -> list[Path]:
    """The three figures, one panel row per sweep cell (at most the first four cells), as PNG files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    status = np.array(rows["status"]).astype(str)
    allocation = np.array(rows["allocation"]).astype(str)
    weakest = np.array(rows["weakest_effectiveness"], dtype=float)
    rms = np.array([np.nan if v is None else v for v in rows["post_fault_position_rms_m"]], dtype=float)
    feasible = np.array([bool(h) and bool(p) for h, p in zip(rows["hover_feasible"], rows["peak_feasible"],
                                                              strict=True)])
    cells = np.array(rows["cell"], dtype=int)
    shown_cells = sorted(set(cells.tolist()))[:4]
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    # Log axes need a positive value (a campaign without faults, or whose flights all diverged, has no error).
    log = "log" if np.any(np.isfinite(rms) & (rms > 0)) else "linear"

    figure, axes = plt.subplots(len(shown_cells), 2, figsize=(11, 3.6 * len(shown_cells)), squeeze=False)
    centres = (SEVERITY_BINS[:-1] + SEVERITY_BINS[1:]) / 2
    for row, cell in enumerate(shown_cells):
        for name in allocations:
            mine = (allocation == name) & (cells == cell)
            survival, median = [], []
            for low, high in itertools.pairwise(SEVERITY_BINS):
                in_bin = mine & (weakest >= low) & ((weakest < high) | (high == 1.0))
                flown = in_bin & (status != "error")
                survival.append((status[flown] == "completed").mean() if flown.any() else np.nan)
                ok = in_bin & (status == "completed")
                median.append(np.median(rms[ok]) * 1e3 if ok.any() else np.nan)
            axes[row, 0].plot(centres, survival, marker="o", label=name)
            axes[row, 1].plot(centres, median, marker="o", label=name)
        axes[row, 0].set(xlabel="weakest rotor's effectiveness Λ", ylabel="survival (not diverged, not crashed)",
                         ylim=(-0.02, 1.02), title=f"cell {cell}")
        axes[row, 1].set(xlabel="weakest rotor's effectiveness Λ", ylabel="median post-fault RMS [mm]",
                         yscale=log, title=f"cell {cell}")
        axes[row, 0].legend()
    figure.tight_layout()
    paths.append(folder / "survival_and_error_vs_severity.png")
    figure.savefig(paths[-1], dpi=110)
    plt.close(figure)

    figure, axes = plt.subplots(1, len(shown_cells), figsize=(5.5 * len(shown_cells), 4), squeeze=False)
    for col, cell in enumerate(shown_cells):
        for name in allocations:
            values = np.sort(rms[(allocation == name) & (cells == cell) & (status == "completed")]) * 1e3
            total = ((allocation == name) & (cells == cell) & (status != "error")).sum()
            if values.size:
                axes[0, col].step(values, np.arange(1, values.size + 1) / max(total, 1), where="post", label=name)
        axes[0, col].set(xscale=log, xlabel="post-fault RMS [mm]",
                         ylabel="fraction of flights (diverged, crashed: never)",
                         title=f"CDF, cell {cell}", ylim=(0, 1.02))
        if axes[0, col].get_legend_handles_labels()[0]:  # a cell in which no flight completed has no curve
            axes[0, col].legend()
    figure.tight_layout()
    paths.append(folder / "post_fault_rms_cdf.png")
    figure.savefig(paths[-1], dpi=110)
    plt.close(figure)

    figure, axes = plt.subplots(1, len(allocations), figsize=(5 * len(allocations), 4), squeeze=False,
                                sharey=True)
    for col, name in enumerate(allocations):
        mine = allocation == name
        for marker, mask, label in (("o", feasible, "feasible"), ("x", ~feasible, "infeasible")):
            ok = mine & mask & (status == "completed")
            axes[0, col].scatter(weakest[ok], rms[ok] * 1e3, marker=marker, s=12, label=label, alpha=0.7)
            outcomes = (("diverged", "v", ("purple", "red")), ("crashed", "s", ("brown", "black")))
            for outcome, symbol, colours in outcomes:
                lost = mine & mask & (status == outcome)
                if lost.any():  # drawn above every finite error
                    finite = rms[np.isfinite(rms)]
                    top = finite.max() * 1e3 * 2 if finite.size else 1.0  # none finite: every flight was lost
                    axes[0, col].scatter(weakest[lost], np.full(lost.sum(), top), marker=symbol, s=16,
                                         color=colours[label == "infeasible"], label=f"{outcome} ({label})")
        axes[0, col].set(xlabel="weakest rotor's effectiveness Λ", yscale=log, title=name)
        axes[0, col].legend(fontsize=8)
    axes[0, 0].set_ylabel("post-fault RMS [mm]")
    figure.tight_layout()
    paths.append(folder / "error_vs_weakest_rotor.png")
    figure.savefig(paths[-1], dpi=110)
    plt.close(figure)
    return paths


def write_report(folder: Path, campaign, stats: dict[str, Any], manifest: dict[str, Any], figures: list[Path]) -> Path:
    """report.md: what was flown, the table, the figures."""
    rate = manifest.get("vehicle_steps_per_s")
    lines = [
        f"# Campaign {campaign.name}", "",
        campaign.description, "",
        f"Base scenario `{campaign.base}`; {campaign.runs} fault samples × {len(campaign.cells)} sweep cell(s) = "
        f"{campaign.total_runs} runs, each flown by {', '.join(campaign.allocations)} (paired); seed "
        f"{campaign.seed}. {stats['flights']} flights in {manifest['wall_time_s']:.1f} s"
        + (f" (in all {manifest['sessions']} runs of the command)" if manifest.get("sessions", 1) > 1 else "")
        + f" on {manifest['executor']}" + (f" ({rate:,.0f} vehicle-steps/s)." if rate else "."), "",
        "Rates with 95 % Wilson intervals; quantiles over completed flights with 95 % bootstrap intervals. "
        f"Recovered: position error below {stats['recovery_threshold_m']} m from some time on to the end. "
        "Feasible: the hover wrench and the base reference's peak wrench are attainable with the faulty rotors "
        "(linear program).", "",
        table(stats), "",
    ]
    for figure in figures:
        lines += [f"![{figure.stem}]({figure.name})", ""]
    path = folder / "report.md"
    path.write_text("\n".join(lines))
    return path
