component circle_capture "Realtime capture of a circle test into a hal_stream, read by circle_diag";

description """
Samples the X, Y and Z commanded and measured positions once per call (one
servo period) into a *hal_stream* while *enable* is true.  The userspace
analyser *circle_diag* attaches to the stream with the same *key* and
collects one test from enable's rising to its falling edge.

Load with

    loadrt circle_capture key=0x63646731 depth=16384
    addf circle-capture servo-thread      (after motion-controller and any
                                           component that produces x-meas/y-meas)

Each stream sample holds 12 values (typestring "ffffffffffuu"):

    t       float  seconds since the rising edge of enable (period count * period)
    x-cmd   float  the pins below, as read this period (mm)
    y-cmd   float
    z-cmd   float
    x-meas  float  x-meas - x-meas-offset (mm)
    y-meas  float  y-meas - y-meas-offset
    z-meas  float  z-meas - z-meas-offset
    x-comp  float  the x-comp pin: LinuxCNC's own compensation of X this
                   period (joint.N.backlash-filt: BACKLASH and COMP_FILE), the
                   part of the motor command that is not the path
    y-comp  float  likewise for Y
    z-comp  float  likewise for Z
    flags   u32    bit 0 FIRST: first sample of a test that reached the stream
                   bit 1 LAST:  end marker (falling edge); its positions are
                                the last period's, it is not a sample of the test
                   bit 2 LOST:  samples of this test were lost before this one
                                (the stream was full)
    seq     u32    test number, counts rising edges of enable from 1

Capture: while *enable* is true, or while *capture-req* is true and was
switched on (a rising edge) since *program-idle* was last true: an abort or
an E-stop ends the test at once (the program becomes idle), a feed hold
does not, and an output left on by an aborted test does not capture the
next program.  This is the arming logic, inside the component, so that a
configuration needs no generic module (edge, flipflop, and2) of its own.

The end marker is retried every period until the stream has room, so a
reader that catches up always sees where the test ended.

The analyser finds the test's plane (XY, ZX, YZ) from the command: the
two axes that move, the third standing still. A machine without Z (or a
test that only ever runs in XY) may leave the z pins unlinked.

Wire x-meas/y-meas/z-meas to what the machine measures: joint feedback
(joint.N.motor-pos-fb, sees the servo only), a linear scale or an
instrument (sees the mechanics too).  See docs/hal-reference.md.

It is also the realtime end of the production gate: gate-ok is diag-ok
(circle-diag.ok) while the analyser's heartbeat moves and the machine is
ready (machine-on, all-homed, no following error on x-ferror/y-ferror/z-ferror), so
an analyser that was killed or hangs, an E-stop, an un-homed machine or a
following-error trip cannot leave a stale "ok" on motion.digital-in-NN.
machine-lost counts the periods where the machine stopped being ready: the
analyser (circle-diag.machine-lost) drops its result when it changes.

The function allocates nothing, takes no lock and prints nothing: it reads
pins, writes one sample into a preallocated lock-free stream and updates
counters.  Stream creation (allocation) happens once, at loadrt.
""";

license "GPL";
author "circdiag";

pin in bit enable "capture while true; a rising edge starts a new test, a falling edge ends it";
pin in bit capture_req "the G-code's capture output (motion.digital-out-NN, M62/M63): captures while true once armed";
pin in bit program_idle "halui.program.is-idle: disarms capture-req (an abort or E-stop ends the test)";
pin out bit capturing "capturing now (enable, or capture-req while armed)";
pin out bit armed "capture-req rose since the program was last idle";
pin in float x_cmd "commanded X position (mm), e.g. joint.0.pos-cmd";
pin in float y_cmd "commanded Y position (mm), e.g. joint.1.pos-cmd";
pin in float x_meas "measured X position (mm): joint.0.motor-pos-fb, a scale or an instrument";
pin in float y_meas "measured Y position (mm)";
pin in float z_cmd "commanded Z position (mm), e.g. joint.2.pos-cmd (unlinked: 0, an XY-only test)";
pin in float z_meas "measured Z position (mm)";
pin in float x_meas_offset "subtracted from x-meas: joint.0.motor-offset when x-meas is in motor coordinates (the homing offset)";
pin in float y_meas_offset "subtracted from y-meas: joint.1.motor-offset likewise";
pin in float z_meas_offset "subtracted from z-meas: joint.2.motor-offset likewise";
pin in float x_comp "joint.0.backlash-filt: LinuxCNC's own compensation (BACKLASH, COMP_FILE), streamed with the sample";
pin in float y_comp "joint.1.backlash-filt likewise";
pin in float z_comp "joint.2.backlash-filt likewise";
pin in bit machine_on "motion.motion-enabled: the gate is closed while false";
pin in bit all_homed "motion.is-all-homed: the gate is closed while false";
pin in bit x_ferror "joint.0.f-errored: the gate is closed while true";
pin in bit y_ferror "joint.1.f-errored likewise";
pin in bit z_ferror "joint.2.f-errored likewise";
pin out bit machine_ready "machine-on and all-homed and no following error";
pin out u32 machine_lost "counts the falling edges of machine-ready (wire to circle-diag.machine-lost)";
pin in bit diag_ok "circle-diag.ok, the analyser's verdict";
pin in u32 diag_heartbeat "circle-diag.heartbeat: counts while the analyser's read loop runs";
pin out bit gate_ok "diag-ok while the analyser is alive and the machine ready: wire this to motion.digital-in-NN for M66";
pin out bit analyser_alive "the heartbeat changed within heartbeat-timeout-ms";
pin out u32 sample_count "samples written in the current (or last) test";
pin out u32 overruns "samples lost in the current (or last) test because the stream was full";
pin out u32 total_overruns "samples lost since loadrt";
pin out u32 test_seq "number of the current (or last) test";
pin out s32 state "0 idle, 1 capturing, 2 capturing with lost samples, 3 end marker pending (stream full)";
pin out s32 queued "samples waiting in the stream (not yet read)";

param rw u32 heartbeat_timeout_ms = 1000 "how long the heartbeat may stand still before gate-ok drops";

modparam int key = 0x63646731 "hal_stream key shared with circle_diag (--key)";
modparam int depth = 16384 "stream depth in samples (16384 = 16 s at 1 kHz)";

option singleton yes;
option extra_setup yes;
option extra_cleanup yes;

variable int prev_enable = 0;
variable int prev_req = 0;
variable int prev_ready = 0;
variable int end_pending = 0;
variable int lost = 0;
variable unsigned ticks = 0;
variable unsigned last_beat = 0;
variable double beat_age_s = 1e9;

function _ "sample the pins into the stream (call once per servo period)";

;;

#include <rtapi_errno.h>

#define CC_FIRST 1u
#define CC_LAST 2u
#define CC_LOST 4u

static hal_stream_t cc_stream;
static int cc_stream_ok = 0;

EXTRA_SETUP() {
    int r;
    (void)prefix;
    (void)extra_arg;
    (void)__comp_inst;
    if (depth < 16) depth = 16;
    r = hal_stream_create(&cc_stream, comp_id, key, depth, "ffffffffffuu");
    if (r < 0) {
        rtapi_print_msg(RTAPI_MSG_ERR,
                        "circle_capture: hal_stream_create(key=0x%x, depth=%d) failed: %d\n",
                        key, depth, r);
        return r;
    }
    cc_stream_ok = 1;
    return 0;
}

EXTRA_CLEANUP() {
    if (cc_stream_ok) hal_stream_destroy(&cc_stream);
    cc_stream_ok = 0;
}

/* one sample: t, the three commands, the three measurements, the three
   compensations (read from the pins), flags, seq */
static int cc_write(struct __comp_state *__comp_inst, double t, unsigned flags, unsigned seq) {
    union hal_stream_data d[12];
    d[0].f = t;
    d[1].f = x_cmd;
    d[2].f = y_cmd;
    d[3].f = z_cmd;
    d[4].f = x_meas - x_meas_offset;
    d[5].f = y_meas - y_meas_offset;
    d[6].f = z_meas - z_meas_offset;
    d[7].f = x_comp;
    d[8].f = y_comp;
    d[9].f = z_comp;
    d[10].u = flags;
    d[11].u = seq;
    return hal_stream_write(&cc_stream, d);
}

FUNCTION(_) {
    int req = capture_req ? 1 : 0, en, ready;

    /* arming: a rising edge of capture-req arms, an idle program disarms
       (idle wins, as flipflop's reset does) */
    if (program_idle) armed = 0;
    else if (req && !prev_req) armed = 1;
    prev_req = req;
    en = (enable || (req && armed)) ? 1 : 0;
    capturing = en;

    if (en && !prev_enable) {             /* rising edge: a new test */
        test_seq = test_seq + 1;
        ticks = 0;
        lost = 0;
        sample_count = 0;
        overruns = 0;
        end_pending = 0;                  /* a pending marker of the last test is superseded */
    }
    if (!en && prev_enable) end_pending = 1;   /* falling edge */
    prev_enable = en;

    if (en) {
        unsigned flags = (sample_count == 0 ? CC_FIRST : 0u) | (lost ? CC_LOST : 0u);
        if (cc_write(__comp_inst, ticks * fperiod, flags, test_seq) < 0) {
            lost = 1;
            overruns = overruns + 1;
            total_overruns = total_overruns + 1;
        } else {
            sample_count = sample_count + 1;
        }
        ticks = ticks + 1;
        state = lost ? 2 : 1;
    } else if (end_pending) {
        unsigned flags = CC_LAST | (lost ? CC_LOST : 0u);
        if (cc_write(__comp_inst, ticks * fperiod, flags, test_seq) == 0) {
            end_pending = 0;
            state = 0;
        } else {
            state = 3;
        }
    } else {
        state = 0;
    }
    queued = hal_stream_depth(&cc_stream);

    /* watchdog: a killed or stopped analyser leaves its pins as they were,
       so the gate only trusts diag-ok while the heartbeat moves */
    if (diag_heartbeat != last_beat) {
        last_beat = diag_heartbeat;
        beat_age_s = 0;
    } else if (beat_age_s < 1e9) {
        beat_age_s += fperiod;
    }
    analyser_alive = beat_age_s * 1000.0 < heartbeat_timeout_ms;
    ready = machine_on && all_homed && !x_ferror && !y_ferror && !z_ferror;
    if (prev_ready && !ready) machine_lost = machine_lost + 1;
    prev_ready = ready;
    machine_ready = ready;
    gate_ok = diag_ok && analyser_alive && ready;
}
