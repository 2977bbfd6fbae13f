"""The built-in synthetic scenarios and the fixed geometry they share.

Everything a synthetic clip depends on, apart from its seed, lives here: the
dashcam (:data:`CAMERA`), the road layout (three 3.5 m lanes, the ego car in
the middle one) and, per scenario, how long the clip is, how curved the road
is, day or night, and how dense the traffic is. The three scenarios stand in
for the paper's videos V1 (straight, day), V2 (curved, day) and V3 (curved,
night).
"""

from __future__ import annotations

from dataclasses import dataclass

from videodrive.envs.camera import Camera

#: Source resolution of every synthetic clip (16:9); the MDP resizes to w×w.
SOURCE_SIZE: tuple[int, int] = (640, 360)
#: Frame rate of every synthetic clip.
FPS: float = 25.0

#: The dashcam of every synthetic clip. Mounted 3.0 m high (a truck or bus
#: dashcam) with the horizon at 0.55 of the height, so that at the agent row of
#: the w×w frame (y = w − 21) the two lines of the ego lane sit at about 0.38w
#: and 0.62w and the road edges inside the frame (about 0.15w and 0.85w): an
#: agent can leave the road (its box wholly outside an edge), as the MDP's
#: "off road" ending needs. At a given row the lateral scale depends only on the
#: height and the horizon ((v − v0)/h px per metre), not on the field of view. Perception backends that invert the flat-road
#: geometry (the ground-plane depth prior) should use this camera for these clips.
CAMERA = Camera(width=SOURCE_SIZE[0], height=SOURCE_SIZE[1], hfov_deg=70.0, mount_height_m=3.0, horizon=0.55)

#: Number of lanes of the road, and the lane the ego car drives in (0 = left-most).
N_LANES: int = 3
EGO_LANE: int = 1
#: Lane width in metres.
LANE_WIDTH_M: float = 3.5
#: Painted dash length and dash period (dash + gap) of the lane separators, metres.
DASH_M: float = 3.0
DASH_PERIOD_M: float = 12.0


@dataclass(frozen=True)
class Scenario:
    """One built-in synthetic clip: its length, road shape, light and traffic.

    ``curve_kappa`` is the range of |κ| (1/m) of the curves (κ > 0 bends
    right); ``curve_length_m`` and ``straight_length_m`` the ranges of the
    lengths of curves and of the straights between them; ``alternate`` the
    probability that a curve bends the other way from the previous one.
    ``traffic`` is the default density in vehicles per lane per 100 m;
    ``ego_speed`` the ego driver's cruising speed (m/s); ``wander_m`` the
    amplitude of the ego driver's lateral wander inside the lane.
    """

    name: str
    description: str
    frames: int
    night: bool
    traffic: float
    curve_kappa: tuple[float, float]
    curve_length_m: tuple[float, float]
    straight_length_m: tuple[float, float]
    alternate: float = 0.75
    ego_speed: float = 25.0
    wander_m: float = 0.12


#: The built-in scenarios by name (stand-ins for the paper's V1, V2, V3).
SCENARIOS: dict[str, Scenario] = {
    "straight-day": Scenario(
        name="straight-day",
        description="nearly straight three-lane highway by day (stand-in for the paper's V1)",
        frames=983,
        night=False,
        traffic=1.4,
        curve_kappa=(0.0, 1.0 / 5000.0),
        curve_length_m=(300.0, 600.0),
        straight_length_m=(200.0, 500.0),
        ego_speed=26.0,
        wander_m=0.08,
    ),
    "curved-day": Scenario(
        name="curved-day",
        description="winding three-lane highway by day, continuous left and right curves (stand-in for V2)",
        frames=1800,
        night=False,
        traffic=1.4,
        curve_kappa=(1.0 / 450.0, 1.0 / 220.0),
        curve_length_m=(140.0, 320.0),
        straight_length_m=(30.0, 120.0),
        ego_speed=23.0,
    ),
    "curved-night": Scenario(
        name="curved-night",
        description="winding three-lane highway at night, headlights only (stand-in for V3)",
        frames=1800,
        night=True,
        traffic=1.2,
        curve_kappa=(1.0 / 450.0, 1.0 / 220.0),
        curve_length_m=(140.0, 320.0),
        straight_length_m=(30.0, 120.0),
        ego_speed=22.0,
    ),
}


def lane_centre_offset(lane: float) -> float:
    """Lateral offset (m, + right) of a lane's centre (fractional during a lane change) from the ego lane's."""
    return (lane - EGO_LANE) * LANE_WIDTH_M


#: Painted lines of the road: (lateral offset from the ego lane centre in m, kind),
#: kind "edge-left" (solid yellow), "dashed" (white separators), "edge-right" (solid white).
LANE_LINES: tuple[tuple[float, str], ...] = tuple(
    [(lane_centre_offset(-0.5), "edge-left")]
    + [(lane_centre_offset(i + 0.5), "dashed") for i in range(N_LANES - 1)]
    + [(lane_centre_offset(N_LANES - 0.5), "edge-right")]
)
