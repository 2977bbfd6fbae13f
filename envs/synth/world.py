"""The simulated world behind a synthetic clip: a curving road and the traffic on it.

:class:`Road` is the centre line of the ego lane as a function of arc length,
built from a smooth curvature profile κ(s); :meth:`Road.frame` expresses it in
the camera frame of one instant (:class:`RoadFrame`), so that any point given
as (distance along the road ahead of the camera, lateral offset) maps to
camera coordinates (X right, Z forward). :class:`World` moves the ego car and
the other vehicles one video frame at a time: every car follows the car ahead
in its lane with the intelligent driver model, other cars change lanes (a
smooth lateral move over a few seconds) when blocked or when they prefer
another lane and the gaps allow it, and cars that drift too far ahead or behind
are recycled at the other end so the density stays constant. The ego "human
driver" never changes lane; it keeps its lane with a small lateral wander.

Every random choice comes from the one ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from videodrive.envs.synth.scenarios import EGO_LANE, FPS, N_LANES, Scenario

#: Resolution of the road's arc-length grid (m).
ROAD_DS = 0.5
#: The part of the road around the camera that a frame needs (m behind, m ahead).
FRAME_BEHIND_M, FRAME_AHEAD_M = 30.0, 330.0
#: Traffic lives in this window around the camera (m behind, m ahead); cars leaving it are recycled.
WINDOW_BEHIND_M, WINDOW_AHEAD_M = 120.0, 260.0
#: Seconds of traffic simulated before the first frame, so the clip starts in settled traffic.
WARMUP_S = 15.0
#: The camera sits this far behind the ego car's front bumper (m).
CAMERA_SETBACK_M = 1.0

# Intelligent driver model parameters: max acceleration, comfortable braking,
# jam distance, time headway (other cars; the ego driver keeps a longer one).
IDM_A, IDM_B, IDM_S0, IDM_T, EGO_T = 1.2, 2.0, 2.5, 1.0, 1.1

#: Body colours of cars (RGB): white, silver, grey, black, red, blue, dark green, beige.
CAR_COLOURS: tuple[tuple[int, int, int], ...] = (
    (225, 225, 222), (175, 178, 182), (110, 112, 116), (35, 36, 40),
    (150, 28, 30), (40, 62, 120), (38, 70, 52), (190, 175, 140),
)
#: Colours of truck boxes.
TRUCK_COLOURS: tuple[tuple[int, int, int], ...] = ((232, 232, 228), (200, 198, 190), (170, 60, 40), (60, 90, 140))


def smoothstep(p: float) -> float:
    """Smooth 0→1 ramp with zero slope at both ends (used for lane changes)."""
    p = min(max(p, 0.0), 1.0)
    return p * p * (3.0 - 2.0 * p)


def slowdowns(rng: np.random.Generator, duration_s: float) -> list[tuple[float, float, float]]:
    """Traffic waves over a clip: (centre time, half-width, depth), one every 25–50 s."""
    waves, t = [], rng.uniform(8.0, 30.0)
    while t < duration_s + 20.0:
        waves.append((float(t), float(rng.uniform(4.0, 8.0)), float(rng.uniform(0.3, 0.55))))
        t += rng.uniform(25.0, 50.0)
    return waves


# --------------------------------------------------------------------------- road


def curvature_profile(rng: np.random.Generator, scenario: Scenario, length_m: float) -> np.ndarray:
    """κ(s) on the road grid: alternating straights and curves, smoothed into clothoid-like ramps.

    Starts with a straight of 40–90 m (so the ego car is not born mid-curve),
    then draws curve and straight lengths and curve curvatures from the
    scenario's ranges; a curve bends the other way from the previous one with
    probability ``scenario.alternate``. The piecewise-constant target is
    smoothed with a 60 m Hann window, so κ and the heading change smoothly.
    """
    n = int(math.ceil(length_m / ROAD_DS)) + 1
    kappa = np.zeros(n)
    s = rng.uniform(40.0, 90.0) + WINDOW_BEHIND_M
    sign = 1.0 if rng.random() < 0.5 else -1.0
    while s < length_m:
        curve = rng.uniform(*scenario.curve_length_m)
        k = rng.uniform(*scenario.curve_kappa)
        a, b = int(s / ROAD_DS), int(min(s + curve, length_m) / ROAD_DS)
        kappa[a:b] = sign * k
        s += curve + rng.uniform(*scenario.straight_length_m)
        if rng.random() < scenario.alternate:
            sign = -sign
    window = np.hanning(int(60.0 / ROAD_DS) | 1)
    return np.convolve(kappa, window / window.sum(), mode="same")


@dataclass
class RoadFrame:
    """The road in the camera frame of one instant.

    ``d`` is a grid of distances along the road from the camera (m); ``xc``,
    ``zc`` the camera coordinates of the ego-lane centre line at those
    distances, ``phi`` the road's heading there relative to the camera
    (radians, + = turning right). ``heading`` is the camera's absolute heading
    (radians), used to scroll the distant scenery.
    """

    d: np.ndarray
    xc: np.ndarray
    zc: np.ndarray
    phi: np.ndarray
    heading: float

    def to_camera(self, d: np.ndarray, x: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Camera (X, Z) of road points ``d`` m ahead along the road and ``x`` m right of the ego lane centre."""
        d = np.asarray(d, dtype=np.float64)
        xc = np.interp(d, self.d, self.xc)
        zc = np.interp(d, self.d, self.zc)
        phi = np.interp(d, self.d, self.phi)
        return xc + x * np.cos(phi), zc - x * np.sin(phi)


@dataclass
class Road:
    """The ego lane's centre line in world coordinates, on a grid of arc length ``s``.

    ``s0`` is the arc length of the first grid point; ``kappa`` the curvature,
    ``theta`` the heading (radians from north, clockwise), ``east``/``north``
    the position (m) at each grid point.
    """

    s0: float
    kappa: np.ndarray
    theta: np.ndarray
    east: np.ndarray
    north: np.ndarray

    @classmethod
    def generate(cls, rng: np.random.Generator, scenario: Scenario, length_m: float) -> Road:
        """A road of ``length_m`` metres (starting ``WINDOW_BEHIND_M`` behind s = 0) for the scenario."""
        kappa = curvature_profile(rng, scenario, length_m)
        theta = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ROAD_DS)])
        east = np.concatenate([[0.0], np.cumsum(np.sin(0.5 * (theta[1:] + theta[:-1])) * ROAD_DS)])
        north = np.concatenate([[0.0], np.cumsum(np.cos(0.5 * (theta[1:] + theta[:-1])) * ROAD_DS)])
        return cls(-WINDOW_BEHIND_M, kappa, theta, east, north)

    @property
    def length(self) -> float:
        return (len(self.kappa) - 1) * ROAD_DS

    def curvature_at(self, s: float) -> float:
        """κ at arc length ``s`` (1/m)."""
        return float(np.interp(s - self.s0, np.arange(len(self.kappa)) * ROAD_DS, self.kappa))

    def frame(self, s_cam: float, x_cam: float) -> RoadFrame:
        """The road seen by a camera at arc length ``s_cam``, ``x_cam`` m right of the lane centre, facing along it."""
        i0 = int(math.floor((s_cam - self.s0 - FRAME_BEHIND_M) / ROAD_DS))
        i1 = int(math.ceil((s_cam - self.s0 + FRAME_AHEAD_M) / ROAD_DS)) + 1
        if i0 < 0 or i1 > len(self.kappa):
            raise IndexError(f"camera at s={s_cam:.1f} m is outside the generated road")
        sl = slice(i0, i1)
        s = self.s0 + np.arange(i0, i1) * ROAD_DS
        # Camera pose: on the centre line at s_cam (interpolated), shifted x_cam to the right.
        grid = self.s0 + np.arange(len(self.kappa)) * ROAD_DS
        th = float(np.interp(s_cam, grid, self.theta))
        e0 = float(np.interp(s_cam, grid, self.east)) + x_cam * math.cos(th)
        n0 = float(np.interp(s_cam, grid, self.north)) - x_cam * math.sin(th)
        de, dn = self.east[sl] - e0, self.north[sl] - n0
        c, sn = math.cos(th), math.sin(th)
        # Camera axes: X along the right normal (cos θ, −sin θ), Z along the tangent (sin θ, cos θ).
        xc = de * c - dn * sn
        zc = de * sn + dn * c
        return RoadFrame(d=s - s_cam, xc=xc, zc=zc, phi=self.theta[sl] - th, heading=th)


# ------------------------------------------------------------------------ traffic


@dataclass
class Vehicle:
    """One car or truck (or the ego car) on the road.

    ``s`` is the arc length of its rear bumper, ``v`` its speed (m/s);
    ``v_mean`` the speed it likes, ``v_des`` its current desired speed (it
    drifts around ``v_mean``). A lane change moves it from ``lane_from`` to
    ``lane_to`` as ``progress`` runs from 0 to 1 over ``change_s`` seconds;
    ``progress == 1`` means it is in ``lane_to``. ``vid`` is its instance id
    (1..255) in the segmentation maps; ``cls`` its COCO class id (2 car,
    7 truck).
    """

    vid: int
    s: float
    v: float
    v_mean: float
    v_des: float
    length: float
    width: float
    height: float
    cls: int
    colour: tuple[int, int, int]
    lane_from: int
    lane_to: int
    progress: float = 1.0
    change_s: float = 3.0
    is_ego: bool = False

    @property
    def lane(self) -> float:
        """Current lane as a number (fractional during a lane change)."""
        return self.lane_from + (self.lane_to - self.lane_from) * smoothstep(self.progress)

    @property
    def lanes(self) -> frozenset[int]:
        """The lanes it occupies (two during a lane change)."""
        return frozenset((self.lane_from, self.lane_to))

    @property
    def changing(self) -> bool:
        return self.progress < 1.0

    @property
    def front(self) -> float:
        return self.s + self.length


@dataclass
class World:
    """The ego car, the traffic and the road of one synthetic clip, advanced one frame per :meth:`step`.

    Build with :meth:`create`. ``s_cam``/``x_cam`` give the camera's place on
    the road; :meth:`road_frame` the road as the camera sees it. ``t`` is the
    clip time (s; negative during the warm-up). ``lane_changes`` counts the
    lane changes started since the clip began. ``slowdowns`` are the traffic
    waves (centre time s, half-width s, depth): everyone's desired speed dips
    by up to ``depth`` around each centre, so gaps shrink and the cars ahead
    come closer, then open again.
    """

    scenario: Scenario
    rng: np.random.Generator
    road: Road
    ego: Vehicle
    vehicles: list[Vehicle]
    n_target: int
    wander: tuple[float, float, float, float]
    slowdowns: list[tuple[float, float, float]]
    t: float = -WARMUP_S
    lane_changes: int = 0
    _next_id: int = 1

    # ------------------------------------------------------------ creation
    @classmethod
    def create(cls, scenario: Scenario, seed: np.random.SeedSequence, frames: int, traffic: float) -> World:
        """A world for ``frames`` frames of ``scenario`` with ``traffic`` vehicles per lane per 100 m, warmed up.

        ``seed`` is split into independent streams for the road, the driver
        (wander and traffic waves) and the traffic; each is consumed in order,
        so a shorter clip of the same seed is a prefix of a longer one.
        """
        road_ss, driver_ss, traffic_ss = seed.spawn(3)
        duration = WARMUP_S + frames / FPS
        length = WINDOW_BEHIND_M + duration * (scenario.ego_speed + 8.0) + FRAME_AHEAD_M + 200.0
        road = Road.generate(np.random.default_rng(road_ss), scenario, length)
        driver = np.random.default_rng(driver_ss)
        wander = (driver.uniform(9.0, 14.0), driver.uniform(0, 2 * math.pi), driver.uniform(3.5, 5.5), driver.uniform(0, 2 * math.pi))
        ego = Vehicle(
            vid=0, s=0.0, v=scenario.ego_speed, v_mean=scenario.ego_speed, v_des=scenario.ego_speed,
            length=4.6, width=1.85, height=1.5, cls=2, colour=(0, 0, 0),
            lane_from=EGO_LANE, lane_to=EGO_LANE, is_ego=True,
        )
        window = WINDOW_BEHIND_M + WINDOW_AHEAD_M
        n_target = int(round(traffic * N_LANES * window / 100.0))
        world = cls(scenario, np.random.default_rng(traffic_ss), road, ego, [], n_target, wander,
                    slowdowns(driver, frames / FPS))
        world._populate()
        for _ in range(int(round(WARMUP_S * FPS))):
            world.step()
        world.t, world.lane_changes = 0.0, 0
        return world

    def _new_id(self) -> int:
        """The next free instance id in 1..255 (ids cycle, skipping ones in use)."""
        used = {v.vid for v in self.vehicles}
        for _ in range(255):
            vid = self._next_id
            self._next_id = self._next_id % 255 + 1
            if vid not in used:
                return vid
        raise RuntimeError("more than 255 vehicles at once")

    def _lane_speed(self, lane: int) -> float:
        """A desired speed for a vehicle in ``lane``: the left lane is fastest, the right slowest."""
        base = self.scenario.ego_speed + (EGO_LANE - lane) * 4.0
        return float(np.clip(base + self.rng.normal(0.0, 1.8), 12.0, 40.0))

    def _make_vehicle(self, s: float, lane: int, v_mean: float) -> Vehicle:
        rng = self.rng
        if lane == N_LANES - 1 and rng.random() < 0.3:  # trucks keep to the right lane
            length, width, height, cls = rng.uniform(8.0, 12.0), 2.5, rng.uniform(3.2, 3.8), 7
            colour = TRUCK_COLOURS[int(rng.integers(len(TRUCK_COLOURS)))]
            v_mean = min(v_mean, self.scenario.ego_speed - 3.0)
        else:
            length, width, height, cls = rng.uniform(4.1, 4.9), rng.uniform(1.7, 1.9), rng.uniform(1.4, 1.6), 2
            colour = CAR_COLOURS[int(rng.integers(len(CAR_COLOURS)))]
        return Vehicle(
            vid=self._new_id(), s=s, v=v_mean, v_mean=v_mean, v_des=v_mean, length=length, width=width,
            height=height, cls=cls, colour=colour, lane_from=lane, lane_to=lane,
        )

    def _free(self, s: float, length: float, lane: int, margin: float) -> bool:
        """Whether [s, s + length] in ``lane`` is at least ``margin`` m from every vehicle there."""
        for o in self.vehicles + [self.ego]:
            if lane in o.lanes and s < o.front + margin and o.s < s + length + margin:
                return False
        return True

    def _populate(self) -> None:
        """Scatter the initial traffic over the window at free spots."""
        s_cam = self.s_cam
        for _ in range(self.n_target * 20):
            if len(self.vehicles) >= self.n_target:
                break
            lane = int(self.rng.integers(N_LANES))
            s = s_cam + self.rng.uniform(-WINDOW_BEHIND_M, WINDOW_AHEAD_M - 15.0)
            veh = self._make_vehicle(s, lane, self._lane_speed(lane))
            if self._free(s, veh.length, lane, 12.0):
                self.vehicles.append(veh)

    # -------------------------------------------------------------- camera
    @property
    def s_cam(self) -> float:
        """Arc length of the camera (on the ego car, just behind its front bumper)."""
        return self.ego.front - CAMERA_SETBACK_M

    @property
    def x_cam(self) -> float:
        """The ego driver's lateral offset from the lane centre (m, + right): a slow, small wander."""
        t1, p1, t2, p2 = self.wander
        a, t = self.scenario.wander_m, self.t
        return a * (0.7 * math.sin(2 * math.pi * t / t1 + p1) + 0.3 * math.sin(2 * math.pi * t / t2 + p2))

    def road_frame(self) -> RoadFrame:
        """The road as the camera sees it now."""
        return self.road.frame(self.s_cam, self.x_cam)

    def set_ego_lanes(self, lane_from: int, lane_to: int) -> None:
        """Put the ego car in lanes ``lane_from``..``lane_to`` (the same lane twice: one lane; two neighbours: astride
        their line) for the steps that follow: who follows it, whom it follows and which gaps it closes.

        The clips never call it (their ego driver keeps the ego lane); a closed loop whose agent steers the ego car
        across the road does (:mod:`videodrive.envs.loop`).
        """
        if not (0 <= lane_from < N_LANES and 0 <= lane_to < N_LANES):
            raise ValueError(f"lanes {lane_from}, {lane_to} are not lanes of the {N_LANES}-lane road")
        self.ego.lane_from, self.ego.lane_to, self.ego.progress = lane_from, lane_to, 1.0

    # ---------------------------------------------------------------- step
    def step(self) -> None:
        """Advance the world by one video frame (1/FPS s)."""
        dt = 1.0 / FPS
        everyone = sorted(self.vehicles + [self.ego], key=lambda o: o.s)
        factor = self.speed_factor()
        accel = {id(o): self._idm(o, self._leader(o, everyone), factor) for o in everyone}
        for o in everyone:
            self._drift_desired_speed(o, dt)
            o.v = max(0.0, o.v + accel[id(o)] * dt)
            o.s += o.v * dt
            if o.changing:
                o.progress = min(1.0, o.progress + dt / o.change_s)
                if not o.changing:
                    o.lane_from = o.lane_to
        self._separate(sorted(self.vehicles + [self.ego], key=lambda o: o.s))
        for o in self.vehicles:
            if not o.changing and o.cls != 7:
                self._maybe_change_lane(o, dt)
        self._recycle()
        self.t += dt

    def _leader(self, o: Vehicle, everyone: list[Vehicle]) -> Vehicle | None:
        """The nearest vehicle ahead of ``o`` that shares a lane with it."""
        best = None
        for other in everyone:
            if other is o or other.s <= o.s or not (other.lanes & o.lanes):
                continue
            if best is None or other.s < best.s:
                best = other
        return best

    def speed_factor(self) -> float:
        """How much the traffic waves scale everyone's desired speed now (1 = no wave)."""
        factor = 1.0
        for centre, half, depth in self.slowdowns:
            if abs(self.t - centre) < half:
                factor -= depth * 0.5 * (1.0 + math.cos(math.pi * (self.t - centre) / half))
        return max(factor, 0.2)

    def _idm(self, o: Vehicle, leader: Vehicle | None, factor: float = 1.0) -> float:
        """Intelligent-driver-model acceleration of ``o`` behind ``leader`` (desired speed scaled by ``factor``)."""
        v0 = max(o.v_des * factor, 1.0)
        free = 1.0 - (o.v / v0) ** 4
        if leader is None:
            return IDM_A * free
        gap = max(leader.s - o.front, 0.1)
        headway = EGO_T if o.is_ego else IDM_T
        s_star = IDM_S0 + o.v * headway + o.v * (o.v - leader.v) / (2.0 * math.sqrt(IDM_A * IDM_B))
        return max(IDM_A * (free - (max(s_star, IDM_S0) / gap) ** 2), -8.0)

    def _drift_desired_speed(self, o: Vehicle, dt: float) -> None:
        """Let the desired speed wander around its mean (an Ornstein–Uhlenbeck process, τ = 20 s, clamped)."""
        tau, sigma = 20.0, 2.5 if o.is_ego else 1.8
        o.v_des += (o.v_mean - o.v_des) * dt / tau + sigma * math.sqrt(2.0 * dt / tau) * self.rng.normal()
        o.v_des = min(max(o.v_des, 0.6 * o.v_mean), o.v_mean + 5.0)  # bounded, so the road is always long enough

    def _separate(self, everyone: list[Vehicle]) -> None:
        """Keep at least half a metre between bumpers (guards against integration overshoot).

        ``everyone`` is sorted by ``s``; a follower too close to its leader is
        moved back and slowed to the leader's speed (the ego car is never moved
        back: its leader is moved forward instead, so the camera path stays smooth).
        """
        for i, o in enumerate(everyone):
            for other in everyone[i + 1 :]:
                if not other.lanes & o.lanes:
                    continue
                if other.s < o.front + 0.5:
                    if o.is_ego:
                        other.s = o.front + 0.5
                    else:
                        o.s = other.s - o.length - 0.5
                    o.v = min(o.v, other.v)
                break

    def _maybe_change_lane(self, o: Vehicle, dt: float) -> None:
        """Start a lane change when blocked or when another lane suits the vehicle, if the gaps allow it.

        Trucks never change lanes (they keep to the right lane).
        """
        everyone = self.vehicles + [self.ego]
        leader = self._leader(o, everyone)
        lane = o.lane_to
        blocked = leader is not None and leader.s - o.front < 45.0 and leader.v < o.v_des - 2.0
        candidates = [lane - 1, lane + 1] if blocked else []
        if not blocked and o.v_des > self.scenario.ego_speed + 2.5 and lane > 0:
            candidates = [lane - 1]  # fast cars move left
        elif not blocked and o.v_des < self.scenario.ego_speed - 2.5 and lane < N_LANES - 1:
            candidates = [lane + 1]  # slow ones keep right
        rate = 0.35 if blocked else (0.08 if candidates else 0.02)
        if not candidates:
            candidates = [lane - 1, lane + 1]
        if self.rng.random() >= rate * dt:
            return
        candidates = [c for c in candidates if 0 <= c < N_LANES]
        if not candidates:
            return
        target = candidates[int(self.rng.integers(len(candidates)))]
        if self._gap_ok(o, target):
            o.lane_to, o.progress, o.change_s = target, 0.0, float(self.rng.uniform(2.5, 4.0))
            if self.t >= 0.0:
                self.lane_changes += 1

    def _gap_ok(self, o: Vehicle, lane: int) -> bool:
        """Whether ``o`` can move into ``lane``: room ahead and behind (more in front of the ego car)."""
        for other in self.vehicles + [self.ego]:
            if other is o or lane not in other.lanes:
                continue
            if other.s >= o.s:  # ahead of o
                if other.s - o.front < max(10.0, 0.6 * o.v + 3.0 * (o.v - other.v)):
                    return False
            else:  # behind o: it must not have to brake hard (the ego car least of all)
                need = max(12.0 if other.is_ego else 8.0, 0.7 * other.v + 3.0 * (other.v - o.v))
                if o.s - other.front < need:
                    return False
        return True

    def _recycle(self) -> None:
        """Move vehicles that left the window to the other end, keeping the traffic density."""
        s_cam = self.s_cam
        for i, o in enumerate(self.vehicles):
            d = o.s - s_cam
            if -WINDOW_BEHIND_M <= o.front - s_cam and d <= WINDOW_AHEAD_M:
                continue
            new = self._respawn(ahead=d < 0)
            if new is not None:
                self.vehicles[i] = new

    def _respawn(self, ahead: bool) -> Vehicle | None:
        """A new vehicle at the far end of the window (ahead) or behind the ego car; None if no room."""
        rng, s_cam = self.rng, self.s_cam
        for _ in range(6):
            lane = int(rng.integers(N_LANES))
            if ahead:
                s = s_cam + rng.uniform(WINDOW_AHEAD_M - 40.0, WINDOW_AHEAD_M - 5.0)
                v_mean = self._lane_speed(lane)
            else:
                s = s_cam - rng.uniform(WINDOW_BEHIND_M - 30.0, WINDOW_BEHIND_M - 10.0)
                v_mean = max(self._lane_speed(lane), self.ego.v + rng.uniform(2.0, 6.0))
            if self._free(s - 5.0, 20.0, lane, 12.0):
                veh = self._make_vehicle(s, lane, v_mean)
                veh.v = v_mean if ahead else max(v_mean, self.ego.v + 1.0)
                return veh
        return None
