"""PNG figures of flights side by side (one column per flight), as in the thesis's chapter 4: position and its
reference, the position error, the attitude and its reference, the thrust of each rotor, and each rotor's
effectiveness with its estimate. matplotlib's Agg backend: no display needed."""

from pathlib import Path

import numpy as np

from hexarotor.io.recording_reader import FlightSeries

#: The figures `write_figures` makes, by file name.
FIGURES = ("position.png", "position_error.png", "attitude.png", "thrust.png", "effectiveness.png")
AXES = ("x", "y", "z")
ANGLES = ("roll", "pitch", "yaw")


def write_figures(flights: list[FlightSeries], folder: Path, title: str, overlay: bool = False) -> list[Path]:
    """Write FIGURES into `folder` (which must exist) for `flights`, one column each or, with `overlay`, all on
    the same axes (each line named by its flight); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = 1 if overlay else len(flights)

    def at(col: int) -> int:
        return 0 if overlay else col

    def named(flight: FlightSeries, label: str) -> str:
        return f"{flight.name}: {label}" if overlay else label

    def title_of(flight: FlightSeries) -> str:
        return "overlaid" if overlay else flight.name
    width = max(5.5, 4.2 * columns)
    paths = []

    def save(figure, name: str) -> None:
        figure.suptitle(title)
        figure.tight_layout()
        paths.append(folder / name)
        figure.savefig(paths[-1], dpi=110)
        plt.close(figure)

    def grid(rows: int, height: float):
        return plt.subplots(rows, columns, figsize=(width, height * rows), squeeze=False, sharex="col",
                            sharey="row")

    def three_rows(values: str, references: str, labels: tuple[str, ...], unit: str, name: str) -> None:
        """One row per component (x, y, z or roll, pitch, yaw) of a flight attribute and its reference."""
        figure, axes = grid(3, 2.2)
        for col, flight in enumerate(flights):
            value, reference = getattr(flight, values), getattr(flight, references)
            for row, label in enumerate(labels):
                ax = axes[row, at(col)]
                line, = ax.plot(flight.time, value[:, row], label=named(flight, label))
                ax.plot(flight.time, reference[:, row], "--", color="grey" if not overlay else line.get_color(),
                        label=named(flight, f"{label} ref"))
                ax.set(ylabel=f"{label} [{unit}]")
                if row == 0:
                    ax.set_title(title_of(flight))
                    ax.legend(loc="upper right", fontsize="small")
            axes[-1, at(col)].set(xlabel="time [s]")
        save(figure, name)

    three_rows("position", "reference_position", AXES, "m", "position.png")

    figure, axes = grid(1, 3.0)
    for col, flight in enumerate(flights):
        ax = axes[0, at(col)]
        ax.plot(flight.time, flight.position_error * 1e3, label=flight.name)
        ax.set(title=title_of(flight), xlabel="time [s]", ylabel="‖p_ref − p‖ [mm]")
        if overlay:
            ax.legend(loc="upper right", fontsize="small")
    save(figure, "position_error.png")

    three_rows("attitude_deg", "reference_attitude_deg", ANGLES, "deg", "attitude.png")

    figure, axes = grid(1, 3.4)
    for col, flight in enumerate(flights):
        ax = axes[0, at(col)]
        for i in range(flight.thrust_delivered.shape[1]):
            ax.plot(flight.time, flight.thrust_delivered[:, i], label=named(flight, f"rotor {i + 1}"))
        ax.set(title=title_of(flight), xlabel="time [s]", ylabel="delivered thrust [N]")
        ax.legend(loc="upper right", fontsize="x-small", ncol=2)
    save(figure, "thrust.png")

    figure, axes = grid(1, 3.4)
    for col, flight in enumerate(flights):
        ax = axes[0, at(col)]
        for i in range(flight.effectiveness.shape[1]):
            line, = ax.plot(flight.time, flight.effectiveness[:, i], label=named(flight, f"Λ{i + 1}"))
            if np.any(np.isfinite(flight.effectiveness_estimate[:, i])):
                ax.plot(flight.time, flight.effectiveness_estimate[:, i], "--", color=line.get_color(),
                        label=named(flight, f"Λ̂{i + 1}"))
        ax.set(title=title_of(flight), xlabel="time [s]", ylabel="effectiveness (true —, estimated --)")
        ax.legend(loc="lower left", fontsize="x-small", ncol=2)
    save(figure, "effectiveness.png")
    return paths
