"""Peer comparison (issue #9, item 4): the project's quadrotor simulation vs RotorPy (Folk et al., UPenn), side by
side in one run, on the same Hummingbird parameters and the same trajectories. Prints figures, asserts nothing.

    .venv/bin/pip install -c requirements/python.txt -r requirements/bench.txt    # rotorpy==3.0.0 (no torch)
    .venv/bin/python bench/bench_vs_rotorpy.py            # ~1-2 min on a quiet core
    .venv/bin/python bench/bench_vs_rotorpy.py --quick    # shorter timing runs

What is compared
1. Parameters: ours (uas_sim/config/hummingbird.yaml) mapped onto RotorPy's quad_params (table printed): mass,
   inertia, rotor positions (our "+" layout at arm 0.17 m), rotor directions, k_m = κ k_eta, rotor_speed_max =
   sqrt(f_max / k_eta) so both saturate at the same per-rotor thrust, aero off (our model has no drag).
2. Vector field: at random states and inputs, RotorPy's state derivative (rotor speeds held at the commanded ones)
   against ours, after mapping the state (below). Should agree to rounding.
3. Open loop: the same initial state and the same input sequence (u = (F, M) recorded from a closed-loop flight,
   zero-order hold per 5 ms) through both models; each also against a tight DOP853 solution of our equations.
   Should agree to integration tolerance.
4. Closed loop: each simulator with its own tracking controller (ours: the flatness tracker of docs/quadrotor.md;
   RotorPy: its SE3Control, Lee et al., with its own gains) on the same references (a 2 m / 1 rad/s circle and a
   1 m step). The controllers differ (gains, yaw construction, no jerk feed-forward in ours, saturation), so the
   trajectories agree only to the tracking accuracy of each: printed as RMS/max over time.
5. Speed: steps/s of one control step + one 5 ms physics step, each simulator's usual path.

State mapping (docs/evidence.md): both worlds are z-up (ours ENU; RotorPy's weight is −m g e3) and both bodies
are x-forward/z-thrust (ours FLU). Ours: Z-X-Y Euler angles (φ, θ, ψ) with R = Rz(ψ) Rx(φ) Ry(θ); RotorPy: the
unit quaternion [i, j, k, w] of the same R (scipy convention). Body rates are the same vector in both. Inputs: ours
u = (F, M1, M2, M3); RotorPy's 'cmd_ctbm' abstraction takes the same collective thrust and body moments.
Motors: ours has no rotor lag by default (the 12-state model); RotorPy integrates rotor speeds with τ_m. For the
like-for-like runs ("ideal motors") RotorPy's rotor-speed state is set to the commanded speeds before each step,
so its wrench is constant over the step as ours is. The "stock" closed-loop row keeps RotorPy's 5 ms speed lag and
its aerodynamic drag, against ours with a 5 ms thrust lag.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from uas_sim.frames import euler_zxy, rotation_zxy
from uas_sim.quadrotor import dynamics, rk4_step
from uas_sim.reference_trajectories import circle
from uas_sim.tracking import FlatnessTracker, Reference, load_gains
from uas_sim.vehicle import SimVehicle
from uas_sim.vehicle_params import VehicleParams, load_vehicle

try:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles import hummingbird_params
    from rotorpy.vehicles.multirotor import Multirotor
except ImportError:  # optional dependency (requirements/bench.txt)
    print("rotorpy is not installed: .venv/bin/pip install -c requirements/python.txt -r requirements/bench.txt",
          file=sys.stderr)
    sys.exit(2)

ROTORPY_HUMMINGBIRD = hummingbird_params.quad_params
H = 1.0 / 200.0  # control and physics step of both simulators [s]
K_ETA = ROTORPY_HUMMINGBIRD["k_eta"]  # RotorPy's thrust coefficient [N/(rad/s)^2]; ours works in thrust directly
TIGHT = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12}


# ---- mapping ---------------------------------------------------------------------------------------------------
def rotorpy_params(vp: VehicleParams, aero: bool = False, tau_m: float | None = None) -> dict:
    """Our VehicleParams as a RotorPy quad_params dict (RotorPy's Hummingbird for what ours does not model)."""
    p = dict(ROTORPY_HUMMINGBIRD)
    J = vp.J
    p.update(mass=vp.mass, Ixx=J[0, 0], Iyy=J[1, 1], Izz=J[2, 2], Ixy=J[0, 1], Iyz=J[1, 2], Ixz=J[0, 2])
    # rotor i at (x_i, y_i): our allocation rows are (1, y_i, -x_i, kappa dir_i)
    A = vp.allocation
    p["rotor_pos"] = {f"r{i + 1}": np.array([-A[2, i], A[1, i], 0.0]) for i in range(4)}
    p["rotor_directions"] = np.array(vp.rotor_directions)
    p["k_eta"] = K_ETA
    p["k_m"] = vp.yaw_moment_coefficient * K_ETA
    p["rotor_speed_min"] = math.sqrt(vp.rotor_thrust_min / K_ETA)
    p["rotor_speed_max"] = math.sqrt(vp.rotor_thrust_max / K_ETA)
    if tau_m is not None:
        p["tau_m"] = tau_m
    if not aero:
        p.update(c_Dx=0.0, c_Dy=0.0, c_Dz=0.0, k_d=0.0, k_z=0.0, k_h=0.0, k_flap=0.0)
    return p


def to_rotorpy(x: np.ndarray, rotor_speeds: np.ndarray | None = None) -> dict:
    """Our 12-state x -> RotorPy state dict (quaternion of the same rotation matrix)."""
    q = Rotation.from_matrix(rotation_zxy(*x[6:9])).as_quat()
    speeds = np.zeros(4) if rotor_speeds is None else rotor_speeds
    return {"x": x[0:3].copy(), "v": x[3:6].copy(), "q": q, "w": x[9:12].copy(), "wind": np.zeros(3),
            "rotor_speeds": np.array(speeds, dtype=float)}


def from_rotorpy(s: dict) -> np.ndarray:
    """RotorPy state dict -> our 12-state x."""
    x = np.zeros(12)
    x[0:3], x[3:6], x[9:12] = s["x"], s["v"], s["w"]
    x[6:9] = euler_zxy(Rotation.from_quat(s["q"]).as_matrix())
    return x


def attitude_error(xa: np.ndarray, xb: np.ndarray) -> float:
    """Angle [rad] of R_a^T R_b."""
    Ra, Rb = rotation_zxy(*xa[6:9]), rotation_zxy(*xb[6:9])
    return float(np.linalg.norm(Rotation.from_matrix(Ra.T @ Rb).as_rotvec()))


def ctbm(u: np.ndarray) -> dict:
    return {"cmd_thrust": float(u[0]), "cmd_moment": np.array(u[1:4], dtype=float)}


def ideal_step(rp: Multirotor, state: dict, control: dict, dt: float) -> dict:
    """RotorPy step with the rotor speeds already at the command (no motor lag within or across steps)."""
    state = dict(state)
    speeds = rp.get_cmd_motor_speeds(state, control)
    state["rotor_speeds"] = np.clip(speeds, rp.rotor_speed_min, rp.rotor_speed_max)
    return rp.step(state, control, dt)


# ---- 1. parameters ---------------------------------------------------------------------------------------------
def print_parameters(vp: VehicleParams, mapped: dict) -> None:
    st = ROTORPY_HUMMINGBIRD
    rows = [
        ("mass [kg]", vp.mass, st["mass"], mapped["mass"]),
        ("Ixx, Iyy, Izz [kg m^2]", tuple(np.diag(vp.J)), (st["Ixx"], st["Iyy"], st["Izz"]),
         (mapped["Ixx"], mapped["Iyy"], mapped["Izz"])),
        ("arm length [m]", vp.arm_length, float(np.linalg.norm(st["rotor_pos"]["r1"])),
         float(np.linalg.norm(mapped["rotor_pos"]["r1"]))),
        ("rotor 1 azimuth [deg]", {"+": 0.0, "x": 45.0}[vp.rotor_configuration],
         math.degrees(math.atan2(st["rotor_pos"]["r1"][1], st["rotor_pos"]["r1"][0])),
         math.degrees(math.atan2(mapped["rotor_pos"]["r1"][1], mapped["rotor_pos"]["r1"][0]))),
        ("rotor directions", vp.rotor_directions, tuple(st["rotor_directions"]), tuple(mapped["rotor_directions"])),
        ("k_m / k_eta [m]", vp.yaw_moment_coefficient, st["k_m"] / st["k_eta"], mapped["k_m"] / mapped["k_eta"]),
        ("rotor thrust max [N]", vp.rotor_thrust_max, st["k_eta"] * st["rotor_speed_max"] ** 2,
         mapped["k_eta"] * mapped["rotor_speed_max"] ** 2),
        ("rotor thrust min [N]", vp.rotor_thrust_min, st["k_eta"] * st["rotor_speed_min"] ** 2,
         mapped["k_eta"] * mapped["rotor_speed_min"] ** 2),
        ("motor time constant [s]", vp.motor_time_constant, st["tau_m"], "bypassed (ideal motors)"),
        ("drag c_D / k_d / k_z / k_h", "none", (st["c_Dx"], st["k_d"], st["k_z"], st["k_h"]), "0 (aero off)"),
        ("gravity [m/s^2]", vp.gravity, 9.81, 9.81),
    ]
    print("## parameters: ours (hummingbird.yaml) | RotorPy stock hummingbird_params | RotorPy as run (ours mapped)")
    for name, ours, stock, used in rows:
        print(f"{name:28s} | {_fmt(ours):34s} | {_fmt(stock):34s} | {_fmt(used)}")


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(_fmt(c) for c in v) + ")"
    return str(v)


# ---- 2. vector field -------------------------------------------------------------------------------------------
def vector_field(vp: VehicleParams, rp: Multirotor, n: int, rng: np.random.Generator) -> None:
    """Max |difference| of v' and Ω' (direct) and of the attitude rate (ours: Euler rates -> Ṙ = R [Ω]x compared
    with RotorPy's q' mapped to Ṙ)."""
    dv = dw = datt = 0.0
    for _ in range(n):
        x = np.concatenate([rng.normal(size=3), rng.normal(scale=2.0, size=3),
                            rng.uniform([-1.0, -1.0, -math.pi], [1.0, 1.0, math.pi]), rng.normal(scale=2.0, size=3)])
        f = rng.uniform(vp.rotor_thrust_max * 0.05, vp.rotor_thrust_max * 0.95, size=4)
        u = vp.allocation @ f
        speeds = rp.get_cmd_motor_speeds(to_rotorpy(x), ctbm(u))
        s = to_rotorpy(x, speeds)
        sdot = rp._s_dot_fn(0.0, Multirotor._pack_state(s), speeds)  # RotorPy's own derivative
        ours = dynamics(x, u, vp)
        dv = max(dv, float(np.abs(sdot[3:6] - ours[3:6]).max()))
        dw = max(dw, float(np.abs(sdot[10:13] - ours[9:12]).max()))
        # attitude rate: R' from our Euler rates (finite difference) vs from RotorPy's quaternion rate
        h = 1e-6
        R_ours = (rotation_zxy(*(x[6:9] + h * ours[6:9])) - rotation_zxy(*(x[6:9] - h * ours[6:9]))) / (2 * h)
        q, qd = s["q"], sdot[6:10]
        R_rp = (Rotation.from_quat(q + h * qd).as_matrix() - Rotation.from_quat(q - h * qd).as_matrix()) / (2 * h)
        datt = max(datt, float(np.abs(R_ours - R_rp).max()))
    print(f"\n## vector field at {n} random states/inputs (RotorPy rotor speeds held at the command)")
    print(f"max |dv/dt difference| {dv:.2e} m/s^2   max |dΩ/dt difference| {dw:.2e} rad/s^2   "
          f"max |dR/dt difference| {datt:.2e} 1/s (central difference, h = 1e-6)")


# ---- 3. open loop ----------------------------------------------------------------------------------------------
def record_inputs(tracker: FlatnessTracker, ref_of_t: Callable[[float], Reference], x0: np.ndarray,
                  T: float) -> np.ndarray:
    """Input sequence (n, 4) of our closed loop: the open-loop test input."""
    n = round(T / H)
    us, x = np.zeros((n, 4)), x0.copy()
    for k in range(n):
        us[k] = tracker.control(x, ref_of_t(k * H))
        x = rk4_step(x, us[k], tracker.params, H)
    return us


def open_loop(vp: VehicleParams, name: str, x0: np.ndarray, us: np.ndarray) -> None:
    n = len(us)
    truth = np.zeros((n + 1, 12))
    truth[0] = x0
    for k in range(n):  # exact ZOH solution of our equations
        sol = solve_ivp(lambda _t, s, u=us[k]: dynamics(s, u, vp), (0.0, H), truth[k], **TIGHT)
        truth[k + 1] = sol.y[:, -1]
    runs = {"ours RK4 (h = 5 ms)": np.zeros((n + 1, 12))}
    runs["ours RK4 (h = 5 ms)"][0] = x0
    for k in range(n):
        runs["ours RK4 (h = 5 ms)"][k + 1] = rk4_step(runs["ours RK4 (h = 5 ms)"][k], us[k], vp, H)
    for label, kwargs in (("RotorPy RK45 tight (rtol 1e-10)", {"method": "RK45", "rtol": 1e-10, "atol": 1e-12}),
                          ("RotorPy RK45 stock (rtol 1e-3)", None)):
        rp = Multirotor(rotorpy_params(vp), control_abstraction="cmd_ctbm", aero=False, integrator_kwargs=kwargs)
        xs = np.zeros((n + 1, 12))
        xs[0], state = x0, to_rotorpy(x0)
        for k in range(n):
            state = ideal_step(rp, state, ctbm(us[k]), H)
            xs[k + 1] = from_rotorpy(state)
        runs[label] = xs
    print(f"\n## open loop, {name}: same x0, same {n} inputs (ZOH {H * 1e3:.0f} ms), {n * H:.1f} s")
    print(f"{'model':34s} {'max |p - p_exact| [m]':>22s} {'max attitude err [rad]':>23s}")
    for label, xs in runs.items():
        dp = np.linalg.norm(xs[:, 0:3] - truth[:, 0:3], axis=1).max()
        da = max(attitude_error(a, b) for a, b in zip(xs, truth, strict=True))
        print(f"{label:34s} {dp:22.2e} {da:23.2e}")
    a, b = runs["ours RK4 (h = 5 ms)"], runs["RotorPy RK45 tight (rtol 1e-10)"]
    print(f"ours RK4 vs RotorPy tight: max |Δp| {np.linalg.norm(a[:, :3] - b[:, :3], axis=1).max():.2e} m, "
          f"final |Δp| {np.linalg.norm(a[-1, :3] - b[-1, :3]):.2e} m, path length "
          f"{np.linalg.norm(np.diff(truth[:, :3], axis=0), axis=1).sum():.2f} m")


# ---- 4. closed loop --------------------------------------------------------------------------------------------
def flat_output(ref: Reference) -> dict:
    """Our Reference as RotorPy's flat output (no jerk/snap: our references carry up to acceleration)."""
    return {"x": ref.pos.copy(), "x_dot": ref.vel.copy(), "x_ddot": ref.acc.copy(), "x_dddot": np.zeros(3),
            "x_ddddot": np.zeros(3), "yaw": ref.yaw, "yaw_dot": ref.yaw_rate}


def fly_ours(vp: VehicleParams, ref_of_t: Callable[[float], Reference], x0: np.ndarray, n: int) -> np.ndarray:
    veh = SimVehicle.from_config(vehicle=vp, x0=x0, physics_rate=1.0 / H)
    xs = np.zeros((n + 1, 12))
    xs[0] = x0
    for k in range(n):
        veh.send_reference(ref_of_t(k * H))
        veh.step(H)
        xs[k + 1] = veh.true_state().x
    return xs


def fly_rotorpy(vp: VehicleParams, ref_of_t: Callable[[float], Reference], x0: np.ndarray, n: int,
                stock: bool) -> np.ndarray:
    params = rotorpy_params(vp, aero=stock)
    rp = Multirotor(params, control_abstraction="cmd_motor_speeds", aero=stock)
    ctl = SE3Control(params)
    hover = math.sqrt(vp.hover_thrust / 4.0 / K_ETA)
    state = to_rotorpy(x0, np.full(4, hover))
    xs = np.zeros((n + 1, 12))
    xs[0] = x0
    for k in range(n):
        control = ctl.update(k * H, state, flat_output(ref_of_t(k * H)))
        state = rp.step(state, control, H) if stock else ideal_step(rp, state, control, H)
        xs[k + 1] = from_rotorpy(state)
    return xs


def closed_loop(vp: VehicleParams, quick: bool) -> None:
    T = 8.0 if quick else 12.0
    n = round(T / H)
    tail = np.arange(n + 1) * H >= 4.0
    cases = {  # name: (reference, start (pos, vel, yaw), start yaw override)
        "circle r 2 m, 1 rad/s": (circle, circle(0.0), None),
        "circle, yaw 90° off": (circle, circle(0.0), 0.0),
        "1 m step in x": (lambda _t: Reference(pos=[1.0, 0.0, 1.0]), Reference(pos=[0.0, 0.0, 1.0]), None),
    }
    lagged = dataclasses.replace(vp, motor_time_constant=ROTORPY_HUMMINGBIRD["tau_m"])
    print(f"\n## closed loop, {T:.0f} s at {1 / H:.0f} Hz, each simulator with its own controller, same reference")
    print("start: level, at the reference's initial position, velocity and yaw (or 90° off it). RMS / max [m] over the"
          " whole run and over t >= 4 s")
    print(f"{'case':22s} {'variant':26s} {'ours vs ref':>24s} {'RotorPy vs ref':>24s} {'|ours - RotorPy|':>24s}")
    for name, (ref_of_t, start, yaw0) in cases.items():
        x0 = np.zeros(12)
        x0[0:3], x0[3:6], x0[8] = start.pos, start.vel, start.yaw if yaw0 is None else yaw0
        pos_ref = np.array([ref_of_t(k * H).pos for k in range(n + 1)])
        variants = (("ideal motors, no aero", vp, False), ("5 ms lag; RotorPy aero on", lagged, True))
        for label, ours_params, stock in variants:
            a = fly_ours(ours_params, ref_of_t, x0, n)
            b = fly_rotorpy(vp, ref_of_t, x0, n, stock)
            cols = [np.linalg.norm(a[:, :3] - pos_ref, axis=1), np.linalg.norm(b[:, :3] - pos_ref, axis=1),
                    np.linalg.norm(a[:, :3] - b[:, :3], axis=1)]
            print(f"{name:22s} {label:26s} " + " ".join(f"{_pair(e):>24s}" for e in cols))
            print(f"{'':22s} {'  (t >= 4 s)':26s} " + " ".join(f"{_pair(e[tail]):>24s}" for e in cols))


def _pair(e: np.ndarray) -> str:
    return f"{_rms(e):.4f} / {e.max():.4f}"


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


# ---- 5. speed --------------------------------------------------------------------------------------------------
def best_time(run: Callable[[], None], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def speed(vp: VehicleParams, quick: bool, repeats: int) -> None:
    tracker = FlatnessTracker(vp, load_gains())
    n_ours, n_rp = (5000, 300) if quick else (20000, 1500)
    refs = [circle(k * H) for k in range(max(n_ours, n_rp))]
    flats = [flat_output(r) for r in refs]
    x0 = np.zeros(12)
    x0[0:3] = refs[0].pos

    def ours() -> None:
        x = x0
        for k in range(n_ours):
            x = rk4_step(x, tracker.control(x, refs[k]), vp, H)

    def rotorpy(stock: bool) -> Callable[[], None]:
        params = rotorpy_params(vp, aero=stock)
        rp = Multirotor(params, control_abstraction="cmd_motor_speeds", aero=stock)
        ctl = SE3Control(params)

        def run() -> None:
            state = to_rotorpy(x0, np.full(4, math.sqrt(vp.hover_thrust / 4.0 / K_ETA)))
            for k in range(n_rp):
                control = ctl.update(k * H, state, flats[k])
                state = rp.step(state, control, H) if stock else ideal_step(rp, state, control, H)
        return run

    r_ours = n_ours / best_time(ours, repeats)
    r_ideal = n_rp / best_time(rotorpy(False), repeats)
    r_stock = n_rp / best_time(rotorpy(True), repeats)
    print(f"\n## speed: one control step + one {H * 1e3:.0f} ms physics step, one vehicle, circle reference "
          f"(best of {repeats})")
    print(f"ours (FlatnessTracker.control + rk4_step)                   {r_ours:10.0f} steps/s")
    print(f"RotorPy (SE3Control.update + Multirotor.step, ideal motors) {r_ideal:10.0f} steps/s   "
          f"ratio ours/RotorPy {r_ours / r_ideal:6.1f}x")
    print(f"RotorPy stock (motor lag + aero, solve_ivp RK45 rtol 1e-3)  {r_stock:10.0f} steps/s   "
          f"ratio ours/RotorPy {r_ours / r_stock:6.1f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    import rotorpy  # only for its version

    vp = load_vehicle("hummingbird")
    print(f"# ours vs RotorPy {getattr(rotorpy, '__version__', '3.0.0')}, numpy {np.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    mapped = rotorpy_params(vp)
    print_parameters(vp, mapped)
    rp = Multirotor(mapped, control_abstraction="cmd_ctbm", aero=False)
    vector_field(vp, rp, 200 if args.quick else 1000, np.random.default_rng(9))
    tracker = FlatnessTracker(vp, load_gains())
    x_circle = np.zeros(12)
    x_circle[0:3] = circle(0.0).pos
    for name, ref_of_t, x0, T in (("circle inputs", circle, x_circle, 5.0),
                                  ("1 m step inputs", lambda _t: Reference(pos=[1.0, 0.0, 1.0]),
                                   np.array([0, 0, 1.0] + [0.0] * 9), 5.0)):
        open_loop(vp, name, x0, record_inputs(tracker, ref_of_t, x0, T))
    closed_loop(vp, args.quick)
    speed(vp, args.quick, args.repeats)


if __name__ == "__main__":
    main()
