"""Reference-vector calibration on simulated flights: heading, mounting, motor coefficients, predicted error.

    .venv/bin/python bench/flight.py                 # 10 vehicles, 10 min each; prints the table of docs/benchmarks.md
    .venv/bin/python bench/flight.py --vehicles 3 --minutes 2     # a quicker look

Each vehicle: a realistic AK8963 (ironcal.sim.random_sensor: hard iron up to 50 uT, soft iron and scale
10-15 %, misalignment up to 3 deg, AK8963 noise 0.4 uT and 16-bit steps) mounted turned by up to 5 deg,
a motor field of up to 15 uT per 100 A per axis, battery current 5-40 A following the throttle, and an
EKF attitude whose heading wanders by 1 deg (Gauss-Markov, 5 s) and tilt by 0.2 deg (ironcal.sim.vehicle),
flying ``--minutes`` of yaw turns and tilts within +-25 deg at 100 Hz (ironcal.sim.motion.flight_profile),
at Rabat on 2022-04-21 (field from the WMM). The reference fit (ironcal.calibrate_reference, as
``ironcal fit --method auto`` runs it on such a recording) is compared with the truth:

* heading: RMS over the flight of the heading of the calibrated field (noise-free readings, the true
  current in the motor term, the true attitude's tilt) minus the true heading;
* mounting: the angle between the rotations of the polar decompositions of the fitted and the true W;
* motor: |k_fit - k_true| / |k_true| (vector norm);
* predicted/actual: the fit's predicted RMS heading error over the flight divided by the actual one;
  summarised as the RMS over the vehicles of the predicted over the RMS of the actual;
* the sphere fit (``--method auto`` on the magnetometer alone, same samples) for comparison: its
  heading error with the same definition, or "refused" with its reason.
"""

import argparse
import sys
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from ironcal import calibrate
from ironcal.calibrate_reference import calibrate_reference
from ironcal.errors import CalibrationError
from ironcal.fit.reference import heading_error_deg, polar
from ironcal.geomag import Place, field_at
from ironcal.recording import Recording
from ironcal.sim.presets import random_sensor
from ironcal.sim.simulation import simulate
from ironcal.sim.vehicle import random_vehicle

RATE_HZ = 100.0


def one_vehicle(seed: int, minutes: float, ekf_tau_s: float = 5.0, ekf_tilt_deg: float = 0.2) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 12]))
    vehicle = replace(random_vehicle(rng), ekf_tau_s=ekf_tau_s, ekf_tilt_deg=ekf_tilt_deg)
    field = field_at(Place(*vehicle.place), vehicle.date)
    sensor = random_sensor(rng)
    rec, truth = simulate(
        sensor, "flight", int(minutes * 60 * RATE_HZ), RATE_HZ, field.ned_uT, seed=seed, vehicle=vehicle
    )
    cal = calibrate_reference(rec, field)
    ref = truth.to_dict()["vehicle"]["reference_calibration"]
    w_true, k_true = np.array(ref["matrix"]), np.array(ref["motor_compensation_uT_per_A"])
    true_q = truth.attitude.as_quat()[:, [3, 0, 1, 2]]
    motor = cal.extra.get("motor") or {}
    k = np.array(motor["current"]["coefficients"]) if "current" in motor else np.zeros(3)
    b = cal.apply(truth.raw_noise_free_uT) + truth.current_A[:, None] * k
    heading = float(np.sqrt(np.mean(heading_error_deg(b, true_q, field.ned_uT) ** 2)))
    mount = float(np.degrees(Rotation.from_matrix(polar(cal.matrix)[0] @ polar(w_true)[0].T).magnitude()))
    try:
        sphere = calibrate(Recording(mag=rec.mag, mag_units="uT", t=rec.t), field_ut=field.total_nT / 1000)
        b_sphere = sphere.apply(truth.raw_noise_free_uT)
        sphere_heading = f"{np.sqrt(np.mean(heading_error_deg(b_sphere, true_q, field.ned_uT) ** 2)):.2f}"
    except CalibrationError as exc:
        sphere_heading = "refused (" + exc.message.split(":")[0] + ")"
    return {
        "seed": seed,
        "mounting_true_deg": float(np.degrees(vehicle.mounting.magnitude())),
        "motor_true": np.linalg.norm(k_true) * 100,
        "heading_deg": heading,
        "predicted_deg": cal.extra["uncertainty"]["heading_deg_rms"],
        "mount_err_deg": mount,
        "mount_pred_deg": cal.extra["mounting"]["uncertainty_deg_rms"],
        "motor_err": float(np.linalg.norm(k - k_true) / np.linalg.norm(k_true)),
        "model": cal.extra["model"],
        "sphere": sphere_heading,
    }


def main(argv=None, out=sys.stdout) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=10)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--ekf-tau", type=float, default=5.0, help="correlation time of the EKF's attitude error, s")
    ap.add_argument(
        "--ekf-tilt", type=float, default=0.2, help="std of the EKF's roll and pitch error, deg (issue 12 names none)"
    )
    args = ap.parse_args(argv)
    rows = [one_vehicle(seed, args.minutes, args.ekf_tau, args.ekf_tilt) for seed in range(1, args.vehicles + 1)]
    print(
        "| vehicle | mounting (°) | motor field (µT/100 A) | model | heading RMS (°) | predicted (°) | mounting error (°) "
        "| predicted (°) | motor error | sphere fit heading RMS (°) |",
        file=out,
    )
    print("|---:|---:|---:|---|---:|---:|---:|---:|---:|---|", file=out)
    for r in rows:
        print(
            f"| {r['seed']} | {r['mounting_true_deg']:.2f} | {r['motor_true']:.1f} | {r['model']} | {r['heading_deg']:.3f} "
            f"| {r['predicted_deg']:.3f} | {r['mount_err_deg']:.3f} | {r['mount_pred_deg']:.3f} | {100 * r['motor_err']:.1f} % "
            f"| {r['sphere']} |",
            file=out,
        )
    h = np.array([r["heading_deg"] for r in rows])
    p = np.array([r["predicted_deg"] for r in rows])
    m = np.array([r["mount_err_deg"] for r in rows])
    k = np.array([r["motor_err"] for r in rows])
    ratio = np.sqrt(np.mean(p**2)) / np.sqrt(np.mean(h**2))
    mp = np.array([r["mount_pred_deg"] for r in rows])
    print(file=out)
    print(
        f"worst heading RMS {h.max():.3f}° (target < 0.5°); worst mounting error {m.max():.3f}° (target 0.2°); "
        f"worst motor error {100 * k.max():.1f} % (target 5 %); predicted/actual heading, RMS over the vehicles: "
        f"{ratio:.2f} (target within 0.5-2); per vehicle {np.min(p / h):.2f}-{np.max(p / h):.2f}; mounting "
        f"RMS {np.sqrt(np.mean(m**2)):.3f}° against {np.sqrt(np.mean(mp**2)):.3f}° predicted",
        file=out,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
