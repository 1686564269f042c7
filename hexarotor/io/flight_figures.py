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


def write_figures(flights: list[FlightSeries], folder: Path, title: str) -> list[Path]:
    """Write FIGURES into `folder` (which must exist) for `flights`; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = len(flights)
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

    figure, axes = grid(3, 2.2)
    for col, flight in enumerate(flights):
        for row, axis in enumerate(AXES):
            ax = axes[row, col]
            ax.plot(flight.time, flight.position[:, row], label=axis)
            ax.plot(flight.time, flight.reference_position[:, row], "--", color="grey", label=f"{axis} ref")
            ax.set(ylabel=f"{axis} [m]")
            if row == 0:
                ax.set_title(flight.name)
                ax.legend(loc="upper right", fontsize="small")
        axes[-1, col].set(xlabel="time [s]")
    save(figure, "position.png")

    figure, axes = grid(1, 3.0)
    for col, flight in enumerate(flights):
        ax = axes[0, col]
        ax.plot(flight.time, flight.position_error * 1e3)
        ax.set(title=flight.name, xlabel="time [s]", ylabel="‖p_ref − p‖ [mm]")
    save(figure, "position_error.png")

    figure, axes = grid(3, 2.2)
    for col, flight in enumerate(flights):
        for row, angle in enumerate(ANGLES):
            ax = axes[row, col]
            ax.plot(flight.time, flight.attitude_deg[:, row], label=angle)
            ax.plot(flight.time, flight.reference_attitude_deg[:, row], "--", color="grey", label=f"{angle} ref")
            ax.set(ylabel=f"{angle} [deg]")
            if row == 0:
                ax.set_title(flight.name)
                ax.legend(loc="upper right", fontsize="small")
        axes[-1, col].set(xlabel="time [s]")
    save(figure, "attitude.png")

    figure, axes = grid(1, 3.4)
    for col, flight in enumerate(flights):
        ax = axes[0, col]
        for i in range(flight.thrust_delivered.shape[1]):
            ax.plot(flight.time, flight.thrust_delivered[:, i], label=f"rotor {i + 1}")
        ax.set(title=flight.name, xlabel="time [s]", ylabel="delivered thrust [N]")
        ax.legend(loc="upper right", fontsize="x-small", ncol=2)
    save(figure, "thrust.png")

    figure, axes = grid(1, 3.4)
    for col, flight in enumerate(flights):
        ax = axes[0, col]
        for i in range(flight.effectiveness.shape[1]):
            line, = ax.plot(flight.time, flight.effectiveness[:, i], label=f"Λ{i + 1}")
            if np.any(np.isfinite(flight.effectiveness_estimate[:, i])):
                ax.plot(flight.time, flight.effectiveness_estimate[:, i], "--", color=line.get_color(),
                        label=f"Λ̂{i + 1}")
        ax.set(title=flight.name, xlabel="time [s]", ylabel="effectiveness (true —, estimated --)")
        ax.legend(loc="lower left", fontsize="x-small", ncol=2)
    save(figure, "effectiveness.png")
    return paths
