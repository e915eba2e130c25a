component axis_error_sim "Simulated axis drive and mechanics with physical motion errors (one instance per axis)";

description """
Sits between motion's joint.N.motor-pos-cmd and joint.N.motor-pos-fb of a
simulated machine and models a semi-closed loop honestly:

  motor-pos-cmd -> first-order servo lag (lag-ms) -> friction spike after the
  motor reverses (spike-um, spike-ms) + vibration (vibration-um, vibration-hz)
  = the motor, reported on motor-pos-fb as a motor encoder reads it;

  motor -> deadband (backlash-um, total lost motion) = drive-pos, the load side
  of the screw; then the load's errors: scale (scale-ppm), cyclic screw error
  (cyclic-um, cyclic-pitch-mm), drift (drift-um-min), offset (offset-um), and
  the cross-axis terms from the other axis (other-pos, other-dir wired from
  the other instance's drive-pos and motor-dir): squareness (squareness-urad),
  the bow of the OTHER axis's travel seen on this one (straightness-um,
  straightness-mid-mm, straightness-span-mm) and the sideways play of this
  axis when the other reverses (lateral-play-um); plus sensor noise
  (noise-um) = load-pos, the tool centre: what an instrument (a ballbar, a
  grid encoder) sees. scale-pos is what a linear scale on this axis reads: it
  measures along its own way, so it has the load's own errors (backlash,
  scale, cyclic, drift, offset, noise) but none of the cross-axis terms
  (squareness, straightness, lateral play).

Semantics follow circdiag's C++ simulator (algo/simulator.cc) and the
effect table of DESIGN.md:

  backlash_x=B          -> X instance backlash-um = B
  servo_mismatch=M      -> X lag-ms = base + M/2, Y lag-ms = base - M/2
  reversal_spike_x=U,ms -> X spike-um, spike-ms
  scale_mismatch=P      -> X scale-ppm = +P/2, Y scale-ppm = -P/2
  squareness=A          -> X squareness-urad = A  (X += A*1e-6 * y)
  straightness_x=S      -> Y straightness-um = S  (Y += S*((x-mid)/span)^2)
  straightness_y=S      -> X straightness-um = S  (X += S*((y-mid)/span)^2)
  lateral_play_x=L      -> X lateral-play-um = L  (X -= L/2 * direction of Y)
  cyclic_x=C,pitch      -> X cyclic-um, cyclic-pitch-mm
  vibration=V,hz        -> both instances vibration-um, vibration-hz
  drift.x=D             -> X drift-um-min = D

All lengths in the parameters are in µm unless the name says mm; positions
on the pins are in machine units (mm, or inches with mm-per-unit 25.4).  Noise is from a per-instance xorshift32 generator
(seed param), Gaussian by the sum of 12 uniforms: deterministic, no libc.

The function allocates nothing, takes no lock and prints nothing.
""";

license "GPL";
author "circdiag";

pin in float motor_pos_cmd "motor position command from motion (joint.N.motor-pos-cmd), mm";
pin out float motor_pos_fb "motor position as its encoder reads it (to joint.N.motor-pos-fb), mm";
pin out float load_pos "the tool centre on this axis as an instrument sees it (every error), mm";
pin out float scale_pos "what a linear scale along this axis reads: the load without the cross-axis terms (no squareness, straightness, lateral play), mm";
pin out float drive_pos "load side of the deadband before the load's own errors (wire to the other instance's other-pos), mm";
pin out s32 motor_dir "direction of the motor's last motion, +1/-1, 0 before any (wire to the other instance's other-dir)";
pin in float other_pos "the other axis's drive-pos (for squareness and straightness), mm";
pin in s32 other_dir "the other axis's motor-dir (for lateral play)";

param rw float lag_ms = 10 "first-order position loop lag 1/Kv, ms (0: none)";
param rw float spike_um = 0 "friction spike height after the motor reverses, um";
param rw float spike_ms = 10 "friction spike decay time constant, ms";
param rw float vibration_um = 0 "vibration amplitude, um";
param rw float vibration_hz = 40 "vibration frequency, Hz";
param rw float vibration_phase_rad = 0 "vibration phase, rad";
param rw float backlash_um = 0 "total lost motion of the deadband, um";
param rw float scale_ppm = 0 "scale error of this axis, um/m (about machine zero)";
param rw float cyclic_um = 0 "cyclic screw error amplitude, um";
param rw float cyclic_pitch_mm = 5 "cyclic error period along this axis, mm";
param rw float cyclic_phase_rad = 0 "cyclic error phase, rad";
param rw float drift_um_min = 0 "thermal drift of this axis, um per minute since loadrt";
param rw float offset_um = 0 "constant offset of the load, um";
param rw float squareness_urad = 0 "out-of-squareness: this axis += angle * other-pos, urad";
param rw float straightness_um = 0 "bow of the OTHER axis's travel seen on this axis at +-span from mid, um";
param rw float straightness_mid_mm = 0 "mid of the other axis's travel for the bow, mm";
param rw float straightness_span_mm = 50 "distance from mid where the bow reaches straightness-um, mm";
param rw float lateral_play_um = 0 "sideways shift of this axis when the other reverses (total), um";
param rw float noise_um = 0 "sensor noise of load-pos, standard deviation, um";
param rw u32 seed = 0 "noise generator seed (0: derived from the instance)";
param rw float mm_per_unit = 1 "millimetres per machine unit of the position pins (1 on a metric machine, 25.4 on an inch one): the model works in mm";

option extra_setup yes;

variable double motor = 0;
variable double motor_prev = 0;
variable double drive = 0;
variable double spike_state = 0;
variable double t = 0;
variable int dir = 0;
variable int started = 0;
variable unsigned rng = 0;
variable double lag_factor = 1;       /* 1 - exp(-dt/lag) for lag_factor_of_ms and _dt */
variable double lag_factor_of_ms = -1;
variable double lag_factor_of_dt = -1;
variable double spike_factor = 0;     /* exp(-dt/spike) for spike_factor_of_ms and _dt */
variable double spike_factor_of_ms = -1;
variable double spike_factor_of_dt = -1;

function _ "advance the axis model one servo period";

;;

#include <rtapi_math.h>

#define AES_PI 3.14159265358979323846

static int aes_instance_count = 0;

EXTRA_SETUP() {
    (void)prefix;
    (void)extra_arg;
    aes_instance_count++;
    rng = 0x9e3779b9u * (unsigned)aes_instance_count;
    return 0;
}

/* xorshift32: deterministic, no state outside the instance */
static unsigned aes_next(unsigned *s) {
    unsigned x = *s ? *s : 0x12345678u;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

/* standard normal by the sum of 12 uniforms (mean 6, variance 1) */
static double aes_gauss(unsigned *s) {
    double sum = 0;
    int i;
    for (i = 0; i < 12; i++) sum += aes_next(s) * (1.0 / 4294967296.0);
    return sum - 6.0;
}

FUNCTION(_) {
    double k = mm_per_unit > 0 ? mm_per_unit : 1.0;
    double dt = fperiod, cmd = motor_pos_cmd * k, other = other_pos * k, v, motor_actual, half, load, scale, u;
    int d;

    if (!started) {                       /* start at rest where motion is */
        motor = motor_prev = drive = cmd;
        if (seed) rng = seed;
        started = 1;
    }
    /* The two decay factors change only with their parameter (or the
       period): an exp each when they do, not every period. */
    if (lag_ms != lag_factor_of_ms || dt != lag_factor_of_dt) {
        lag_factor = lag_ms > 0 ? 1.0 - exp(-dt / (lag_ms * 1e-3)) : 1.0;
        lag_factor_of_ms = lag_ms;
        lag_factor_of_dt = dt;
    }
    if (spike_ms != spike_factor_of_ms || dt != spike_factor_of_dt) {
        spike_factor = spike_ms > 0 ? exp(-dt / (spike_ms * 1e-3)) : 0.0;
        spike_factor_of_ms = spike_ms;
        spike_factor_of_dt = dt;
    }
    /* servo: first-order lag */
    motor += (cmd - motor) * lag_factor;
    v = motor - motor_prev;
    motor_prev = motor;
    d = v > 1e-9 ? 1 : (v < -1e-9 ? -1 : 0);
    if (d != 0 && dir != 0 && d != dir) spike_state = spike_um;   /* reversal */
    if (d != 0) dir = d;
    spike_state *= spike_factor;
    motor_actual = motor - dir * spike_state * 1e-3;
    if (vibration_um != 0)
        motor_actual += vibration_um * 1e-3 * sin(2 * AES_PI * vibration_hz * t + vibration_phase_rad);

    /* deadband: the load moves once the motor has taken up the gap */
    half = fabs(backlash_um) * 0.5e-3;
    if (motor_actual - drive > half) drive = motor_actual - half;
    if (motor_actual - drive < -half) drive = motor_actual + half;

    /* the load's own errors along this axis's way (what its scale reads) */
    scale = drive + scale_ppm * 1e-6 * drive + drift_um_min * 1e-3 * t / 60.0 + offset_um * 1e-3;
    if (cyclic_um != 0)
        scale += cyclic_um * 1e-3 * sin(2 * AES_PI * drive / (cyclic_pitch_mm > 0 ? cyclic_pitch_mm : 1) +
                                        cyclic_phase_rad);
    if (noise_um > 0) scale += noise_um * 1e-3 * aes_gauss(&rng);
    /* and the cross-axis terms the tool centre has on top */
    load = scale + squareness_urad * 1e-6 * other - 0.5e-3 * lateral_play_um * other_dir;
    if (straightness_um != 0 && straightness_span_mm > 0) {
        u = (other - straightness_mid_mm) / straightness_span_mm;
        load += straightness_um * 1e-3 * u * u;
    }

    motor_pos_fb = motor_actual / k;
    drive_pos = drive / k;
    motor_dir = dir;
    load_pos = load / k;
    scale_pos = scale / k;
    t += dt;
}
