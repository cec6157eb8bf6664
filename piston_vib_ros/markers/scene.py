"""The piston as drawing primitives for piston/markers: pure geometry, no rclpy (docs/views.md).

Engine frame (`marker_frame_id`, default `engine`), metres: origin on the crank axis, z along the
cylinder axis away from the crank, x lateral (+ towards thrust, the models' sign), y along the crank
axis (a cylinder's place: `cylinder_y_m`, 0 for the one cylinder of today's models). Along z every
length is true; lateral motion (x) is magnified by `magnification` so that it can be seen: by default
the clearance is drawn as a tenth of the bore (`default_magnification`). The skirt's half-width is the
true piston radius, the bore walls stand at the radius plus the magnified clearance.

`PistonScene.markers(state)` returns the `Marker`s of one moment: bore walls, the skirt's two sides
(secondary model: coloured by the film thickness along each side, from `SkirtGeometry.film_m`; seed and
squeeze: displaced by x only, in grey), its top and bottom edges, the pin, the rod and the crank at the
true crank angle, and a text naming the magnification and the crank angle. `slap_marker(event)` is a
short-lived sphere at the point of impact of one slap event. markers/cdr.py serialises them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from piston_vib_core.params import PistonParams

# visualization_msgs/Marker type and action constants (the message's own values)
LINE_STRIP, LINE_LIST, SPHERE, TEXT_VIEW_FACING = 4, 5, 2, 9
ADD = 0

CLEARANCE_SHARE_OF_BORE = 0.1  # the default magnification draws the clearance as this share of the bore
SKIRT_POINTS = 11  # points along each side of the skirt (film colour samples)
SLAP_LIFETIME_NS = 250_000_000  # a slap marker stays this long (0.25 s)
_MARGIN = 0.25  # the bore walls reach this share of the skirt length beyond the skirt's travel

Rgba = tuple[float, float, float, float]
Point = tuple[float, float, float]
GREY: Rgba = (0.7, 0.7, 0.7, 1.0)
STEEL: Rgba = (0.45, 0.5, 0.55, 1.0)
WHITE: Rgba = (1.0, 1.0, 1.0, 1.0)
SLAP: Rgba = (1.0, 0.1, 0.1, 0.9)


@dataclass
class Marker:
    """One visualization_msgs/Marker, without header (stamp and frame are the array's)."""

    ns: str
    id: int
    type: int
    position: Point = (0.0, 0.0, 0.0)
    scale: Point = (1.0, 1.0, 1.0)
    color: Rgba = WHITE
    points: list[Point] = field(default_factory=list)
    colors: list[Rgba] = field(default_factory=list)
    text: str = ""
    lifetime_ns: int = 0  # 0: until replaced
    stamp_ns: int | None = None  # None: the array's stamp


@dataclass(frozen=True)
class PistonState:
    """What one moment of the run shows: the crank angle and the skirt ends' lateral displacements.

    `e_top_m`, `e_bottom_m`: the secondary model's skirt-end eccentricities; for seed and squeeze both
    are the piston's lateral displacement x (no tilt). `x_m` is the pin axis' lateral displacement.
    """

    stamp_ns: int
    theta_rad: float
    x_m: float
    e_top_m: float
    e_bottom_m: float


def default_magnification(params: PistonParams) -> float:
    """The lateral magnification that draws the clearance as a tenth of the bore."""
    return CLEARANCE_SHARE_OF_BORE * 2.0 * params.piston_radius_m / params.clearance_m


def film_colour(h_m: float, clearance_m: float) -> Rgba:
    """Film thickness as colour: red at contact (h <= 0), yellow at one clearance, blue at two or more."""
    t = min(max(h_m / (2.0 * clearance_m), 0.0), 1.0)
    if t < 0.5:
        return (1.0, 2.0 * t, 0.0, 1.0)
    return (2.0 * (1.0 - t), 2.0 * (1.0 - t), 2.0 * t - 1.0, 1.0)


class PistonScene:
    """Marker geometry of one cylinder (see the module docstring).

    `film_m(vt_rad, z_m, e_top_m, e_bottom_m)`: the film thickness at skirt angle vt (0 thrust, pi
    anti-thrust) and distance z from the skirt's top edge, or None to draw the sides in grey.
    """

    def __init__(
        self,
        params: PistonParams,
        magnification: float = 0.0,
        film_m: Callable[[float, np.ndarray, float, float], np.ndarray] | None = None,
        cylinder: int = 0,
        cylinder_y_m: float = 0.0,
    ):
        self.params = params
        self.magnification = magnification if magnification > 0 else default_magnification(params)
        self.film_m = film_m
        self.cylinder = cylinder
        self.y_m = cylinder_y_m
        p = params
        self.radius_m, self.length_m, self.clearance_m = p.piston_radius_m, p.skirt_length_m, p.clearance_m
        self.top_from_pin_m = p.skirt_top_from_pin_m
        self.pin_offset_m = p.pin_offset_m
        self.wall_x_m = self.radius_m + self.magnification * self.clearance_m
        rc, rod = p.crank_radius_m, p.rod_length_m
        margin = _MARGIN * self.length_m
        self.wall_top_m = rc + rod + self.top_from_pin_m + margin
        self.wall_bottom_m = rod - rc + self.top_from_pin_m - self.length_m - margin
        self._z_skirt = np.linspace(0.0, self.length_m, SKIRT_POINTS)  # from the top edge down
        self._line_m = self.radius_m / 25.0
        self._slap_id = 0

    @classmethod
    def for_model(cls, params: PistonParams, model: str, magnification: float = 0.0) -> PistonScene:
        """The scene of `model`: with the secondary's film thickness as colour, else grey sides."""
        film = None
        if model == "secondary":
            from piston_vib_core.models.secondary.geometry import SkirtGeometry
            from piston_vib_core.models.secondary.params import SecondaryParams

            film = SkirtGeometry.from_params(SecondaryParams.from_piston_params(params)).film_m
        return cls(params, magnification, film)

    def ns(self, part: str) -> str:
        return f"cylinder{self.cylinder}/{part}"

    def pin_z_m(self, theta_rad: float) -> float:
        """The pin's height above the crank axis (kinematics.pin_position_m of one angle, in floats)."""
        rc, rod = self.params.crank_radius_m, self.params.rod_length_m
        return rc * math.cos(theta_rad) + math.sqrt(rod * rod - (rc * math.sin(theta_rad)) ** 2)

    def skirt_x_m(self, e_m: float) -> float:
        """Drawn lateral position of the piston axis for a true displacement `e_m`."""
        return self.magnification * e_m

    def skirt_sides(self, state: PistonState) -> tuple[list[Point], list[Point]]:
        """(thrust side, anti-thrust side) of the skirt outline, top edge first."""
        z_top = self.pin_z_m(state.theta_rad) + self.top_from_pin_m
        w_b = self._z_skirt / self.length_m
        axis = self.magnification * (state.e_top_m * (1.0 - w_b) + state.e_bottom_m * w_b)
        zs = z_top - self._z_skirt
        y = self.y_m
        thrust = [(float(a + self.radius_m), y, float(z)) for a, z in zip(axis, zs, strict=True)]
        anti = [(float(a - self.radius_m), y, float(z)) for a, z in zip(axis, zs, strict=True)]
        return thrust, anti

    def markers(self, state: PistonState) -> list[Marker]:
        """Every marker of one moment (the slap markers are `slap_marker`'s)."""
        y, r, line = self.y_m, self.radius_m, self._line_m
        walls = [
            (self.wall_x_m, y, self.wall_bottom_m),
            (self.wall_x_m, y, self.wall_top_m),
            (-self.wall_x_m, y, self.wall_bottom_m),
            (-self.wall_x_m, y, self.wall_top_m),
        ]
        thrust, anti = self.skirt_sides(state)
        if self.film_m is not None:
            c = self.clearance_m
            h_thrust = self.film_m(0.0, self._z_skirt, state.e_top_m, state.e_bottom_m)
            h_anti = self.film_m(math.pi, self._z_skirt, state.e_top_m, state.e_bottom_m)
            thrust_colours = [film_colour(float(h), c) for h in h_thrust]
            anti_colours = [film_colour(float(h), c) for h in h_anti]
        else:
            thrust_colours = anti_colours = [GREY] * len(thrust)
        theta = state.theta_rad
        z_pin = self.pin_z_m(theta)
        pin = (self.skirt_x_m(state.x_m) + self.pin_offset_m, y, z_pin)
        rc = self.params.crank_radius_m
        # the crank pin sits opposite the thrust side while the crank turns from TDC (rod angle > 0)
        crank_pin = (-rc * math.sin(theta), y, rc * math.cos(theta))
        crank_deg = math.degrees(theta) % 360.0
        m, c_um = self.magnification, self.clearance_m * 1e6
        text = (
            f"lateral x{m:.0f} (clearance {c_um:.1f} um drawn as {m * self.clearance_m * 1e3:.1f} mm), "
            f"crank {crank_deg:.1f} deg"
        )
        return [
            Marker(self.ns("bore"), 0, LINE_LIST, scale=(line, 0, 0), color=STEEL, points=walls),
            Marker(
                self.ns("skirt_thrust"), 0, LINE_STRIP, scale=(2 * line, 0, 0), points=thrust, colors=thrust_colours
            ),
            Marker(
                self.ns("skirt_anti_thrust"), 0, LINE_STRIP, scale=(2 * line, 0, 0), points=anti, colors=anti_colours
            ),
            Marker(
                self.ns("skirt_edges"),
                0,
                LINE_LIST,
                scale=(line, 0, 0),
                color=GREY,
                points=[thrust[0], anti[0], thrust[-1], anti[-1]],
            ),
            Marker(self.ns("pin"), 0, SPHERE, position=pin, scale=(0.3 * r, 0.3 * r, 0.3 * r), color=STEEL),
            Marker(self.ns("rod"), 0, LINE_LIST, scale=(3 * line, 0, 0), color=STEEL, points=[crank_pin, pin]),
            Marker(
                self.ns("crank"), 0, LINE_LIST, scale=(4 * line, 0, 0), color=STEEL, points=[(0.0, y, 0.0), crank_pin]
            ),
            Marker(
                self.ns("text"),
                0,
                TEXT_VIEW_FACING,
                position=(0.0, y, self.wall_top_m + 2 * r),
                scale=(0, 0, 0.25 * r),
                color=WHITE,
                text=text,
            ),
        ]

    def slap_marker(self, event: Mapping[str, Any]) -> Marker:
        """A short-lived sphere where a skirt end hit the bore: `event` as the pipeline's slap events
        (crank_deg, end top/bottom, side thrust/anti-thrust, stamp_ns), drawn at the wall of its side at
        the height of its end at the impact's crank angle."""
        side = 1.0 if event["side"] == "thrust" else -1.0
        z_end = self.pin_z_m(math.radians(float(event["crank_deg"]))) + self.top_from_pin_m
        if event["end"] != "top":
            z_end -= self.length_m
        self._slap_id = (self._slap_id + 1) % 2**31
        d = 0.4 * self.radius_m
        return Marker(
            self.ns("slap"),
            self._slap_id,
            SPHERE,
            position=(side * self.wall_x_m, self.y_m, z_end),
            scale=(d, d, d),
            color=SLAP,
            lifetime_ns=SLAP_LIFETIME_NS,
            stamp_ns=int(event["stamp_ns"]),
        )


class MarkerThrottle:
    """At most one marker message per 1 / rate_hz of stamp time, whatever the input rate (0: none).

    A stamp is due when it falls in a later period bin (floor(stamp / period)) than the last one shown;
    a stamp before the last one shown (a new run) is due too.
    """

    def __init__(self, rate_hz: float):
        self.period_ns = round(1e9 / rate_hz) if rate_hz > 0 else 0
        self._last_bin: int | None = None

    @property
    def enabled(self) -> bool:
        return self.period_ns > 0

    def due(self, stamp_ns: int) -> bool:
        if not self.period_ns:
            return False
        b = stamp_ns // self.period_ns
        if self._last_bin is not None and b == self._last_bin:
            return False
        self._last_bin = b
        return True

    def due_rows(self, stamps_ns: Sequence[int] | np.ndarray) -> np.ndarray:
        """Indices of the due rows of rising `stamps_ns` (a chunk of replay), in order."""
        stamps = np.asarray(stamps_ns, np.int64)
        if not self.period_ns or stamps.size == 0:
            return np.empty(0, np.intp)
        bins = stamps // self.period_ns
        first = np.concatenate(([True], bins[1:] != bins[:-1]))
        if self._last_bin is not None and bins[0] == self._last_bin:
            first[0] = False
        self._last_bin = int(bins[-1])
        return np.flatnonzero(first)
