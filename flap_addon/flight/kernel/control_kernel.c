/* Flap's control step in C (flap_addon/flight/compiled_control.py): what FlightSimulator's numpy
 * loop does between two calls of MuJoCo.
 *
 * control_row reads a flying creature's senses, runs its network and wing oscillator and
 * writes its servo targets; score_row judges the control step just flown: failures,
 * explosions, the floor, eq. (10)'s reward (and the natural objective's factors). They run
 * between MuJoCo's calls (flap_control before the physics, flap_score after it) or inside
 * MuJoCo's step, as its control callback (flap_control_callback, below). The numpy loop
 * (simulator.py, controller.py, objective.py, portable_math.py) is the reference, and this is
 * it operation for operation, in numpy's order: sums over an axis shorter than 8 one term
 * after the other from 0, longer ones as numpy's pairwise sum; exp and sin portable_math's
 * polynomials; atan2 the C library's through the pointer Python gives (the one its math
 * module calls, with CPython's own special cases). So a flight's every bit is the same every
 * way (tests/engine/test_compiled_control.py), and every run replays as it was evolved.
 * Build without FMA contraction and -ffast-math (tools/build_kernel.py).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>

#if defined(_WIN32)
#define FLAP_EXPORT __declspec(dllexport)
#else
#define FLAP_EXPORT __attribute__((visibility("default")))
#endif

#define FLAP_CONTROL_FORMAT 1 /* the layout of flap_flight; compiled_control.FORMAT */
#define PI 3.141592653589793
#define TWO_PI 6.283185307179586 /* 2 * math.pi */
#define MAX_INPUTS 16
#define MAX_HIDDEN 256
#define MAX_OUTPUTS 16
#define MAX_PARTS 256 /* bodies, sensor groups, actuators */

enum { PAPER = 0, MODULATED = 1, MIRRORED = 2 };

typedef double (*atan2_function)(double, double);

/* One evaluation's flight: settings, the batch's state (row pointers and strides in doubles)
 * and the creatures' own state, (count, ...) arrays. compiled_control.Flight mirrors it. */
typedef struct {
  int format;
  int inputs, hidden, outputs, genes, controller;
  int steering_offsets, roll_input, rate_inputs, natural, early_stop, tilt_check, reflexes;
  int head, torso, bodies, actuators, sensors, warning_kinds;
  int substeps, callbacks_per_substep, control_steps, count; /* for the control step inside MuJoCo's */
  int servo_columns[4], angle_columns[2];
  double flap_amplitude, feather_amplitude, control_step, frequency_low, frequency_high, steering;
  double flap_share, feather_share; /* controller.STEERING_SHARES */
  double roll_reflex, pitch_reflex, reflex_lead;
  double target[3];
  double floor, upright, start_distance, reach, speed_squared, power_budget, steady_rate;
  atan2_function atan2;
  const double* genomes;
  double *qpos, *ctrl;
  const double *xipos, *xmat, *sensordata, *force, *velocity;
  const int32_t* warning; /* the batch's (rows, warning_kinds, 2) counters: [.., 1] how often */
  int64_t qpos_row, ctrl_row, xipos_row, xmat_row, sensor_row, force_row, velocity_row, warning_row;
  double *phase, *beats, *latched, *frequency, *offsets, *previous_flaps, *before;
  double *fitness, *closest;
  int64_t *steps, *warnings; /* warnings: each row's counters' sum when last looked at */
  int64_t *calls, *scored; /* inside MuJoCo's step: callbacks so far, control steps scored */
  const mjData** datas;    /* inside MuJoCo's step: each row's mjData, once met */
  uint8_t *failed, *exploded, *bad, *flying;
} flap_flight;

FLAP_EXPORT int flap_control_format(void) { return FLAP_CONTROL_FORMAT; }

/* ---- portable_math ---------------------------------------------------------------------- */

static const double EXP_P[5] = {4.13813679705723846039e-08, -1.65339022054652515390e-06,
                                6.61375632143793436117e-05, -2.77777777770155933842e-03,
                                1.66666666666666019037e-01}; /* _EXP[::-1] */
static const double SIN_P[5] = {1.58969099521155010221e-10, -2.50507602534068634195e-08,
                                2.75573137070700676789e-06, -1.98412698298579493134e-04,
                                8.33333333332248946124e-03}; /* _SIN[:0:-1] */
static const double SIN_0 = -1.66666666666666324348e-01;
static const double COS_P[6] = {-1.13596475577881948265e-11, 2.08757232129817482790e-09,
                                -2.75573143513906633035e-07, 2.48015872894767294178e-05,
                                -1.38888888888741095749e-03, 4.16666666666666019037e-02}; /* _COS[::-1] */

static double horner(const double* coefficients, int count, double z) {
  double result = coefficients[0];
  for (int i = 1; i < count; i++) result = result * z + coefficients[i];
  return result;
}

/* numpy's astype(int64) of a finite double (out of range: INT64_MIN, as numpy gives on x86) */
static int64_t as_int64(double k) {
  return (k >= -9223372036854775808.0 && k < 9223372036854775808.0) ? (int64_t)k : INT64_MIN;
}

static double portable_exp(double x) {
  if (x < -746.0) x = -746.0; /* np.clip: a nan stays nan */
  if (x > 710.0) x = 710.0;
  double k = rint(x * 1.4426950408889634); /* 1.0 / math.log(2.0) */
  if (!isfinite(k)) k = 0.0;
  int64_t exponent = as_int64(k);
  double high = x - k * 6.93147180369123816490e-01, low = k * 1.90821492927058770002e-10;
  double r = high - low, t = r * r;
  double c = r - t * horner(EXP_P, 5, t);
  return ldexp(1.0 - ((low - (r * c) / (2.0 - c)) - high), (int)exponent);
}

static double portable_sin(double x) {
  double k = rint(x * 0.6366197723675814); /* 2.0 / math.pi */
  if (!isfinite(k)) k = 0.0;
  int64_t quadrant = as_int64(k);
  double r = ((x - k * 1.57079632673412561417e+00) - k * 6.07710050630396597660e-11) -
             k * 2.02226624871116645580e-21 - k * 8.47842766036889956997e-32;
  double z = r * r;
  double sine = r + (z * r) * (SIN_0 + z * horner(SIN_P, 5, z));
  double half = 0.5 * z, one_minus_half = 1.0 - half;
  double cosine = one_minus_half + (((1.0 - one_minus_half) - half) + z * z * horner(COS_P, 6, z));
  quadrant &= 3;
  double result = (quadrant % 2 == 0 ? sine : cosine) * (quadrant < 2 ? 1.0 : -1.0);
  return isfinite(x) ? result : NAN;
}

/* CPython's math.atan2: its special cases, then the C library's. */
static double python_atan2(const flap_flight* f, double y, double x) {
  if (isnan(x) || isnan(y)) return NAN;
  if (isinf(y)) {
    if (isinf(x)) return copysign(copysign(1.0, x) == 1.0 ? 0.25 * PI : 0.75 * PI, y);
    return copysign(0.5 * PI, y);
  }
  if (isinf(x) || y == 0.0) return copysign(1.0, x) == 1.0 ? copysign(0.0, y) : copysign(PI, y);
  return f->atan2(y, x);
}

/* ---- numpy's elementwise rules ---------------------------------------------------------- */

static double np_maximum(double a, double b) { return (a >= b || isnan(a)) ? a : b; }
static double np_minimum(double a, double b) { return (a <= b || isnan(a)) ? a : b; }
static double np_clip(double x, double low, double high) { return np_minimum(np_maximum(x, low), high); }
static double np_sign(double x) { return x > 0.0 ? 1.0 : x < 0.0 ? -1.0 : x == 0.0 ? 0.0 : x; }

/* numpy's sum of `count` doubles `step` apart: from 0, pairwise past 7 terms. */
static double pairwise(const double* a, int64_t count, int64_t step) {
  if (count < 8) {
    double result = 0.0;
    for (int64_t i = 0; i < count; i++) result += a[i * step];
    return result;
  }
  if (count <= 128) {
    double r[8];
    for (int j = 0; j < 8; j++) r[j] = a[j * step];
    int64_t i;
    for (i = 8; i < count - count % 8; i += 8)
      for (int j = 0; j < 8; j++) r[j] += a[(i + j) * step];
    double result = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < count; i++) result += a[i * step];
    return result;
  }
  int64_t half = count / 2;
  half -= half % 8;
  return pairwise(a, half, step) + pairwise(a + half * step, count - half, step);
}

static double np_sum(const double* a, int64_t count) { return 0.0 + pairwise(a, count, 1); }

/* np_sum, exposed to be checked against numpy's sum over a row. */
FLAP_EXPORT double flap_sum(const double* a, int64_t count) { return np_sum(a, count); }

/* numpy's max of `count` values (a nan wins). */
static double np_max(const double* a, int count) {
  double result = a[0];
  for (int i = 1; i < count; i++) result = np_maximum(result, a[i]);
  return result;
}

/* ---- the control step ------------------------------------------------------------------- */

/* One creature's MuJoCo state, wherever the control step finds it: the batch's bound arrays
 * (between calls) or its mjData (inside MuJoCo's step); the same numbers either way. */
typedef struct {
  double *qpos, *ctrl;
  const double *xipos, *xmat, *sensordata, *force, *velocity;
  int64_t warnings; /* how often MuJoCo found its state bad (and reset it) */
} creature;

/* Row `row` of the batch's bound arrays (AeroBatch.warnings for its warnings). */
static creature in_batch(const flap_flight* f, int64_t row) {
  creature c = {f->qpos + row * f->qpos_row, f->ctrl + row * f->ctrl_row, f->xipos + row * f->xipos_row,
                f->xmat + row * f->xmat_row, f->sensordata + row * f->sensor_row, f->force + row * f->force_row,
                f->velocity + row * f->velocity_row, 0};
  for (int k = 0; k < f->warning_kinds; k++) c.warnings += f->warning[row * f->warning_row + 2 * k + 1];
  return c;
}

/* The creature a simulation's mjData holds. */
static creature in_data(mjData* d) {
  creature c = {d->qpos, d->ctrl, d->xipos, d->xmat, d->sensordata, d->actuator_force, d->actuator_velocity, 0};
  for (int k = 0; k < mjNWARNING; k++) c.warnings += d->warning[k].number;
  return c;
}

static double torso_pitch(const flap_flight* f, const double* torso) {
  return python_atan2(f, torso[6], sqrt(torso[0] * torso[0] + torso[3] * torso[3]));
}

static double torso_roll(const flap_flight* f, const double* torso) { return python_atan2(f, torso[7], torso[8]); }

/* FlightSimulator._inputs; `flaps` gets the flap angles now. */
static void senses(const flap_flight* f, int64_t row, const creature* c, double* inputs, double flaps[2]) {
  const double* head_axes = c->xmat + 9 * f->head;
  const double* torso = c->xmat + 9 * f->torso;
  const double* head = c->xipos + 3 * f->head;
  const double* qpos = c->qpos;
  const double* spin = c->sensordata + 3;
  double to_target[3], local[3];
  for (int i = 0; i < 3; i++) to_target[i] = f->target[i] - head[i];
  for (int j = 0; j < 3; j++)
    local[j] = ((0.0 + head_axes[j] * to_target[0]) + head_axes[3 + j] * to_target[1]) + head_axes[6 + j] * to_target[2];
  double distance = sqrt(((0.0 + local[0] * local[0]) + local[1] * local[1]) + local[2] * local[2]);
  int n = 0;
  inputs[n++] = python_atan2(f, local[2], sqrt(local[0] * local[0] + local[1] * local[1]));
  inputs[n++] = python_atan2(f, local[1], local[0]);
  inputs[n++] = distance / f->start_distance;
  flaps[0] = qpos[f->angle_columns[0]];
  flaps[1] = qpos[f->angle_columns[1]];
  inputs[n++] = flaps[0];
  inputs[n++] = flaps[1];
  inputs[n++] = flaps[0] - f->previous_flaps[2 * row];
  inputs[n++] = flaps[1] - f->previous_flaps[2 * row + 1];
  inputs[n++] = torso_pitch(f, torso);
  inputs[n++] = python_atan2(f, torso[3], torso[0]);
  if (f->roll_input) inputs[n++] = torso_roll(f, torso);
  if (f->rate_inputs) {
    inputs[n++] = spin[0];
    inputs[n++] = spin[1];
  }
}

static double sigmoid(double gain, double activation) { return 1.0 / (1.0 + portable_exp(-gain * activation)); }

/* controller.Network.outputs, its weights read from the genome in place. */
static void network(const flap_flight* f, int64_t row, const double* inputs, double* outputs) {
  const int I = f->inputs, H = f->hidden, O = f->outputs;
  const double* genome = f->genomes + row * f->genes;
  const double *input_weights = genome, *hidden_thresholds = genome + I * H, *hidden_gains = hidden_thresholds + H;
  const double *output_weights = hidden_gains + H, *output_thresholds = output_weights + H * O;
  const double* output_gains = output_thresholds + O;
  double hidden[MAX_HIDDEN];
  for (int j = 0; j < H; j++) {
    double sum = 0.0;
    for (int i = 0; i < I; i++) sum += inputs[i] * input_weights[i * H + j];
    hidden[j] = sigmoid(hidden_gains[j], sum - hidden_thresholds[j]);
  }
  for (int k = 0; k < O; k++) {
    double sum = 0.0;
    for (int j = 0; j < H; j++) sum += hidden[j] * output_weights[j * O + k];
    outputs[k] = sigmoid(output_gains[k], sum - output_thresholds[k]);
  }
}

/* controller.PaperWings.targets */
static void paper_wings(const flap_flight* f, int64_t row, const double* o, double targets[4]) {
  f->phase[row] += o[0];
  const double amplitude[4] = {f->flap_amplitude, f->flap_amplitude, f->feather_amplitude, f->feather_amplitude};
  for (int k = 0; k < 4; k++) targets[k] = amplitude[k] * o[1 + 2 * k] * portable_sin(f->phase[row] - o[2 + 2 * k]);
}

/* controller.mirrored_outputs: (8) -> (11) */
static void mirrored_outputs(const flap_flight* f, const double* o, double* modulated) {
  double steer[5] = {2 * f->flap_share * (o[6] - 0.5), 0.0, 0.0, 2 * f->feather_share * (o[7] - 0.5), 0.0};
  modulated[0] = o[0];
  for (int k = 0; k < 5; k++) {
    modulated[1 + 2 * k] = np_clip(o[1 + k] + steer[k], 0.0, 1.0);
    modulated[2 + 2 * k] = np_clip(o[1 + k] - steer[k], 0.0, 1.0);
  }
}

/* controller.ModulatedWings.targets (and _steered), on modulated outputs */
static void modulated_wings(const flap_flight* f, int64_t row, const double* o, double targets[4]) {
  const double A1 = f->flap_amplitude, A2 = f->feather_amplitude;
  double frequency = f->frequency_low + (f->frequency_high - f->frequency_low) * o[0];
  double phase = f->phase[row] + TWO_PI * f->control_step * frequency;
  double beat = floor(phase / TWO_PI);
  double* latched = f->latched + 10 * row;
  if (beat > f->beats[row]) { /* modulated_parameters */
    for (int w = 0; w < 2; w++) {
      double flap = A1 * o[1 + w], feather = A2 * o[5 + w];
      latched[w] = flap;
      latched[2 + w] = (A1 - flap) * (2 * o[3 + w] - 1);
      latched[4 + w] = feather;
      latched[6 + w] = (A2 - feather) * (2 * o[7 + w] - 1);
      latched[8 + w] = TWO_PI * (o[9 + w] - 0.5);
    }
    f->beats[row] = beat;
  }
  f->phase[row] = phase;
  f->frequency[row] = frequency;
  double p[10];
  memcpy(p, latched, sizeof p);
  if (f->steering_offsets) {
    double* offsets = f->offsets + 4 * row;
    for (int w = 0; w < 2; w++) {
      double wanted[2] = {(A1 - p[w]) * (2 * o[3 + w] - 1), (A2 - p[4 + w]) * (2 * o[7 + w] - 1)};
      for (int k = 0; k < 2; k++) {
        double* now = offsets + 2 * k + w;
        *now = isnan(*now) ? wanted[k] : *now + f->steering * (wanted[k] - *now);
      }
      p[2 + w] = offsets[w];
      p[6 + w] = offsets[2 + w];
    }
  }
  double sine = portable_sin(phase);
  for (int w = 0; w < 2; w++) {
    targets[w] = np_clip(p[2 + w] + p[w] * sine, -A1, A1);
    targets[2 + w] = np_clip(p[6 + w] + p[4 + w] * portable_sin(phase + p[8 + w]), -A2, A2);
  }
}

/* FlightSimulator._add_reflexes */
static void reflexes(const flap_flight* f, const creature* c, double targets[4]) {
  const double* torso = c->xmat + 9 * f->torso;
  const double* spin = c->sensordata + 3;
  double roll = torso_roll(f, torso) + f->reflex_lead * spin[0];
  double pitch = torso_pitch(f, torso) - f->reflex_lead * spin[1];
  double ailerons = f->roll_reflex * roll, both = f->pitch_reflex * pitch, limit = f->feather_amplitude;
  targets[2] = np_clip(targets[2] + both + ailerons, -limit, limit);
  targets[3] = np_clip(targets[3] + both - ailerons, -limit, limit);
}

static int valid(const flap_flight* f) {
  return f->format == FLAP_CONTROL_FORMAT && f->inputs > 0 && f->inputs <= MAX_INPUTS && f->hidden > 0 &&
         f->hidden <= MAX_HIDDEN && f->outputs > 0 && f->outputs <= MAX_OUTPUTS && f->atan2 != NULL &&
         f->controller >= PAPER && f->controller <= MIRRORED && f->bodies > 1 && f->bodies <= MAX_PARTS &&
         f->sensors >= 6 && f->sensors / 6 <= MAX_PARTS && f->actuators >= 0 && f->actuators <= MAX_PARTS;
}

/* One creature's servo targets into its ctrl (0 where not finite, and the row marked bad),
 * its flap angles kept for the next step's change, its bodies' positions for score_row. */
static void control_row(const flap_flight* f, int64_t row, const creature* c) {
  double inputs[MAX_INPUTS], outputs[MAX_OUTPUTS], modulated[11], flaps[2], targets[4];
  senses(f, row, c, inputs, flaps);
  network(f, row, inputs, outputs);
  if (f->controller == PAPER) {
    paper_wings(f, row, outputs, targets);
  } else if (f->controller == MODULATED) {
    modulated_wings(f, row, outputs, targets);
  } else {
    mirrored_outputs(f, outputs, modulated);
    modulated_wings(f, row, modulated, targets);
  }
  if (f->reflexes) reflexes(f, c, targets);
  f->previous_flaps[2 * row] = flaps[0];
  f->previous_flaps[2 * row + 1] = flaps[1];
  const int moving = f->bodies - 1;
  memcpy(f->before + 3 * moving * row, c->xipos + 3, 3 * moving * sizeof(double));
  int bad = 0;
  for (int k = 0; k < 4; k++) bad |= !isfinite(targets[k]);
  f->bad[row] = (uint8_t)bad;
  for (int k = 0; k < 4; k++) c->ctrl[f->servo_columns[k]] = bad ? 0.0 : targets[k];
}

/* FlightSimulator._too_fast and AeroBatch.too_fast */
static int too_fast(const flap_flight* f, int64_t row, const creature* c) {
  const int moving = f->bodies - 1, groups = f->sensors / 6;
  double values[MAX_PARTS];
  for (int b = 0; b < groups; b++) {
    const double* v = c->sensordata + 6 * b;
    values[b] = (v[0] * v[0] + v[1] * v[1]) + v[2] * v[2];
  }
  int fast = np_max(values, groups) > f->speed_squared;
  const double* now = c->xipos + 3;
  const double* before = f->before + 3 * moving * row;
  for (int b = 0; b < moving; b++) {
    double d[3];
    for (int k = 0; k < 3; k++) {
      d[k] = now[3 * b + k] - before[3 * b + k];
      d[k] *= d[k];
    }
    values[b] = (d[0] + d[1]) + d[2];
  }
  return fast | (np_max(values, moving) > f->reach);
}

/* objective.natural_factor and servo_power */
static double natural_factor(const flap_flight* f, const creature* c) {
  const double* torso = c->xmat + 9 * f->torso;
  const double* velocity = c->sensordata;
  const double* spin = velocity + 3;
  double power_terms[MAX_PARTS];
  for (int k = 0; k < f->actuators; k++) power_terms[k] = fabs(c->force[k] * c->velocity[k]);
  double power = np_sum(power_terms, f->actuators);
  double upright = np_maximum(torso[8], 0.0);
  double speed = sqrt(((0.0 + velocity[0] * velocity[0]) + velocity[1] * velocity[1]) + velocity[2] * velocity[2]);
  double backward = 0.5 * (1.0 - velocity[0] / np_maximum(speed, 1e-12));
  double head_first = 1.0 - np_minimum(speed / 1.0, 1.0) * backward; /* HEAD_FIRST_SPEED */
  double factor = upright * head_first / (1.0 + power / f->power_budget);
  if (f->steady_rate > 0)
    factor /= 1.0 + ((0.0 + spin[0] * spin[0]) + spin[1] * spin[1] + spin[2] * spin[2]) /
                        (f->steady_rate * f->steady_rate);
  return factor;
}

/* The control step just flown by one creature judged and scored, as FlightSimulator's loop
 * does (a rise in MuJoCo's warnings is a failure); flying[row] says whether it flies on. */
static void score_row(const flap_flight* f, int64_t row, const creature* c) {
  const double* head = c->xipos + 3 * f->head;
  const double* head_axes = c->xmat + 9 * f->head;
  const double* torso = c->xmat + 9 * f->torso;
  int bad = f->bad[row] | (c->warnings != f->warnings[row]);
  f->warnings[row] = c->warnings;
  bad |= !(isfinite(head[0]) && isfinite(head[1]) && isfinite(head[2]));
  int fast = too_fast(f, row, c);
  f->exploded[row] |= (uint8_t)fast;
  bad |= fast;
  double to_target[3];
  for (int k = 0; k < 3; k++) to_target[k] = f->target[k] - head[k];
  double distance =
      sqrt(((0.0 + to_target[0] * to_target[0]) + to_target[1] * to_target[1]) + to_target[2] * to_target[2]);
  double facing = (((0.0 + head_axes[0] * to_target[0]) + head_axes[3] * to_target[1]) + head_axes[6] * to_target[2]) /
                  np_maximum(distance, 1e-12);
  int landed = head[2] <= f->floor;
  if (f->tilt_check) landed |= torso[8] < f->upright;
  int flying = !bad && !(landed && f->early_stop);
  double gain = 900.0 / (1.0 + distance * distance) + np_sign(facing) * facing * facing;
  if (f->natural) gain *= natural_factor(f, c);
  f->fitness[row] += flying ? gain : 0.0;
  f->steps[row] += flying && !landed;
  if (flying) f->closest[row] = np_minimum(f->closest[row], distance);
  f->failed[row] |= (uint8_t)bad;
  f->flying[row] = (uint8_t)flying;
}

/* Between MuJoCo's calls, before the physics: each row's servo targets into the batch's ctrl.
 * Returns -1 if `f` is not a flight this library reads. */
FLAP_EXPORT int flap_control(const flap_flight* f, int count, const int64_t* rows) {
  if (!valid(f)) return -1;
  for (int n = 0; n < count; n++) {
    creature c = in_batch(f, rows[n]);
    control_row(f, rows[n], &c);
  }
  return 0;
}

/* Between MuJoCo's calls, after the physics: each row's control step scored. Returns how
 * many fly on, or -1 for a flight this library does not read. */
FLAP_EXPORT int flap_score(const flap_flight* f, int count, const int64_t* rows) {
  if (!valid(f)) return -1;
  int flying = 0;
  for (int n = 0; n < count; n++) {
    creature c = in_batch(f, rows[n]);
    score_row(f, rows[n], &c);
    flying += f->flying[rows[n]];
  }
  return flying;
}

/* ---- the control step inside MuJoCo's step ---------------------------------------------- */
/* Installed as mjcb_control, flap_control_callback runs the control step at each control
 * step's first callback (the first of its first substep's mj_step: before the actuation, at the
 * state the numpy loop would read between calls): it scores the step just flown, then sets
 * the next one's targets. So a batch flies many control steps in one call, on its threads,
 * without the GIL; flap_settle scores the last one after the call. The callback is
 * process-global: a model is Flap's if it carries the numeric field FLAP_CONTROL_NAME,
 * [magic, id], and an evaluation attaches its flight to that id for its duration
 * (flap_attach); a simulation's row is its userdata[0] - 1, or, once MuJoCo has reset it
 * (which clears its userdata), the row its mjData was met on. */

#define FLAP_CONTROL_NAME "flap_control"
#define FLAP_CONTROL_MAGIC 1179402563.0 /* "FLAC" */
#define SLOTS 64

static struct {
  volatile double id;
  flap_flight* volatile flight;
} attached[SLOTS];

/* Attach `f` to models of `id` (f NULL: detach); returns 0, -1 when every slot is taken, -2
 * for a flight this library does not read (checked here once, not at every callback). */
FLAP_EXPORT int flap_attach(double id, flap_flight* f) {
  if (f && !valid(f)) return -2;
  for (int i = 0; i < SLOTS; i++) {
    if (attached[i].id == id) {
      attached[i].flight = f;
      if (!f) attached[i].id = 0.0;
      return 0;
    }
  }
  if (!f) return 0;
  for (int i = 0; i < SLOTS; i++) {
    if (attached[i].id == 0.0) {
      attached[i].flight = f;
      attached[i].id = id;
      return 0;
    }
  }
  return -1;
}

static flap_flight* flight_of(const mjModel* m) {
  for (int i = 0; i < m->nnumeric; i++) {
    if (strcmp(m->names + m->name_numericadr[i], FLAP_CONTROL_NAME) != 0) continue;
    const mjtNum* field = m->numeric_data + m->numeric_adr[i];
    if (m->numeric_size[i] != 2 || field[0] != FLAP_CONTROL_MAGIC) return NULL;
    for (int k = 0; k < SLOTS; k++)
      if (attached[k].id == field[1]) return attached[k].flight;
    return NULL;
  }
  return NULL;
}

static int64_t row_of(const flap_flight* f, const mjModel* m, const mjData* d, int64_t count) {
  if (m->nuserdata >= 1) {
    double tag = d->userdata[0];
    if (tag >= 1.0 && tag <= (double)count) {
      int64_t row = (int64_t)tag - 1;
      if (!f->datas[row]) f->datas[row] = d;
      if (f->datas[row] == d) return row;
    }
  }
  for (int64_t row = 0; row < count; row++)
    if (f->datas[row] == d) return row;
  return -1;
}

FLAP_EXPORT void flap_control_callback(const mjModel* m, mjData* d) {
  flap_flight* f = flight_of(m); /* attached, so valid */
  if (!f) return;
  int64_t row = row_of(f, m, d, f->count);
  if (row < 0 || !f->flying[row]) return;
  int64_t call = f->calls[row]++, per_step = (int64_t)f->callbacks_per_substep * f->substeps;
  if (call % per_step) return;
  int64_t step = call / per_step;
  creature c = in_data(d);
  if (step > f->scored[row]) {
    score_row(f, row, &c);
    f->scored[row] = step;
    if (!f->flying[row]) return;
  }
  if (step < f->control_steps) control_row(f, row, &c);
}

/* After a call of `steps` control steps in all: each row still flying scored for the last
 * one, from the batch's arrays. Returns how many fly on, or -1 as flap_score. */
FLAP_EXPORT int flap_settle(const flap_flight* f, int count, const int64_t* rows, int64_t steps) {
  if (!valid(f)) return -1;
  int flying = 0;
  for (int n = 0; n < count; n++) {
    const int64_t row = rows[n];
    if (f->flying[row] && f->scored[row] < steps) {
      creature c = in_batch(f, row);
      score_row(f, row, &c);
      f->scored[row] = steps;
    }
    flying += f->flying[row];
  }
  return flying;
}
