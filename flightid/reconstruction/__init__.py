"""Data-compatibility check: flight-path reconstruction by an extended Kalman filter and a
Rauch-Tung-Striebel smoother, and the corrected records it yields.

The measured accelerations (transferred from the accelerometer position to the CG) and rates,
less their biases and turned back from the instrument triads' axes, drive the kinematic
equations (:mod:`.model`; g the WGS84 normal gravity at the record's latitude and altitude,
sidecar ``condition.latitude_deg``, standard gravity where it is not given). Observations are
V, alpha, beta (at the flow sensors' position, alpha and beta with a scale factor and a bias
each), phi, theta, psi and h, or the subset chosen by ``observe``; a constant (dead) observed
channel is left out with a warning, a dead input refused. The rule that tells a dead sensor
from an unexcited axis: a constant channel is a dead sensor only where another channel of its
axis (longitudinal ax az q V alpha theta, lateral ay p r beta phi) moves; where every one is
constant (a longitudinal simulation with the lateral channels at trim) the axis is said to be
not excited, its channels are kept as recorded, unobserved, and their sensor errors are not
estimated (:func:`.data.unexcited_axes`). The sensor-error parameters (biases
of ax, ay, az, p, q, r; bias and scale of alpha and beta; optionally the misalignment angles
of the accelerometer and rate-gyro triads; any of them may be fixed at given values) are
common to all records analysed together; each record (manoeuvre) has its own initial state.
Input noise enters as process noise, beside an additive process noise of the kinematic states
whose level per group (velocities, height, attitude) is chosen by the likelihood; measurement noise levels are
estimated from the data and refined from the smoothed residuals.

Estimation (``estimation="ml"``, the filter-error method, :mod:`.likelihood`): the filter runs
with the parameters fixed and a Levenberg-Marquardt search maximises the likelihood of its
innovations; the stds are the Cramer-Rao bounds. A first filter pass with the parameters as
augmented states gives the start values (``estimation="ekf"`` stops there: quicker, but that
estimate of a weakly determined parameter such as the sideslip bias can sit many of its stds
from the truth). A flow-angle scale factor is estimated only where the channel moves and
comes out with a std below ``MAX_SCALE_STD``, a misalignment angle only with a std below
``MAX_MISALIGNMENT_STD``; otherwise it is held at 1 (at 0) and reported "not identifiable".
Time delays of the observed channels are found by a grid search that minimises the filter's
negative log-likelihood (the innovation cost), refined by a parabola; the cost curves are
reported. The search runs from ``min_delay`` (default "auto": minus half of ``max_delay``, a
lead, since the inertial sensors' filter lag makes flow angles and attitudes lead the rates) to
``max_delay``; a delay whose least cost is at an end of that range, or whose curve does not
rise above its least by the threshold (``delay_threshold`` times the innovations' autocorrelation
factor) at 0 and at both ends, is held at 0 with the reason and a warning
(:func:`.delays.judge_delay`). A shifted channel is never extrapolated: the corrected
record is trimmed where its delay reaches past the record's ends. ``output_error=True`` takes the inputs as exact (the classic output-error
reconstruction, as the ATTAS source did it).

Modules: :mod:`.model` (the kinematics, compiled), :mod:`.linalg` (small matrix kernels),
:mod:`.filter` (the compiled EKF and RTS smoother, and filterpy's ExtendedKalmanFilter over the
same model, the engine of the final pass), :mod:`.data` (the records prepared: inputs,
observations, gravity, noise), :mod:`.likelihood` (one fit: maximum likelihood, process-noise level,
delay search), :mod:`.result` (the result type and the corrected records), :mod:`.estimator`
(:class:`FlightPathReconstruction`).

Output: corrected records (delays shifted out, biases removed, scale factors divided out,
triads turned back, accelerations and flow angles transferred to the CG, sensor positions then
[0, 0, 0]) whose sidecar gains ``reconstruction`` = {bias, scale, delay, misalignment, std,
innovations, held, gravity, estimation, ...}; the smoothed CG states are extra channels
``u_s v_s w_s V_s alpha_s beta_s phi_s theta_s psi_s h_s``. The rates are model inputs, not
states: their corrected values are the channels p, q, r.
"""

from ..records.gravity import normal_gravity, record_latitude
from .data import MIN_RECONSTRUCTION_SAMPLES, NOISE_FLOOR, shift
from .estimator import FlightPathReconstruction
from .likelihood import MAX_MISALIGNMENT_STD, MAX_SCALE_STD, MIN_SCALE_EXCITATION, MIN_SCALE_MOTION, PARAMETER_PRIOR, PROCESS_NOISE
from .model import INPUTS, OBSERVATIONS, SENSOR_PARAMETERS, SENSOR_PARAMETER_NAMES, STATES
from .result import SMOOTHED_CHANNELS, ReconstructionResult

__all__ = ["FlightPathReconstruction", "ReconstructionResult", "normal_gravity", "record_latitude",
           "shift", "STATES", "INPUTS", "OBSERVATIONS", "SENSOR_PARAMETERS", "SENSOR_PARAMETER_NAMES", "SMOOTHED_CHANNELS",
           "NOISE_FLOOR", "PARAMETER_PRIOR", "PROCESS_NOISE", "MIN_SCALE_EXCITATION", "MIN_SCALE_MOTION", "MAX_SCALE_STD",
           "MAX_MISALIGNMENT_STD", "MIN_RECONSTRUCTION_SAMPLES"]
