"""Simulation results: logged time series, status, and their CSV form."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .layout import IXC, STATE_NAMES, STATUS_NAMES, STATUS_OK
from .model.rotations import wrap_angle


@dataclass
class SimulationResult:
    """Logged samples of one run (arrays share the first axis, one row per sample: time
    runs along axis 0 of every array, as in :meth:`to_pandas` and the CSV).

    t (n,), x (n, NX) full state, ref (n, 4, 5) reference and derivatives,
    wrench (n, 4) the (T_T, L, M, N) the rotors produced, wrench_cmd (n, 4) the
    controller's command, omega (n, 4) rotor speeds [rad/s].
    """

    t: np.ndarray
    x: np.ndarray
    ref: np.ndarray
    wrench: np.ndarray
    wrench_cmd: np.ndarray
    omega: np.ndarray
    status: int
    t_end: float
    engine: str
    controller_state_names: tuple[str, ...] = ()
    info: dict = field(default_factory=dict)
    #: (acc, S) the engine streamed over every logged sample (quadtrack.analysis), or None
    stats: tuple | None = field(default=None, repr=False)

    @property
    def status_name(self) -> str:
        return STATUS_NAMES[self.status]

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK

    @property
    def message(self) -> str:
        """What happened, in one line: the status, the time and, for a stop, the quantity
        that hit its bound (with the bound and the field that sets it)."""
        if self.ok:
            return f"completed at t = {self.t_end:.3f} s"
        stop = self.info.get("stop", {})
        reason = stop.get("reason")
        name = self.status_name
        if "quantity" in stop:
            why = (f"{stop['quantity']} reached {stop['value']:.4g} {stop['unit']}, beyond the "
                   f"bound {stop['bound']:.4g} {stop['unit']} ({stop['field']})")
        elif name == "non_finite":
            why = ("the controller's command became non-finite" if reason == 4
                   else "a state became non-finite")
            if "detail" in stop:
                why += f" ({stop['detail']})"
        elif name == "interrupted":
            why = "interrupted by the user (Ctrl-C)"
        elif name == "solver_failed":
            why = f"the adaptive solver failed: {self.info.get('solver_message', '?')}"
        else:
            why = name
        verb = "diverged" if name == "diverged" else "stopped"
        return f"{verb} at t = {self.t_end:.3f} s: {why}; data kept up to there"

    def __getitem__(self, name: str) -> np.ndarray:
        """A state column by name ('x', 'vz', 'phi', …) or a controller state name."""
        if name in STATE_NAMES:
            return self.x[:, STATE_NAMES.index(name)]
        if name in self.controller_state_names:
            return self.x[:, IXC + self.controller_state_names.index(name)]
        raise KeyError(f"unknown column {name!r}; states are {STATE_NAMES}")

    def errors(self) -> dict[str, np.ndarray]:
        """Tracking errors e = actual − desired: e_x, e_y, e_z [m] and e_psi [rad, wrapped to
        [−π, π) by wrap_angle's own source over the whole array: no compiled call per sample,
        none to load in a process that did not fly; the compiled values within π, beyond it
        to the round-off of ψ − 2πk]."""
        return {
            "x": self.x[:, 0] - self.ref[:, 0, 0],
            "y": self.x[:, 1] - self.ref[:, 1, 0],
            "z": self.x[:, 2] - self.ref[:, 2, 0],
            "psi": wrap_angle.py_func(self.x[:, 8] - self.ref[:, 3, 0]),
        }

    def columns(self) -> dict[str, np.ndarray]:
        """Every CSV column by name, in order (see :func:`csv_header`)."""
        block = csv_block(self.t, self.x, self.ref, self.wrench, self.wrench_cmd, self.omega,
                          len(self.controller_state_names))
        return dict(zip(csv_header(self.controller_state_names), block.T, strict=True))

    def to_pandas(self):
        """The columns of :meth:`columns` as a pandas DataFrame indexed by t (extra
        ``data``): one row per logged sample, as every array of the result (time along
        axis 0)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - the extra is installed in the tests
            raise ImportError("pandas is needed: pip install 'quadtrack[data]'") from exc
        cols = self.columns()
        t = cols.pop("t")
        return pd.DataFrame(cols, index=pd.Index(t, name="t"))

    def to_csv(self, path: str | Path) -> Path:
        """Write one row per logged sample (SI units, NED), atomically (see :class:`CSVLog`)."""
        with CSVLog(path, self.controller_state_names) as log:
            log.write(self.t, self.x, self.ref, self.wrench, self.wrench_cmd, self.omega)
        return Path(path)


def csv_header(controller_state_names) -> list[str]:
    """timeseries.csv columns: t, the 12 states, x_d … psi_d, the produced wrench, rotor
    speeds, the controller's states, the commanded wrench."""
    return ["t", *STATE_NAMES, "x_d", "y_d", "z_d", "psi_d", "thrust", "L", "M", "N",
            "w1", "w2", "w3", "w4", *controller_state_names,
            "thrust_cmd", "L_cmd", "M_cmd", "N_cmd"]


def csv_block(t, x, ref, u, uc, w, nctrl: int) -> np.ndarray:
    """The rows of :func:`csv_header` for n samples, as an (n, columns) array."""
    return np.column_stack([t, x[:, :IXC], ref[:, :, 0], u, w, x[:, IXC:IXC + nctrl], uc])


class CSVLog:
    """timeseries.csv written block by block (bounded memory), into ``NAME.partial`` and
    renamed to NAME when closed: a reader never sees a truncated file under the final
    name. A failure or Ctrl-C while writing leaves the previous NAME untouched (the
    partial file stays, named as such)."""

    def __init__(self, path: str | Path, controller_state_names=(), reference=None) -> None:
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.names = tuple(controller_state_names)
        self.reference = reference
        self.rows = 0
        self.fh = self.partial.open("w", newline="")
        self.fh.write(",".join(csv_header(self.names)) + "\n")

    def write(self, t, x, ref, u, uc, w) -> None:
        """Append samples (``ref`` None: evaluated from the reference given at creation)."""
        if ref is None:
            ref = self.reference.evaluate(t) if len(t) else np.zeros((0, 4, 5))
        np.savetxt(self.fh, csv_block(t, x, ref, u, uc, w, len(self.names)), fmt="%.10g",
                   delimiter=",")
        self.rows += len(t)

    def __call__(self, t, x, u, uc, w) -> None:
        """Engine sink (:func:`quadtrack.engines.run_rk4`): rows without the reference."""
        self.write(t, x, None, u, uc, w)

    def close(self, commit: bool = True) -> None:
        if self.fh.closed:
            return
        self.fh.flush()
        os.fsync(self.fh.fileno())
        self.fh.close()
        if commit:
            os.replace(self.partial, self.path)

    def __enter__(self) -> CSVLog:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(commit=exc_type is None)
