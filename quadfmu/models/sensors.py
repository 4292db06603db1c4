"""The sensors between the plant and the controller: a MEMS gyro and accelerometer, a Mahony
attitude filter, sampling and a transport delay.

Inputs are the plant's true attitude, Euler rates, body rates and NED velocity
(:data:`INPUT_NAMES`); outputs are what the controller is given instead
(:data:`OUTPUT_NAMES`: ``phi_meas`` ... ``psi_dot_meas``), and the gyro's readings and the
estimation error for analysis.

* **Gyro** (body rates): ``omega_m = omega + b + n``, white noise of density
  ``gyro_noise_density`` (rad/s/sqrt(Hz); per sample sigma = N sqrt(f_s), the discrete form of
  a density, as in IEEE Std 952 and Kalibr), a bias that starts at ``gyro_bias_x/y/z`` and
  walks with density ``gyro_bias_walk`` (rad/s/sqrt(s), per sample sigma = K sqrt(1/f_s)),
  rounded to ``gyro_lsb``.
* **Accelerometer** (specific force in body axes): ``f = R^T (a - g e_z) + n``, with ``a``
  the NED acceleration over the last sample (the difference of the plant's velocity; zero
  on the stand), white noise of density ``accel_noise_density`` and rounding to
  ``accel_lsb``.
* **Estimator**: Mahony's explicit complementary filter on SO(3) (Mahony, Hamel and Pflimlin,
  IEEE TAC 53(5), 2008): the quaternion follows the gyro corrected by ``mahony_kp`` times the
  misalignment of the measured and the estimated gravity direction, and a bias estimate
  integrates ``mahony_ki`` times it. It starts aligned with the true attitude (an initial
  alignment at rest). Yaw has no aiding (no magnetometer): it follows the gyro alone.
  The Euler rates given to the controller are ``T_theta(phi_hat, theta_hat) (omega_m - b_hat)``.
* **Sampling and delay**: the sensor samples at ``sample_rate`` (0: at every communication
  step) and holds; the outputs at t_k are those computed ``delay_steps`` communication steps
  earlier (the first value is held until then).
* **Pass-through**: with every error source zero (noise densities, bias and its walk,
  quantization, delay) the sensor is ideal: the estimator is skipped and the outputs are
  the sampled inputs, the same floats. At the default 1 kHz with a 1 ms step the closed loop
  then equals the loop without sensors bit for bit.

Randomness comes from one :class:`random.Random` seeded with ``seed`` (its state is part of
:meth:`Sensors.get_state`, so of the FMU state). Defaults are of the InvenSense MPU-6000 class
(product specification PS-MPU-6000A-00 rev. 3.4: rate noise 0.005 deg/s/sqrt(Hz), 16.4
LSB/(deg/s) at +-2000 deg/s, accelerometer 400 ug/sqrt(Hz), 2048 LSB/g at +-16 g); the
datasheet gives no bias random walk, so ``gyro_bias_walk`` is a representative value
(docs/design.md).

Only the standard library: this module ships inside the Sensors FMU.
"""

from __future__ import annotations

import dataclasses
import math
import random
from collections import deque
from dataclasses import dataclass

from .errors import InputError, ParameterError
from .params import G_STANDARD, check_finite
from .plant import COS_THETA_FLOOR, euler_to_quaternion

INPUT_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "p", "q", "r",
               "vx", "vy", "vz")
"""The sensors' inputs (the plant's outputs of the same names), in :meth:`Sensors.step` order."""
MEASURED_NAMES = ("phi_meas", "theta_meas", "psi_meas", "phi_dot_meas", "theta_dot_meas",
                  "psi_dot_meas")
"""What the controller reads in place of the plant's phi ... psi_dot, in that order."""
OUTPUT_NAMES = MEASURED_NAMES + ("p_meas", "q_meas", "r_meas", "att_error")
"""Every output, in :meth:`Sensors.step` order."""

MPU6000_GYRO_DENSITY = 8.7266e-5
"""Gyro rate noise spectral density of the MPU-6000 class: 0.005 deg/s/sqrt(Hz) in
rad/s/sqrt(Hz), to five digits (the model description prints the defaults, so they are
round numbers)."""
MPU6000_GYRO_LSB = 1.0642e-3
"""Gyro resolution at +-2000 deg/s, 1/16.4 deg/s, in rad/s per LSB."""
MPU6000_ACCEL_DENSITY = 3.924e-3
"""Accelerometer noise spectral density, 400 ug/sqrt(Hz), in m/s^2/sqrt(Hz)."""
MPU6000_ACCEL_LSB = 4.790e-3
"""Accelerometer resolution at +-16 g, g/2048, in m/s^2 per LSB."""

_STATE_VERSION = 1
_sqrt, _sin, _cos, _log = math.sqrt, math.sin, math.cos, math.log
_atan2, _asin = math.atan2, math.asin
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SensorParams:
    """The IMU, its estimator, sampling and delay (defaults: the MPU-6000 class)."""

    seed: int = 1
    """Seed of the one random generator of the sensors."""
    gyro_noise_density: float = MPU6000_GYRO_DENSITY
    """Gyro white-noise density (rad/s/sqrt(Hz)); 0.005 deg/s/sqrt(Hz)."""
    gyro_bias_walk: float = 4e-5
    """Gyro bias random walk (rad/s/sqrt(s)); not on the datasheet, a representative value."""
    gyro_bias_x: float = 0.0
    """Gyro bias about x_B at the start (rad/s), after calibration."""
    gyro_bias_y: float = 0.0
    """Gyro bias about y_B at the start (rad/s)."""
    gyro_bias_z: float = 0.0
    """Gyro bias about z_B at the start (rad/s)."""
    gyro_lsb: float = MPU6000_GYRO_LSB
    """Gyro resolution (rad/s per LSB); 0: no quantization."""
    accel_noise_density: float = MPU6000_ACCEL_DENSITY
    """Accelerometer white-noise density (m/s^2/sqrt(Hz)); 400 ug/sqrt(Hz)."""
    accel_lsb: float = MPU6000_ACCEL_LSB
    """Accelerometer resolution (m/s^2 per LSB); 0: no quantization."""
    sample_rate: float = 1000.0
    """Sampling rate of the IMU and the filter (Hz); 0: at every communication step."""
    delay_steps: int = 1
    """Transport delay, in communication steps (0: none)."""
    mahony_kp: float = 0.5
    """Proportional gain of the Mahony filter (rad/s): its crossover from gyro to accelerometer."""
    mahony_ki: float = 0.02
    """Integral gain of the Mahony filter (rad/s^2): the gyro-bias estimate."""
    g: float = G_STANDARD
    """Gravity acceleration (m/s^2)."""

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ParameterError(f"sensors parameter seed must be an int, got {self.seed!r}")
        if isinstance(self.delay_steps, bool) or not isinstance(self.delay_steps, int):
            raise ParameterError(f"sensors parameter delay_steps must be an int, got {self.delay_steps!r}")
        check_finite(self)
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name != "seed" and value < 0:
                raise ParameterError(f"sensors parameter {f.name} must be >= 0, got {value!r}")
        if self.g <= 0.0:
            raise ParameterError(f"sensors parameter g must be > 0, got {self.g!r}")
        if self.delay_steps > 10_000:
            raise ParameterError(f"sensors parameter delay_steps must be <= 10000, got {self.delay_steps!r}")

    @property
    def ideal(self) -> bool:
        """True when every error source is zero: the sensors pass the plant's values through."""
        return (self.gyro_noise_density == 0.0 and self.gyro_bias_walk == 0.0
                and self.gyro_bias_x == 0.0 and self.gyro_bias_y == 0.0 and self.gyro_bias_z == 0.0
                and self.gyro_lsb == 0.0 and self.accel_noise_density == 0.0
                and self.accel_lsb == 0.0 and self.delay_steps == 0)


def ideal_sensors() -> SensorParams:
    """Every error source zero: a pass-through."""
    return SensorParams(gyro_noise_density=0.0, gyro_bias_walk=0.0, gyro_lsb=0.0,
                        accel_noise_density=0.0, accel_lsb=0.0, delay_steps=0)


class Sensors:
    """The sensor chain; :meth:`initial` at t_0, then :meth:`step` at each t_k."""

    def __init__(self, params: SensorParams | None = None) -> None:
        self.params = params if params is not None else SensorParams()
        self._rng = random.Random(self.params.seed)
        p = self.params
        self._bias = [p.gyro_bias_x, p.gyro_bias_y, p.gyro_bias_z]
        self._q = None  # the filter's quaternion, set at the first sample
        self._bhat = [0.0, 0.0, 0.0]
        self._v_prev = None
        self._t_sample = None  # time of the last sample
        self._held = None  # the outputs of the last sample
        self._queue: deque = deque()
        self._normals: list[float] = []  # standard normal deviates not used yet, drawn in blocks
        self._ideal = p.ideal
        self._every = p.sample_rate == 0.0
        self._period = 1.0 / p.sample_rate if p.sample_rate > 0.0 else 0.0
        self._delay = p.delay_steps
        self._consts = (p.gyro_bias_walk, p.gyro_noise_density, p.gyro_lsb, p.accel_noise_density,
                        p.accel_lsb, p.mahony_kp, p.mahony_ki, p.g, p.sample_rate)

    # -- state ----------------------------------------------------------------------------
    def get_state(self) -> list:
        """The complete state (filter, bias, hold, delay line, random generator), JSON-able."""
        return [_STATE_VERSION, list(self._bias), None if self._q is None else list(self._q),
                list(self._bhat), None if self._v_prev is None else list(self._v_prev),
                self._t_sample, None if self._held is None else list(self._held),
                [list(row) for row in self._queue], self._rng.getstate(), list(self._normals)]

    def set_state(self, state) -> None:
        """Restore what :meth:`get_state` returned (possibly through JSON)."""
        try:
            version, bias, q, bhat, v_prev, t_sample, held, queue, rng, normals = state
            if version != _STATE_VERSION:
                raise ValueError(f"state version {version!r}, expected {_STATE_VERSION}")
            if isinstance(rng, list):
                rng = (rng[0], tuple(rng[1]), rng[2])
            self._rng.setstate(rng)
        except (TypeError, ValueError) as err:
            raise InputError(f"malformed sensors state: {err}") from None
        self._bias = [float(v) for v in bias]
        self._q = None if q is None else [float(v) for v in q]
        self._bhat = [float(v) for v in bhat]
        self._v_prev = None if v_prev is None else [float(v) for v in v_prev]
        self._t_sample = None if t_sample is None else float(t_sample)
        self._held = None if held is None else tuple(float(v) for v in held)
        self._queue = deque(tuple(float(v) for v in row) for row in queue)
        self._normals = [float(v) for v in normals]

    def _refill(self) -> None:
        """Put 256 more standard normal deviates in front of the unused ones (Box-Muller on
        the generator's uniform deviates): cheaper per deviate than ``random.gauss``."""
        rnd = self._rng.random
        block = []
        for _ in range(128):
            rr = _sqrt(-2.0 * _log(1.0 - rnd()))
            a = _TWO_PI * rnd()
            block.append(rr * _cos(a))
            block.append(rr * _sin(a))
        self._normals = block + self._normals

    # -- stepping -------------------------------------------------------------------------
    def initial(self, t: float, inputs) -> tuple[float, ...]:
        """The outputs at the start time: the first sample, taken without advancing the state."""
        if self._held is not None:
            return self._delayed_view()
        saved = self.get_state()
        out = self.step(t, 0.0, inputs)
        self.set_state(saved)
        return out

    def _delayed_view(self) -> tuple[float, ...]:
        return self._queue[0] if self._queue else self._held

    def step(self, t: float, h: float, inputs) -> tuple[float, ...]:
        """Sample (if a sample falls at t), push through the delay line, return the outputs
        for t, held over [t, t + h]."""
        last = self._t_sample
        if last is None or self._every or t - last >= self._period - 1e-9 * max(1.0, abs(t)):
            if self._ideal:
                self._held = (inputs[0], inputs[1], inputs[2], inputs[3], inputs[4], inputs[5],
                              inputs[6], inputs[7], inputs[8], 0.0)
            else:
                self._held = self._sample(t, inputs)
            self._t_sample = t
        delay = self._delay
        if delay == 0:
            return self._held
        queue = self._queue
        queue.append(self._held)
        if len(queue) > delay + 1:
            queue.popleft()
        return queue[0]

    def _sample(self, t: float, inputs) -> tuple[float, ...]:
        phi, theta, psi, _, _, _, wp, wq, wr, vx, vy, vz = inputs
        normals = self._normals
        if len(normals) < 9:
            self._refill()
            normals = self._normals
        z = normals.pop
        walk, gyro_density, gyro_lsb, accel_density, accel_lsb, kp, ki, g, rate = self._consts
        dts = (t - self._t_sample) if self._t_sample is not None else 0.0
        root_fs = _sqrt(rate if rate > 0.0 else (1.0 / dts if dts > 0.0 else 1000.0))
        bias = self._bias
        if walk > 0.0 and dts > 0.0:  # the bias walks over the time since the last sample
            s = walk * _sqrt(dts)
            bias = self._bias = [bias[0] + s * z(), bias[1] + s * z(), bias[2] + s * z()]
        gx, gy, gz = wp + bias[0], wq + bias[1], wr + bias[2]
        if gyro_density:
            sg = gyro_density * root_fs
            gx, gy, gz = gx + sg * z(), gy + sg * z(), gz + sg * z()
        if gyro_lsb > 0.0:
            lsb = gyro_lsb
            gx, gy, gz = lsb * round(gx / lsb), lsb * round(gy / lsb), lsb * round(gz / lsb)
        # accelerometer: specific force in body axes, f = R^T (a - g e_z), R from the true angles
        v_prev = self._v_prev
        if v_prev is not None and dts > 0.0:
            ax, ay, az = (vx - v_prev[0]) / dts, (vy - v_prev[1]) / dts, (vz - v_prev[2]) / dts - g
        else:
            ax, ay, az = 0.0, 0.0, -g
        self._v_prev = (vx, vy, vz)
        sf, cf, st, ct = _sin(phi), _cos(phi), _sin(theta), _cos(theta)
        if ax == 0.0 and ay == 0.0:  # on the stand: gravity alone
            fx, fy, fz = -st * az, sf * ct * az, cf * ct * az
        else:
            sp, cp = _sin(psi), _cos(psi)
            fx = ct * cp * ax + ct * sp * ay - st * az
            fy = (sf * st * cp - cf * sp) * ax + (sf * st * sp + cf * cp) * ay + sf * ct * az
            fz = (cf * st * cp + sf * sp) * ax + (cf * st * sp - sf * cp) * ay + cf * ct * az
        if accel_density:
            sa = accel_density * root_fs
            fx, fy, fz = fx + sa * z(), fy + sa * z(), fz + sa * z()
        if accel_lsb > 0.0:
            lsb = accel_lsb
            fx, fy, fz = lsb * round(fx / lsb), lsb * round(fy / lsb), lsb * round(fz / lsb)
        # Mahony's explicit complementary filter
        if self._q is None:
            self._q = euler_to_quaternion(phi, theta, psi)
        qw, qx, qy, qz = self._q
        bx, by, bz = self._bhat
        if dts > 0.0:
            nf = _sqrt(fx * fx + fy * fy + fz * fz)
            if nf > 0.0:
                mx, my, mz = -fx / nf, -fy / nf, -fz / nf  # measured "down" in body axes
                vhx = 2.0 * (qx * qz - qw * qy)           # estimated "down": R_hat^T e_z
                vhy = 2.0 * (qy * qz + qw * qx)
                vhz = 1.0 - 2.0 * (qx * qx + qy * qy)
                ex, ey, ez = my * vhz - mz * vhy, mz * vhx - mx * vhz, mx * vhy - my * vhx
                kid = ki * dts
                bx, by, bz = bx - kid * ex, by - kid * ey, bz - kid * ez
                self._bhat = (bx, by, bz)
                cx, cy, cz = gx - bx + kp * ex, gy - by + kp * ey, gz - bz + kp * ez
            else:
                cx, cy, cz = gx - bx, gy - by, gz - bz
            # q <- q + q (x) [0, c] dts / 2, renormalised (first order, as Mahony's own code)
            hd = 0.5 * dts
            qw, qx, qy, qz = (qw - hd * (qx * cx + qy * cy + qz * cz),
                              qx + hd * (qw * cx + qy * cz - qz * cy),
                              qy + hd * (qw * cy - qx * cz + qz * cx),
                              qz + hd * (qw * cz + qx * cy - qy * cx))
            n = 1.0 / _sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
            self._q = (qw, qx, qy, qz)
        # Euler angles of the estimate (quaternion_to_euler) and T_theta (gyro - bias estimate)
        # (euler_rates), written out: this runs at every sample
        r31 = 2.0 * (qx * qz - qw * qy)
        r32 = 2.0 * (qy * qz + qw * qx)
        r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
        ephi = _atan2(r32, r33)
        etheta = -_asin(-1.0 if r31 < -1.0 else (1.0 if r31 > 1.0 else r31))
        epsi = _atan2(2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz))
        sf, cf, ct = _sin(ephi), _cos(ephi), _cos(etheta)
        if -COS_THETA_FLOOR < ct < COS_THETA_FLOOR:
            ct = math.copysign(COS_THETA_FLOOR, ct)
        ux, uy, uz = gx - bx, gy - by, gz - bz
        w = sf * uy + cf * uz
        dphi, dtheta, dpsi = ux + w * _sin(etheta) / ct, cf * uy - sf * uz, w / ct
        # estimation error: the largest Euler-angle error (yaw wrapped to [-pi, pi])
        dpsi_err = (epsi - psi + math.pi) % _TWO_PI - math.pi
        err = max(abs(ephi - phi), abs(etheta - theta), abs(dpsi_err))
        return (ephi, etheta, epsi, dphi, dtheta, dpsi, gx, gy, gz, err)
