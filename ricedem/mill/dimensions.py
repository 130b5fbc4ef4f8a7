"""Dimensions of the seed's vertical circulation mill (Table 2, Fig. 1b).

Everything in metres.  Values from Table 2 are marked (T2); the others are
our choices where Fig. 1b leaves the dimension open, marked (choice) and
listed in docs/mill.md.  The scene file repeats them with comments; this
dataclass is the single place the builder and the statistics read them from.

Layout (z up along the shaft axis, origin at the centre of the hopper floor):

* hopper: a closed cylinder, 82 mm x 190 mm (T2), coaxial with the shaft;
  the grains rest in the annulus between hopper wall and screen/housing;
* roller shaft: 20 mm x 140 mm (T2), standing on the floor, z = 0 .. 140 mm;
* feed screw: 30 mm diameter, 12 mm pitch (T2) on the shaft from
  ``screw_z0`` to the start of the ribs (choice);
* screw housing: an octagonal tube like the screen from ``housing_z0`` to
  the start of the ribs; below it the screw is open to the hopper: the inlet
  (choice);
* ribs: two convex ribs, 80 mm long (T2), from ``rib_z0`` = 50 mm (choice),
  axial (90 deg) in the first 10 mm and 60 deg helices above, handed
  opposite to the screw (seed, section 5.1.2);
* screen: regular octagon of side 14.8 mm (T2) from ``rib_z0`` to
  ``rib_z0 + 80 mm``; the chamber is open at its top: the outlet.  Grains
  leaving it are flung over the screen's top edge and fall back into the
  hopper annulus: that is the circulation (choice: no separate return duct).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

MM = 1e-3


@dataclass(frozen=True)
class MillDimensions:
    hopper_diameter: float = 82 * MM       # (T2)
    hopper_height: float = 190 * MM        # (T2)
    shaft_diameter: float = 20 * MM        # (T2)
    shaft_height: float = 140 * MM         # (T2)
    screw_diameter: float = 30 * MM        # (T2)
    screw_pitch: float = 12 * MM           # (T2)
    screw_thickness: float = 1.5 * MM      # (choice) axial thickness of the flight
    screw_z0: float = 2 * MM               # (choice) lowest point of the flight
    screw_hand: str = "left"               # (choice) left-handed: conveys up for rpm > 0 about +z
    housing_z0: float = 20 * MM            # (choice) bottom of the screw housing; below: inlet
    rib_z0: float = 50 * MM                # (choice) start of the ribs = bottom of region 1
    rib_length: float = 80 * MM            # (T2) 'height' 80 mm
    rib_radial: float = 3.5 * MM           # (T2 'width', read as radial protrusion)
    rib_thickness: float = 4.2 * MM        # (T2 'thickness', read as tangential thickness)
    rib_straight: float = 10 * MM          # (seed 5.1.2) 90 deg in the first 10 mm region
    rib_angle_deg: float = 60.0            # (seed 5.1.2) helix inclination above, from horizontal
    n_ribs: int = 2                        # (seed) two convex ribs, opposite each other
    rib_embed: float = 0.5 * MM            # (choice) ribs/flights start this far inside the shaft
    screen_side: float = 14.8 * MM         # (T2) octagon side
    screen_sides: int = 8                  # (T2) octagonal
    screen_rotation: float = 0.0           # (choice) angle of the first face normal from +x, rad
    segments: int = 48                     # (choice) facets of the shaft / hopper circles
    max_edge: float = 1.0                  # (choice) longest triangle edge on flat walls (1 m: no
                                           # subdivision; few triangles keep the moving-wall update cheap)
    screw_segments_per_turn: int = 24      # (choice) facets of one screw turn
    rib_dz: float = 4 * MM                 # (choice) axial facet length of the twisted ribs
    gate_gap: float = 3 * MM               # (choice) restricted outlet: a fixed plate this far above
                                           # the screen's top edge (only the part "gate" uses it)
    gate_radius: float = 24 * MM           # (choice) outer radius of that plate (past the screen corners)
    region_height: float = 10 * MM         # (seed 5.1) eight regions of 10 mm
    n_regions: int = 8

    def __post_init__(self):
        if self.screw_hand not in ("left", "right"):
            raise ValueError(f"MillDimensions: screw_hand must be 'left' or 'right', got {self.screw_hand!r}")
        if self.screw_diameter / 2 >= self.screen_apothem:
            raise ValueError("MillDimensions: the screw does not fit inside the screen/housing octagon")
        if self.rib_outer_radius >= self.screen_apothem:
            raise ValueError("MillDimensions: the ribs touch the screen")
        if self.rib_z0 + self.rib_length > self.shaft_height:
            raise ValueError("MillDimensions: the ribs run past the top of the shaft")
        if self.hopper_diameter / 2 <= self.screen_circumradius:
            raise ValueError("MillDimensions: the hopper is narrower than the screen")
        if self.gate_gap <= 0 or self.gate_radius <= self.screen_circumradius:
            raise ValueError("MillDimensions: the gate needs gate_gap > 0 and gate_radius beyond "
                             "the screen's corners")
        if not (0 <= self.screw_z0 < self.housing_z0 < self.rib_z0):
            raise ValueError("MillDimensions: need 0 <= screw_z0 < housing_z0 < rib_z0")

    @classmethod
    def from_params(cls, params: dict | None) -> "MillDimensions":
        """Build from a (scene) dict; unknown keys are refused with their names."""
        params = dict(params or {})
        known = {f.name for f in fields(cls)}
        bad = sorted(set(params) - known)
        if bad:
            raise ValueError(f"mill dimensions: unknown key(s) {bad}; known: {sorted(known)}")
        return cls(**params)

    def to_dict(self) -> dict:
        return asdict(self)

    # derived quantities -------------------------------------------------
    @property
    def shaft_radius(self) -> float:
        return self.shaft_diameter / 2

    @property
    def screen_apothem(self) -> float:
        """Distance from the axis to a flat of the octagon."""
        return self.screen_side / (2 * math.tan(math.pi / self.screen_sides))

    @property
    def screen_circumradius(self) -> float:
        return self.screen_side / (2 * math.sin(math.pi / self.screen_sides))

    @property
    def screen_area(self) -> float:
        """Cross-section area inside the screen polygon."""
        return 0.5 * self.screen_sides * self.screen_side * self.screen_apothem

    @property
    def rib_outer_radius(self) -> float:
        return self.shaft_radius + self.rib_radial

    @property
    def rib_top(self) -> float:
        return self.rib_z0 + self.rib_length

    @property
    def screen_top(self) -> float:
        return self.rib_top

    def rib_horizontal_width(self, z: float) -> float:
        """Tangential width of a rib's horizontal cross-section at height z."""
        if z < self.rib_z0 + self.rib_straight:
            return self.rib_thickness
        return self.rib_thickness / math.sin(math.radians(self.rib_angle_deg))

    def free_area(self, z: float) -> float:
        """Horizontal area open to grains inside the screen at height z
        (screen polygon minus shaft minus ribs outside the shaft)."""
        a = self.screen_area - math.pi * self.shaft_radius ** 2
        if self.rib_z0 <= z < self.rib_top:
            a -= self.n_ribs * self.rib_horizontal_width(z) * self.rib_radial
        return a

    def region_volumes(self) -> list[float]:
        """Free volume of each of the regions (integrated exactly: the rib
        width only changes at rib_z0 + rib_straight)."""
        out = []
        for k in range(self.n_regions):
            z0 = self.rib_z0 + k * self.region_height
            z1 = z0 + self.region_height
            zk = self.rib_z0 + self.rib_straight
            parts = [(z0, min(z1, zk)), (max(z0, zk), z1)]
            v = sum((b - a) * self.free_area(0.5 * (a + b)) for a, b in parts if b > a)
            out.append(v)
        return out
