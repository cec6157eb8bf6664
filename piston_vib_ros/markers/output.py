"""piston/markers messages from solver outputs, for the dynamics node and for replay alike (no rclpy).

`MarkerOutput` holds the scene (scene.py), the rate limit and the frame: `due(stamp)` says whether a
sample is shown (at most `rate_hz` messages per second of stamp time; 0: never), `sample_message(...)`
gives the MarkerArray bytes of one sample, `due_messages(...)` those of a block of samples (replay),
`slap_message(events)` one MarkerArray of short-lived slap markers, stamped with each impact's stamp.
The secondary model's samples carry e_top_m / e_bottom_m; the others' are their x (no tilt).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.params import PistonParams
from piston_vib_ros.markers.cdr import MarkerArrayEncoder, encode_marker_array
from piston_vib_ros.markers.scene import ONE_CYLINDER, CylinderPlace, MarkerThrottle, PistonScene, PistonState
from piston_vib_ros.settings import DYNAMICS


@dataclass(frozen=True)
class MarkerSettings:
    """The node's marker settings (settings.DYNAMICS: marker_rate_hz, marker_magnification, marker_frame_id)."""

    rate_hz: float = DYNAMICS["marker_rate_hz"].default
    magnification: float = DYNAMICS["marker_magnification"].default
    frame_id: str = DYNAMICS["marker_frame_id"].default


class MarkerOutput:
    """Rate-limited piston/markers of one cylinder, drawn at `place` (see the module docstring)."""

    def __init__(self, params: PistonParams, model: str, settings: MarkerSettings, place: CylinderPlace = ONE_CYLINDER):
        self.scene = PistonScene.for_model(params, model, settings.magnification, place)
        self.throttle = MarkerThrottle(settings.rate_hz)
        self.frame_id = settings.frame_id
        self._encoder = MarkerArrayEncoder(settings.frame_id)

    @property
    def enabled(self) -> bool:
        return self.throttle.enabled

    def due(self, stamp_ns: int) -> bool:
        return self.throttle.due(stamp_ns)

    def sample_message(self, stamp_ns: int, theta_rad: float, x_m: float, e_top_m: float, e_bottom_m: float) -> bytes:
        state = PistonState(int(stamp_ns), float(theta_rad), float(x_m), float(e_top_m), float(e_bottom_m))
        return self._encoder.encode(self.scene.markers(state, arrays=True), state.stamp_ns)

    def due_messages(
        self,
        stamps_ns: NDArray[np.int64],
        theta_rad: NDArray[np.float64],
        x_m: NDArray[np.float64],
        e_top_m: NDArray[np.float64] | None = None,
        e_bottom_m: NDArray[np.float64] | None = None,
    ) -> list[tuple[int, bytes]]:
        """(row, MarkerArray bytes) of the due rows of a block of accepted samples in stamp order."""
        e_t = x_m if e_top_m is None else e_top_m
        e_b = x_m if e_bottom_m is None else e_bottom_m
        return [
            (i, self.sample_message(int(stamps_ns[i]), theta_rad[i], x_m[i], e_t[i], e_b[i]))
            for i in self.throttle.due_rows(stamps_ns).tolist()
        ]

    def slap_message(self, events: Sequence[Mapping[str, Any]]) -> bytes | None:
        """The slap markers of `events` (the pipeline's slap events), or None if there are none or markers are off."""
        if not events or not self.enabled:
            return None
        markers = [self.scene.slap_marker(ev) for ev in events]
        return encode_marker_array(markers, int(events[-1]["stamp_ns"]), self.frame_id)
