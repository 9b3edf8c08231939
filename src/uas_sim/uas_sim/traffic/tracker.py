"""Track manager: ADS-B / MAVLink / radar reports -> stable, fused, coasted tracks with declared bounds.

- Cooperative reports (with an ICAO address) go to the track holding that address; a new address first tries
  to adopt a radar-only track inside the gate, so a radar track keeps its id when its identity becomes known.
- Radar plots are associated to the nearest track inside a chi-square gate on the Mahalanobis distance
  (predicted position covariance + plot covariance), at most one plot per track per `radar_revisit`;
  unassociated plots start tentative tracks, confirmed after `confirm_hits` plots.
- Fusion: every associated report updates one constant-velocity Kalman filter (kalman.py), so sources are weighed
  by their declared covariances. A plot older than the track (at most one batch) updates through z = p - lag v.
- Coasting: between reports the track is predicted; sigma grows. Drop after `coop_timeout` (any track that had
  an identity) or `radar_timeout` (radar-only) without an update.
- Rejected reports are counted per cause (`rejected`): nonfinite, impossible_speed, bad_time, out_of_order,
  jump (far outside the gate of its own ICAO track), duplicate_icao (a second, self-consistent position stream
  under the same address).
- Hard bounds (set membership, docs/traffic.md "Declared bounds"): with sensor errors inside the reports'
  bounds and |acceleration| <= max_accel, |p_hat - p| <= pos_bound and |v_hat - v| <= vel_bound per axis.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from uas_sim.traffic import kalman
from uas_sim.traffic.track import EmitterCategory, Report, Source, Track


@dataclass(frozen=True)
class TrackerConfig:
    gate_chi2: float = 16.27  # radar association gate, chi2(3) 99.9 %
    jump_chi2: float = 60.0  # beyond this a cooperative report does not belong to its ICAO track
    max_speed: float = 350.0  # [m/s] reports faster than this are impossible (680 kt)
    max_accel: float = 15.0  # [m/s^2] declared bound on aircraft acceleration (for the hard bounds)
    accel_psd_horizontal: float = 4.0  # Kalman q [m^2/s^3]
    accel_psd_vertical: float = 1.0
    coop_timeout: float = 15.0  # [s]
    radar_timeout: float = 20.0  # [s] 5 scans of a 4 s radar: P(5 misses | Pd 0.85) < 1e-4
    coop_source_window: float = 3.0  # [s] a track is ADSB/MAVLINK/FUSED while its last ICAO report is this recent
    radar_source_window: float = 10.0  # [s] ... and RADAR/FUSED while its last plot is this recent
    radar_revisit: float = 1.0  # [s] min time between two plots on one track; < 1 scan (traffic node: scan / 2)
    confirm_hits: int = 2
    new_track_vel_sigma: float = 100.0  # [m/s] velocity sigma of a track started from a radar plot
    duplicate_window: float = 5.0  # [s] a far report consistent with the previous far one within this window
    max_future: float = 1.0  # [s] reports stamped further ahead of `now` are rejected
    max_lag: float = 1.0  # [s] a report at most this much older than its track still updates it (out of sequence)
    plot_history: int = 6  # radar plots kept per radar-only track for its velocity bound

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not value > 0:
                raise ValueError(f"tracker.{name}: must be > 0, got {value}")

    @property
    def q(self) -> np.ndarray:
        return np.array([self.accel_psd_horizontal, self.accel_psd_horizontal, self.accel_psd_vertical])


@dataclass
class _State:
    track_id: int
    x: np.ndarray
    p: np.ndarray
    t: float
    pos_bound: np.ndarray
    vel_bound: np.ndarray
    icao: int | None = None
    callsign: str = ""
    category: EmitterCategory = EmitterCategory.NO_INFO
    on_ground: bool = False
    coop_source: Source | None = None
    last_coop: float = -math.inf
    last_radar: float = -math.inf
    hits: int = 1
    plots: deque = field(default_factory=deque)  # (t, z, bound) of the last radar plots (radar-only tracks)


class _Stack:
    """Every track's state as arrays for one batch of plots (vectorised gating); rows follow `states` and are
    refreshed after each update."""

    def __init__(self, states: list[_State]) -> None:
        self.states = states
        self.x = np.array([s.x for s in states]).reshape(-1, 6)
        self.p = np.array([s.p for s in states]).reshape(-1, 6, 6)
        self.t = np.array([s.t for s in states], dtype=float)
        self.last_radar = np.array([s.last_radar for s in states], dtype=float)
        self.pos_bound = np.array([s.pos_bound for s in states]).reshape(-1, 3)
        self.vel_bound = np.array([s.vel_bound for s in states]).reshape(-1, 3)
        self.coop = np.array([s.icao is not None for s in states], dtype=bool)

    def refresh(self, k: int) -> None:
        s = self.states[k]
        self.x[k], self.p[k], self.t[k], self.last_radar[k] = s.x, s.p, s.t, s.last_radar
        self.pos_bound[k], self.vel_bound[k], self.coop[k] = s.pos_bound, s.vel_bound, s.icao is not None

    def append(self, s: _State) -> None:
        self.states.append(s)
        self.x, self.p = np.vstack([self.x, s.x]), np.concatenate([self.p, s.p[None]])
        self.t, self.last_radar = np.append(self.t, s.t), np.append(self.last_radar, s.last_radar)
        self.pos_bound, self.vel_bound = (
            np.vstack([self.pos_bound, s.pos_bound]),
            np.vstack([self.vel_bound, s.vel_bound]),
        )
        self.coop = np.append(self.coop, s.icao is not None)


class TrackManager:
    """Feed `update(reports, now)`, read `tracks(now)`; all times are sim time [s]."""

    def __init__(self, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        self._tracks: dict[int, _State] = {}
        self._by_icao: dict[int, int] = {}
        self._ghost: dict[int, Report] = {}  # last rejected far report per ICAO (duplicate detection)
        self._next_id = 1
        self.rejected: Counter[str] = Counter()
        self.created = 0
        self.dropped = 0

    # -- public ------------------------------------------------------------------------------------------------
    def update(self, reports: list[Report], now: float) -> None:
        """Apply a batch of reports: cooperative ones first (time order), then radar plots (time order)."""
        good = [r for r in reports if self._valid(r, now)]
        for r in sorted((r for r in good if r.icao is not None), key=lambda r: r.time):
            self._cooperative(r)
        self._drop_stale(now)
        plots = sorted((r for r in good if r.icao is None), key=lambda r: r.time)
        if plots:
            stack = _Stack(list(self._tracks.values()))
            for r in plots:
                self._radar(r, stack)

    def tracks(self, now: float) -> list[Track]:
        """Confirmed tracks coasted to `now` (the stored state is not changed), sorted by id."""
        self._drop_stale(now)
        return [
            self._publish(s, now) for s in sorted(self._tracks.values(), key=lambda s: s.track_id) if self._confirmed(s)
        ]

    # -- validation ----------------------------------------------------------------------------------------------
    def _valid(self, r: Report, now: float) -> bool:
        arrays = [r.pos, r.pos_cov, r.pos_bound] + ([r.vel, r.vel_cov, r.vel_bound] if r.vel is not None else [])
        # one sum per array: NaN and +-Inf propagate into it (inf - inf is NaN), so this is the finiteness check
        if not (math.isfinite(r.time) and all(math.isfinite(float(np.sum(a))) for a in arrays)):
            return self._reject("nonfinite")
        if r.time > now + self.config.max_future:
            return self._reject("bad_time")
        if np.any(np.diag(r.pos_cov) <= 0) or (r.vel_cov is not None and np.any(np.diag(r.vel_cov) <= 0)):
            return self._reject("nonfinite")
        if r.vel is not None and np.linalg.norm(r.vel) > self.config.max_speed:
            return self._reject("impossible_speed")
        return True

    def _reject(self, cause: str) -> bool:
        self.rejected[cause] += 1
        return False

    # -- cooperative reports ---------------------------------------------------------------------------------------
    def _cooperative(self, r: Report) -> None:
        tid = self._by_icao.get(r.icao)
        if tid is None:
            s = self._adopt_radar_track(r) or self._new_track(r)
            self._by_icao[r.icao] = s.track_id
            s.icao = r.icao
            s.plots.clear()
        else:
            s = self._tracks[tid]
            if r.time < s.t - self.config.max_lag:
                self._reject("out_of_order")
                return
            if not self._fits(s, r):
                self._classify_far_report(s, r)
                return
        self._apply(s, r)
        s.callsign = r.callsign or s.callsign
        s.category = r.category if r.category != EmitterCategory.NO_INFO else s.category
        s.on_ground, s.coop_source, s.last_coop = r.on_ground, r.source, r.time
        s.hits = max(s.hits, self.config.confirm_hits)

    def _fits(self, s: _State, r: Report) -> bool:
        """Inside the jump gate of its own track, or consistent with the track's and the report's hard bounds."""
        dt = r.time - s.t  # < 0 for an out-of-sequence report: predict backwards, inflate by |dt|
        f = kalman.transition(dt)
        x, p = f @ s.x, f @ s.p @ f.T + kalman.process_noise(abs(dt), self.config.q)
        e = r.pos - x[:3]
        if kalman.mahalanobis2(e, p[:3, :3] + r.pos_cov) <= self.config.jump_chi2:
            return True
        dt = abs(dt)
        reach = s.pos_bound + s.vel_bound * dt + 0.5 * self.config.max_accel * dt**2 + r.pos_bound
        return bool(np.all(np.abs(e) <= reach))

    def _classify_far_report(self, s: _State, r: Report) -> None:
        ghost = self._ghost.get(r.icao)
        self._ghost[r.icao] = r
        if ghost is not None and 0 <= r.time - ghost.time <= self.config.duplicate_window:
            reach = self.config.max_speed * (r.time - ghost.time) + np.linalg.norm(r.pos_bound + ghost.pos_bound)
            if np.linalg.norm(r.pos - ghost.pos) <= reach:
                self._reject("duplicate_icao")
                return
        self._reject("jump")

    def _adopt_radar_track(self, r: Report) -> _State | None:
        """A radar-only track inside the gate of a new ICAO's first report takes that identity (stable id)."""
        best, best_d2 = None, self.config.gate_chi2
        for s in self._tracks.values():
            if s.icao is not None or r.time < s.t - 1e-9:
                continue
            x, p = kalman.predict(s.x, s.p, r.time - s.t, self.config.q)
            d2 = float(kalman.mahalanobis2(r.pos - x[:3], p[:3, :3] + r.pos_cov))
            if d2 < best_d2:
                best, best_d2 = s, d2
        return best

    # -- radar plots ------------------------------------------------------------------------------------------------
    def _radar(self, r: Report, stack: _Stack) -> None:
        idx = np.flatnonzero(r.time - stack.last_radar >= self.config.radar_revisit)
        if idx.size:
            lag = r.time - stack.t[idx]  # > 0: predict forward; < 0: plot older than the track
            x, p = stack.x[idx], stack.p[idx]
            pos = x[:, :3] + lag[:, None] * x[:, 3:]
            lag_c = lag[:, None, None]
            qpp = np.abs(lag_c) ** 3 / 3 * np.diag(self.config.q)
            ppos = p[:, :3, :3] + lag_c * (p[:, :3, 3:] + p[:, 3:, :3]) + lag_c**2 * p[:, 3:, 3:] + qpp
            d2 = kalman.mahalanobis2(r.pos - pos, ppos + r.pos_cov)
            j = self._choose(stack, idx, d2, r, pos, lag)
            if j is not None:
                k = int(idx[j])
                s = stack.states[k]
                self._apply(s, r)
                s.last_radar, s.hits = r.time, s.hits + 1
                if s.icao is None:
                    s.plots.append((r.time, r.pos, r.pos_bound))
                    while len(s.plots) > self.config.plot_history:
                        s.plots.popleft()
                    s.vel_bound = np.minimum(s.vel_bound, self._plot_velocity_bound(s))
                stack.refresh(k)
                return
        s = self._new_track(r)
        s.last_radar = r.time
        s.plots.append((r.time, r.pos, r.pos_bound))
        stack.append(s)

    def _choose(
        self, stack: _Stack, idx: np.ndarray, d2: np.ndarray, r: Report, pos: np.ndarray, lag: np.ndarray
    ) -> int | None:
        """Index into idx for a plot: inside the gate, cooperative tracks first (identity and better accuracy);
        outside every gate, a track whose hard bounds are consistent with the plot's (a plot in the 0.1 % tail
        must not start a duplicate track that then steals the plots of a well-tracked aircraft)."""
        gated = d2 <= self.config.gate_chi2
        for mask in (gated & stack.coop[idx], gated):
            if mask.any():
                return int(np.flatnonzero(mask)[np.argmin(d2[mask])])
        alag = np.abs(lag)[:, None]
        reach = stack.pos_bound[idx] + stack.vel_bound[idx] * alag + 0.5 * self.config.max_accel * alag**2
        consistent = np.all(np.abs(r.pos - pos) <= reach + r.pos_bound, axis=1)
        if consistent.any():
            return int(np.flatnonzero(consistent)[np.argmin(d2[consistent])])
        return None

    def _plot_velocity_bound(self, s: _State) -> np.ndarray:
        """|v_hat - v| from plot differences: v(t_n) in (z_n - z_i)/T +- (b_n + b_i)/T +- max_accel T / 2."""
        tn, zn, bn = s.plots[-1]
        best = np.full(3, np.inf)
        for ti, zi, bi in list(s.plots)[:-1]:
            span = tn - ti
            mean_v = (zn - zi) / span
            b = (bn + bi) / span + self.config.max_accel * span / 2
            best = np.minimum(best, np.abs(s.x[3:] - mean_v) + b + self.config.max_accel * abs(s.t - tn))
        return best

    # -- filter ------------------------------------------------------------------------------------------------------
    def _new_track(self, r: Report) -> _State:
        cfg = self.config
        vel = np.zeros(3) if r.vel is None else r.vel
        vel_cov = np.eye(3) * cfg.new_track_vel_sigma**2 if r.vel is None else r.vel_cov
        vel_bound = np.full(3, cfg.max_speed) if r.vel is None else r.vel_bound.copy()
        p = np.zeros((6, 6))
        p[:3, :3], p[3:, 3:] = r.pos_cov, vel_cov
        s = _State(self._next_id, np.concatenate([r.pos, vel]), p, r.time, r.pos_bound.copy(), vel_bound)
        self._tracks[s.track_id] = s
        self._next_id += 1
        self.created += 1
        return s

    def _apply(self, s: _State, r: Report) -> None:
        """Kalman update with the report and the set-membership update of the hard bounds."""
        cfg = self.config
        lag = s.t - r.time  # >= 0 for a plot older than the track
        if lag < 0:
            self._coast(s, r.time)
            lag = 0.0
        prev_x = s.x
        q_lag = kalman.process_noise(lag, cfg.q)
        if r.vel is None:
            h, z, rr = kalman.position_h(lag), r.pos, r.pos_cov + q_lag[:3, :3]
        else:  # z = (p - lag v, v) at the report time; the lag's process noise widens R
            h, z = (
                np.vstack([kalman.position_h(lag), np.hstack([np.zeros((3, 3)), np.eye(3)])]),
                np.concatenate([r.pos, r.vel]),
            )
            rr = q_lag.copy()
            rr[:3, :3] += r.pos_cov
            rr[3:, 3:] += r.vel_cov
        s.x, s.p = kalman.update(s.x, s.p, z, h, rr)
        # hard bounds: the new estimate is within |x_new - x_old| of the old (bounded) one, and within
        # |x_new - z| + b_z of the measurement, propagated over the lag with the new velocity's bound
        vel_from_old = np.abs(s.x[3:] - prev_x[3:]) + s.vel_bound
        drift = vel_from_old * lag + 0.5 * cfg.max_accel * lag**2
        meas_pos = np.abs(s.x[:3] - (r.pos + s.x[3:] * lag)) + r.pos_bound + drift
        s.pos_bound = np.minimum(np.abs(s.x[:3] - prev_x[:3]) + s.pos_bound, meas_pos)
        if r.vel is not None:
            meas_vel = np.abs(s.x[3:] - r.vel) + r.vel_bound + cfg.max_accel * lag
            s.vel_bound = np.minimum(vel_from_old, meas_vel)
        else:
            s.vel_bound = np.minimum(vel_from_old, np.abs(s.x[3:]) + cfg.max_speed)

    def _coast(self, s: _State, t: float) -> None:
        dt = t - s.t
        s.x, s.p = kalman.predict(s.x, s.p, dt, self.config.q)
        s.pos_bound = s.pos_bound + s.vel_bound * dt + 0.5 * self.config.max_accel * dt**2
        s.vel_bound = np.minimum(s.vel_bound + self.config.max_accel * dt, np.abs(s.x[3:]) + self.config.max_speed)
        s.t = t

    # -- lifecycle --------------------------------------------------------------------------------------------------
    def _confirmed(self, s: _State) -> bool:
        return s.hits >= self.config.confirm_hits

    def _drop_stale(self, now: float) -> None:
        for tid in [tid for tid, s in self._tracks.items() if now - s.t > self._timeout(s)]:
            s = self._tracks.pop(tid)
            if s.icao is not None:
                self._by_icao.pop(s.icao, None)
                self._ghost.pop(s.icao, None)
            self.dropped += 1

    def _timeout(self, s: _State) -> float:
        return self.config.coop_timeout if s.icao is not None else self.config.radar_timeout

    def _publish(self, s: _State, now: float) -> Track:
        coasted = _State(**{**vars(s), "plots": deque()})
        if now > s.t:
            self._coast(coasted, now)
        coop_recent = now - s.last_coop <= self.config.coop_source_window
        radar_recent = now - s.last_radar <= self.config.radar_source_window
        if coop_recent and radar_recent:
            source = Source.FUSED
        elif coop_recent:
            source = s.coop_source
        elif radar_recent or s.icao is None:
            source = Source.RADAR
        else:  # coasting on neither: keep the identity source
            source = s.coop_source
        sigma = np.sqrt(np.diag(coasted.p))
        return Track(
            track_id=s.track_id,
            icao=s.icao,
            callsign=s.callsign,
            source=source,
            cooperative=s.icao is not None,
            category=s.category,
            pos=coasted.x[:3],
            vel=coasted.x[3:],
            pos_sigma=sigma[:3],
            vel_sigma=sigma[3:],
            pos_bound=coasted.pos_bound,
            vel_bound=coasted.vel_bound,
            last_update=s.t,
            on_ground=s.on_ground,
        )
