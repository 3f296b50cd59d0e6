"""What a controller sees of the plant: the state estimate, late and noisy (``Sensor``).

The HROM and MuJoCo loops (``wair.sim.hrom_loop``, ``wair.sim.hrom_mpc``, ``wair.sim.mujoco_loop``)
decide every control step from an observed state while the plant integrates the true one: the
state of ``delay_steps`` control steps ago (the start state before the run has that many), plus
independent Gaussian noise of the given standard deviations, drawn from the sensor's own
generator (``seed``), so a run is reproducible. The state is the plant's (``HromPlant``):
``[p_B (m, world), Phi_C (rad, the chart's ZYX Euler angles), pdot_B (m/s, world), Phidot_C
(rad/s, their rates)]``; ``position_std`` applies to each of p_B's three entries, ``attitude_std``
to Phi_C's, ``velocity_std`` to pdot_B's and ``rate_std`` to Phidot_C's. The checks and the log
stay on the true state. Without a sensor (``None``) the controller sees the true state itself.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..params import real_number

#: Largest delay, control steps, and largest standard deviations (position m, attitude rad,
#: velocity m/s, rate rad/s): beyond them a state estimate is not one.
DELAY_MAX = 1000
STD_MAX = {"position_std": 1.0, "attitude_std": 1.0, "velocity_std": 10.0, "rate_std": 10.0}


@dataclass(frozen=True)
class Sensor:
    """The state estimate a controller decides from (module docstring). Checked when made
    (ValueError naming the field): ``delay_steps`` an integer in [0, ``DELAY_MAX``], each standard
    deviation in [0, ``STD_MAX``], ``seed`` an integer >= 0."""

    delay_steps: int = 0  # control steps
    position_std: float = 0.0  # m, each of p_B's entries
    attitude_std: float = 0.0  # rad, each chart Euler angle
    velocity_std: float = 0.0  # m/s, each of pdot_B's entries
    rate_std: float = 0.0  # rad/s, each Euler angle rate
    seed: int = 0  # of the noise's generator

    def __post_init__(self) -> None:
        for name in ("delay_steps", "seed"):
            value = getattr(self, name)
            top = DELAY_MAX if name == "delay_steps" else None
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise ValueError(f"{name}: expected an integer >= 0, got {value!r}")
            if top is not None and value > top:
                raise ValueError(f"{name}: expected at most {top} control steps, got {value}")
            object.__setattr__(self, name, int(value))
        for name, top in STD_MAX.items():
            value = real_number(
                name, getattr(self, name), lambda v, t=top: 0 <= v <= t, f"a value in [0, {top:g}]"
            )
            object.__setattr__(self, name, value)

    @property
    def std(self) -> np.ndarray:
        """The noise's standard deviation of each of the 12 state entries."""
        blocks = (self.position_std, self.attitude_std, self.velocity_std, self.rate_std)
        return np.repeat(np.array(blocks, dtype=float), 3)

    def readings(self) -> SensorReadings:
        """A fresh reader of this sensor for one run."""
        return SensorReadings(self)


class SensorReadings:
    """One run's readings of a ``Sensor``: the states of the last ``delay_steps`` control steps
    and the noise's generator. ``observe(x)`` each control step, in order; ``restart(x)`` when the
    run starts over from ``x`` (the history becomes ``x``)."""

    def __init__(self, sensor: Sensor) -> None:
        self._std = sensor.std
        self._noisy = bool(self._std.any())
        self._rng = np.random.default_rng(sensor.seed)
        self._past: deque[np.ndarray] = deque(maxlen=sensor.delay_steps + 1)

    def observe(self, x: np.ndarray) -> np.ndarray:
        """What the controller sees at this step of the plant's state ``x`` (12): the state
        ``delay_steps`` steps ago (or the first state seen, before there were as many), plus noise."""
        if not self._past:
            self._past.extend([x] * (self._past.maxlen - 1))
        self._past.append(x)
        seen = self._past[0]
        if self._noisy:
            return seen + self._std * self._rng.standard_normal(seen.shape[0])
        return seen

    def restart(self, x: np.ndarray) -> np.ndarray:
        """Forget the history (the run starts over from ``x``); ``observe(x)``."""
        self._past.clear()
        return self.observe(x)
