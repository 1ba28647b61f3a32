"""Features: what rollouts record about the model's entities besides the planning state.

A feature is a position (3 numbers), an orientation quaternion (4, w x y z) or a linear
velocity (3) of a site, body or geom, in world coordinates. The loader appends one MuJoCo frame
sensor per feature (``framepos``, ``framequat``, ``framelinvel``; a body's is its frame, MuJoCo's
``xbody``), so every rollout records them with the state, for goals, costs and heuristics that
speak of entities. Features of a node are one flat vector; the tree and the propagator call it
``sites`` (the first features were site positions).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: the feature quantities: MuJoCo sensor type and width
QUANTITIES = {
    "pos": (mujoco.mjtSensor.mjSENS_FRAMEPOS, 3),
    "quat": (mujoco.mjtSensor.mjSENS_FRAMEQUAT, 4),
    "linvel": (mujoco.mjtSensor.mjSENS_FRAMELINVEL, 3),
}

#: the sensor's object type for each entity kind (a body's frame, not its inertial frame)
SENSOR_OBJ = {"site": mujoco.mjtObj.mjOBJ_SITE, "body": mujoco.mjtObj.mjOBJ_XBODY, "geom": mujoco.mjtObj.mjOBJ_GEOM}


@dataclass(frozen=True)
class Feature:
    """One recorded quantity of one entity: columns ``start .. start + width`` of the features."""

    kind: str  # "site" | "body" | "geom"
    name: str
    quantity: str  # "pos" | "quat" | "linvel"
    start: int

    @property
    def width(self) -> int:
        return QUANTITIES[self.quantity][1]

    @property
    def columns(self) -> np.ndarray:
        return np.arange(self.start, self.start + self.width)

    @property
    def label(self) -> str:
        """``kind:name`` for a position, ``kind:name.quantity`` otherwise."""
        base = f"{self.kind}:{self.name}"
        return base if self.quantity == "pos" else f"{base}.{self.quantity}"

    @property
    def sensor_name(self) -> str:
        if self.kind == "site" and self.quantity == "pos":
            return f"aomj_site_{self.name}"
        return f"aomj_{self.quantity}_{self.kind}_{self.name}"


class FeatureList:
    """The features a problem records, in the order they were asked for (so the same spec
    always gives the same columns)."""

    def __init__(self) -> None:
        self.features: list[Feature] = []

    @property
    def width(self) -> int:
        return sum(f.width for f in self.features)

    def columns(self, kind: str, name: str, quantity: str) -> np.ndarray:
        """The columns of ``quantity`` of entity ``kind:name``, recorded from now on."""
        for f in self.features:
            if (f.kind, f.name, f.quantity) == (kind, name, quantity):
                return f.columns
        f = Feature(kind, name, quantity, self.width)
        self.features.append(f)
        return f.columns

    def add_sensors(self, spec: mujoco.MjSpec) -> None:
        """Append one frame sensor per feature to the model being built."""
        for f in self.features:
            spec.add_sensor(name=f.sensor_name, type=QUANTITIES[f.quantity][0], objtype=SENSOR_OBJ[f.kind],
                            objname=f.name)
