"""The piston as drawing primitives for piston/markers: pure geometry, no rclpy (docs/views.md).

Engine frame (`marker_frame_id`, default `engine`), metres: origin on the crank axis, z along the
cylinder axis away from the crank, x lateral (+ towards thrust, the models' sign), y along the crank
axis. One cylinder is drawn at y = 0 in the x-z plane. An engine's cylinder c is drawn at its place
(`CylinderPlace`): y = its position along the crank axis from the block point (cylinder 1 at the
smallest y) and its cylinder axis turned from z by its bank angle beta_c about y, towards -x for
beta_c > 0 (a point at (u, w) of the cylinder's own lateral-axial plane is drawn at
(u cos beta_c - w sin beta_c, u sin beta_c + w cos beta_c)). The crank pin of a cylinder at angle
theta_c from its own top dead centre is then at angle theta_c + beta_c from z, so the cylinders that
share a throw draw one crank pin. Along a cylinder's axis every length is true; lateral motion is
magnified by `magnification` so that it can be seen: by default the clearance is drawn as a tenth
of the bore (`default_magnification`). The skirt's half-width is the true piston radius, the bore
walls stand at the radius plus the magnified clearance.

`PistonScene.markers(state)` returns the `Marker`s of one moment: bore walls, the skirt's two sides
(secondary model: coloured by the film thickness along each side, from `SkirtGeometry.film_m`; seed and
squeeze: displaced by x only, in grey), its top and bottom edges, the pin, the rod and the crank at the
true crank angle, and a text naming the magnification and the crank angle. `slap_marker(event)` is a
short-lived sphere at the point of impact of one slap event. markers/cdr.py serialises them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from piston_vib_core.params import PistonParams

if TYPE_CHECKING:
    from piston_vib_core.models.secondary.geometry import SkirtGeometry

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
    points: Any = field(default_factory=list)  # list of Point, or an (n, 3) array
    colors: Any = field(default_factory=list)  # list of Rgba, or an (n, 4) array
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


def film_colours(h_m: np.ndarray, clearance_m: float) -> np.ndarray:
    """Film thickness as colour, (n, 4) RGBA of h_m's n values: red at contact (h <= 0), yellow at one
    clearance, blue at two or more (below one clearance (1, 2t, 0), above (2 - 2t, 2 - 2t, 2t - 1), t = h / 2c)."""
    t = np.clip(np.ravel(h_m) / (2.0 * clearance_m), 0.0, 1.0)
    up, down = 2.0 * t, 2.0 * (1.0 - t)
    out = np.empty((t.size, 4))
    np.minimum(down, 1.0, out=out[:, 0])
    np.minimum(up, down, out=out[:, 1])
    np.maximum(up - 1.0, 0.0, out=out[:, 2])
    out[:, 3] = 1.0
    return out


def film_colour(h_m: float, clearance_m: float) -> Rgba:
    """`film_colours` of one thickness."""
    r, g, b, a = film_colours(np.array([h_m]), clearance_m)[0].tolist()
    return (r, g, b, a)


def _points(rows: np.ndarray) -> list[Any]:
    """An (n, k) array as a list of n tuples of floats (what `Marker.points` / `colors` hold)."""
    return [tuple(row) for row in rows.tolist()]


@dataclass(frozen=True)
class CylinderPlace:
    """Where a cylinder is drawn (module docstring): its number (namespaces `cylinderK/`; 0 for the one
    cylinder of a single-cylinder node), its position along the crank axis [m] and its bank angle [deg]."""

    cylinder: int = 0
    y_m: float = 0.0
    bank_deg: float = 0.0


ONE_CYLINDER = CylinderPlace()  # a single-cylinder node's piston: at the origin, upright


class PistonScene:
    """Marker geometry of one cylinder (see the module docstring).

    `skirt`: the secondary model's skirt geometry, whose film thickness (`SkirtGeometry.film_m`) along the
    thrust (skirt angle 0) and anti-thrust (pi) sides colours them, or None to draw the sides in grey.
    `cylinder`, `cylinder_y_m`, `bank_deg`: the cylinder's `CylinderPlace`.
    """

    def __init__(
        self,
        params: PistonParams,
        magnification: float = 0.0,
        skirt: SkirtGeometry | None = None,
        cylinder: int = 0,
        cylinder_y_m: float = 0.0,
        bank_deg: float = 0.0,
    ):
        self.params = params
        self.magnification = magnification if magnification > 0 else default_magnification(params)
        self.skirt = skirt
        self.cylinder = cylinder
        self.y_m = cylinder_y_m
        bank = math.radians(bank_deg)
        # None: the cylinder stands along z and nothing is turned (every single-cylinder node)
        self._turn_cs: tuple[float, float] | None = (math.cos(bank), math.sin(bank)) if bank_deg else None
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
        x, y = self.wall_x_m, self.y_m
        self._walls = self._turned(np.array([(x, y, self.wall_bottom_m), (x, y, self.wall_top_m),
                                             (-x, y, self.wall_bottom_m), (-x, y, self.wall_top_m)]))  # fmt: skip
        self._grey = np.tile(GREY, (SKIRT_POINTS, 1))
        self._side_angles = np.array([[0.0], [math.pi]])
        # the centred skirt's film at the drawn points: fixed, computed once
        self._film_base: Any = None if skirt is None else skirt.base_m(self._side_angles, self._z_skirt)
        self._slap_id = 0

    @classmethod
    def for_model(
        cls, params: PistonParams, model: str, magnification: float = 0.0, place: CylinderPlace = ONE_CYLINDER
    ) -> PistonScene:
        """The scene of `model` at `place`: with the secondary's film thickness as colour, else grey sides."""
        skirt = None
        if model == "secondary":
            from piston_vib_core.models.secondary.geometry import SkirtGeometry
            from piston_vib_core.models.secondary.params import SecondaryParams

            skirt = SkirtGeometry.from_params(SecondaryParams.from_piston_params(params))
        return cls(params, magnification, skirt, place.cylinder, place.y_m, place.bank_deg)

    def _turned(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points of the cylinder's own x-z plane turned by its bank angle (in place; module docstring)."""
        if self._turn_cs is not None:
            c, s = self._turn_cs
            u, w = points[..., 0].copy(), points[..., 2].copy()
            points[..., 0] = u * c - w * s
            points[..., 2] = u * s + w * c
        return points

    def _turned_point(self, x: float, y: float, z: float) -> Point:
        """`_turned` of one point, in floats."""
        if self._turn_cs is None:
            return (x, y, z)
        c, s = self._turn_cs
        return (x * c - z * s, y, x * s + z * c)

    def ns(self, part: str) -> str:
        return f"cylinder{self.cylinder}/{part}"

    def pin_z_m(self, theta_rad: float) -> float:
        """The pin's height above the crank axis (kinematics.pin_position_m of one angle, in floats)."""
        rc, rod = self.params.crank_radius_m, self.params.rod_length_m
        return rc * math.cos(theta_rad) + math.sqrt(rod * rod - (rc * math.sin(theta_rad)) ** 2)

    def skirt_x_m(self, e_m: float) -> float:
        """Drawn lateral position of the piston axis for a true displacement `e_m`."""
        return self.magnification * e_m

    def skirt_sides_array(self, state: PistonState) -> np.ndarray:
        """(2, SKIRT_POINTS, 3): the thrust side then the anti-thrust side of the skirt outline, top edge first."""
        z_top = self.pin_z_m(state.theta_rad) + self.top_from_pin_m
        w_b = self._z_skirt / self.length_m
        axis = self.magnification * (state.e_top_m * (1.0 - w_b) + state.e_bottom_m * w_b)
        out = np.empty((2, axis.size, 3))
        out[0, :, 0] = axis + self.radius_m
        out[1, :, 0] = axis - self.radius_m
        out[:, :, 1] = self.y_m
        out[:, :, 2] = z_top - self._z_skirt
        return self._turned(out)

    def skirt_sides(self, state: PistonState) -> tuple[list[Point], list[Point]]:
        """(thrust side, anti-thrust side) of the skirt outline, top edge first."""
        thrust, anti = (_points(side) for side in self.skirt_sides_array(state))
        return thrust, anti

    def markers(self, state: PistonState, arrays: bool = False) -> list[Marker]:
        """Every marker of one moment (the slap markers are `slap_marker`'s). `arrays`: points and colours
        as numpy arrays ((n, 3), (n, 4); what `cdr.MarkerArrayEncoder` takes cheaply), else lists of tuples."""
        y, r, line = self.y_m, self.radius_m, self._line_m
        sides = self.skirt_sides_array(state)
        if self.skirt is not None:
            c = self.clearance_m
            # both sides in one call: (2, n) film thicknesses at skirt angles 0 (thrust) and pi
            h = self.skirt.film_on_base_m(self._film_base, self._side_angles, self._z_skirt, state.e_top_m,
                                          state.e_bottom_m)  # fmt: skip
            both = film_colours(h, c)
            colours: Any = (both[: h.shape[1]], both[h.shape[1] :])
        else:
            colours = (self._grey, self._grey)
        theta = state.theta_rad
        z_pin = self.pin_z_m(theta)
        pin = self._turned_point(self.skirt_x_m(state.x_m) + self.pin_offset_m, y, z_pin)
        rc = self.params.crank_radius_m
        # the crank pin sits opposite the thrust side while the crank turns from TDC (rod angle > 0)
        crank_pin = self._turned_point(-rc * math.sin(theta), y, rc * math.cos(theta))
        crank_deg = math.degrees(theta) % 360.0
        m, c_um = self.magnification, self.clearance_m * 1e6
        text = (
            f"lateral x{m:.0f} (clearance {c_um:.1f} um drawn as {m * self.clearance_m * 1e3:.1f} mm), "
            f"crank {crank_deg:.1f} deg"
        )
        edges: Any = sides[[0, 1, 0, 1], [0, 0, -1, -1]]  # thrust top, anti top, thrust bottom, anti bottom
        rod: Any = np.array([crank_pin, pin])
        crank: Any = np.array([(0.0, y, 0.0), crank_pin])
        if arrays:
            walls: Any = self._walls
            thrust, anti = sides[0], sides[1]
            thrust_colours, anti_colours = colours
        else:
            walls = _points(self._walls)
            thrust, anti, edges, rod, crank = (_points(x) for x in (sides[0], sides[1], edges, rod, crank))
            thrust_colours, anti_colours = (_points(x) for x in colours)
        return [
            Marker(self.ns("bore"), 0, LINE_LIST, scale=(line, 0, 0), color=STEEL, points=walls),
            Marker(
                self.ns("skirt_thrust"), 0, LINE_STRIP, scale=(2 * line, 0, 0), points=thrust, colors=thrust_colours
            ),
            Marker(
                self.ns("skirt_anti_thrust"), 0, LINE_STRIP, scale=(2 * line, 0, 0), points=anti, colors=anti_colours
            ),
            Marker(self.ns("skirt_edges"), 0, LINE_LIST, scale=(line, 0, 0), color=GREY, points=edges),
            Marker(self.ns("pin"), 0, SPHERE, position=pin, scale=(0.3 * r, 0.3 * r, 0.3 * r), color=STEEL),
            Marker(self.ns("rod"), 0, LINE_LIST, scale=(3 * line, 0, 0), color=STEEL, points=rod),
            Marker(self.ns("crank"), 0, LINE_LIST, scale=(4 * line, 0, 0), color=STEEL, points=crank),
            Marker(
                self.ns("text"),
                0,
                TEXT_VIEW_FACING,
                position=self._turned_point(0.0, y, self.wall_top_m + 2 * r),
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
            position=self._turned_point(side * self.wall_x_m, self.y_m, z_end),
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
