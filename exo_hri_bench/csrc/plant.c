/* The plant's inner loop in C: the simulated user and MuJoCo, one agent period per call.
 *
 * Why C: per 5 ms physics step the user's pulse logic, the 100 Hz muscle-redundancy solve and the
 * sample copies would otherwise cost more than MuJoCo's own mj_step (`bench env`). This is the one
 * implementation; its Python statement is the tests' oracle (tests/oracle/plant.py and
 * redundancy.py, operation for operation, so whole episodes compare bit for bit in
 * tests/test_compiled_plant.py).
 *
 * No MuJoCo header and no link against libmujoco: Python hands over the mjModel/mjData addresses,
 * the mjData arrays this loop touches (MuJoCo never moves them) and the two MuJoCo functions it
 * calls (mj_step, mju_muscleGain), so the library works with whatever MuJoCo the bindings loaded.
 * Built by setup.py (-ffp-contract=off: no fused multiply-add, so the arithmetic rounds as Python's).
 * Loaded with ctypes (exo_hri_bench/native.py), which builds the struct below from its table (reflect.h).
 */
#include <stddef.h>
#include <math.h>
#include <string.h>
#include <time.h>

#include "limits.h"
#include "reflect.h"

typedef void (*mj_step_fn)(const void* m, void* d);
typedef double (*muscle_gain_fn)(double len, double vel, const double* lengthrange, double acc0,
                                 const double* prm);
/* scipy's bvls for a problem the active set did not finish in max_rounds (A is 3 x n, row-major) */
typedef int (*fallback_fn)(const double* A, const double* b, double reg, int n, double* out);

typedef struct {
  /* ---- MuJoCo: functions, model, data and the mjData arrays used */
  mj_step_fn mj_step;
  muscle_gain_fn muscle_gain;
  fallback_fn fallback;
  const void* m;
  void* d;
  double *qpos, *qvel, *ctrl, *qacc, *ten_length, *ten_velocity, *ten_J;
  double *actuator_length, *actuator_velocity, *actuator_moment;
  int *moment_rownnz, *moment_rowadr, *moment_colind;
  int nv;
  int steps_per_sample;
  int motors[EXO_MOTORS];
  int human_dof[EXO_JOINTS];
  /* ---- what a sample reads (SimulatedExo.block_samples): exo joints, the servo law, the IMU's
   * root joints (pitch qpos, pitch dof, x dof, z dof; has_root 0 for a fixed hip module), cuffs */
  int exo_qpos[EXO_MOTORS], exo_dof[EXO_MOTORS];
  double servo_gain[EXO_MOTORS], servo_bias[EXO_MOTORS][3], servo_limit[EXO_MOTORS][2], ctrl_range[EXO_MOTORS][2];
  int has_root, root_qpos, root_dof[3];
  int n_cuffs;
  int cuffs[EXO_MAX_CUFFS];
  double cuff_stiffness[EXO_MAX_CUFFS], cuff_damping[EXO_MAX_CUFFS];
  int cuff_jac[EXO_MAX_CUFFS][EXO_MOTORS];  /* address in ten_J of each (cuff, exo dof) entry, -1: zero */
  /* ---- muscles (order physics.muscle_names) and their curves */
  int n_muscles;
  int muscles[EXO_MAX_MUSCLES];  /* actuator ids */
  int leg[EXO_MAX_MUSCLES];      /* 0 left, 1 right */
  double lengthrange[EXO_MAX_MUSCLES][2];
  double acc0[EXO_MAX_MUSCLES];
  double prm[EXO_MAX_MUSCLES][9];
  double f0[EXO_MAX_MUSCLES];
  double capacity[EXO_MAX_MUSCLES];  /* F_max x strength (N) */
  double acting[EXO_JOINTS];         /* 1 for hips and knees */
  /* ---- the user's configuration, in physics steps where a duration */
  double effort_nm, velocity_scale, effort_weight, band, dt;
  int every, period, pulse, perception, neural;
  int max_rounds;  /* of the active set before scipy takes over */
  /* ---- 3CC-r fatigue (arrays of n_muscles, owned by Python's MuscleFatigue) */
  int fatigue_on;
  double fatigue_rate, recovery_rate, rest_recovery, develop_gain, relax_gain;
  double *fat_active, *fat_resting, *fat_fatigued;
  /* ---- the user's state */
  long k, next_pulse;
  int pulse_left;
  double direction;
  double* seen;       /* ring of perception + 1 cadences */
  int seen_head;
  double* queue;      /* ring of (neural + 1) x n_muscles excitations */
  int queue_head;
  double excitation[EXO_MAX_MUSCLES];
  double desired_torque[EXO_JOINTS];
  int warm[EXO_MAX_MUSCLES];  /* active-set state per muscle: 0 free, -1 lower, +1 upper bound */
  /* ---- the gait's motion as the user feels it (the oracle's gait_motion): the targets' change over a
   * sensor period, human joint spanned_human[k] moved by exo joint spanned_exo[k], ankles 0 */
  double prev_target[EXO_MOTORS], sample_dt;
  int spanned_human[EXO_MOTORS], spanned_exo[EXO_MOTORS];
  /* ---- per-call inputs (n_max rows, filled by Python) */
  double *targets, *omega;  /* n x 4, n */
  /* ---- per-call outputs, one row per sample: the true sensor values (q, motor torque, IMU?), the
   * cuffs' torque on the exo joints, the exo joint velocities, the whole qvel, the user's push */
  double *out_true, *out_truth, *out_v, *out_qvel, *out_pushing;
  int n_probes;
  double* probe_src[EXO_MAX_PROBES];
  int probe_size[EXO_MAX_PROBES];
  double* probe_out[EXO_MAX_PROBES];
  /* ---- mj_step timing for `bench env` (timed: accumulate physics_wall_s) */
  int timed;
  double physics_wall_s;
  long fallbacks;
  /* ---- MuJoCo's warning counters (mjData.warning[i].number: n_warnings ints, warnings_stride apart) */
  const int* warnings;
  int n_warnings, warnings_stride;
} exo_plant;

static long warning_count(const exo_plant* p) {
  long total = 0;
  for (int i = 0; i < p->n_warnings; i++) total += p->warnings[i * p->warnings_stride];
  return total;
}


/* The capacities of limits.h by name, for the Python side (its one source of them); -1 if unknown. */
static const struct { const char* name; int value; } LIMITS[] = {
    {"max_muscles", EXO_MAX_MUSCLES}, {"joints", EXO_JOINTS}, {"motors", EXO_MOTORS},
    {"max_probes", EXO_MAX_PROBES}, {"max_cuffs", EXO_MAX_CUFFS}, {"max_human", EXO_MAX_HUMAN}};
int exo_limit(const char* name) {
  for (size_t i = 0; i < sizeof(LIMITS) / sizeof(LIMITS[0]); i++)
    if (strcmp(LIMITS[i].name, name) == 0) return LIMITS[i].value;
  return -1;
}

/* The struct's layout for Python (reflect.h): the ctypes mirror is built from this table. */
const exo_field EXO_PLANT_FIELDS[] = {
    EXO_FIELD(exo_plant, mj_step, 'p', 0),
    EXO_FIELD(exo_plant, muscle_gain, 'p', 0),
    EXO_FIELD(exo_plant, fallback, 'p', 0),
    EXO_FIELD(exo_plant, m, 'p', 0),
    EXO_FIELD(exo_plant, d, 'p', 0),
    EXO_FIELD(exo_plant, qpos, 'D', 0),
    EXO_FIELD(exo_plant, qvel, 'D', 0),
    EXO_FIELD(exo_plant, ctrl, 'D', 0),
    EXO_FIELD(exo_plant, qacc, 'D', 0),
    EXO_FIELD(exo_plant, ten_length, 'D', 0),
    EXO_FIELD(exo_plant, ten_velocity, 'D', 0),
    EXO_FIELD(exo_plant, ten_J, 'D', 0),
    EXO_FIELD(exo_plant, actuator_length, 'D', 0),
    EXO_FIELD(exo_plant, actuator_velocity, 'D', 0),
    EXO_FIELD(exo_plant, actuator_moment, 'D', 0),
    EXO_FIELD(exo_plant, moment_rownnz, 'I', 0),
    EXO_FIELD(exo_plant, moment_rowadr, 'I', 0),
    EXO_FIELD(exo_plant, moment_colind, 'I', 0),
    EXO_FIELD(exo_plant, nv, 'i', 0),
    EXO_FIELD(exo_plant, steps_per_sample, 'i', 0),
    EXO_FIELD(exo_plant, motors, 'i', 1),
    EXO_FIELD(exo_plant, human_dof, 'i', 1),
    EXO_FIELD(exo_plant, exo_qpos, 'i', 1),
    EXO_FIELD(exo_plant, exo_dof, 'i', 1),
    EXO_FIELD(exo_plant, servo_gain, 'd', 1),
    EXO_FIELD(exo_plant, servo_bias, 'd', 3),
    EXO_FIELD(exo_plant, servo_limit, 'd', 2),
    EXO_FIELD(exo_plant, ctrl_range, 'd', 2),
    EXO_FIELD(exo_plant, has_root, 'i', 0),
    EXO_FIELD(exo_plant, root_qpos, 'i', 0),
    EXO_FIELD(exo_plant, root_dof, 'i', 1),
    EXO_FIELD(exo_plant, n_cuffs, 'i', 0),
    EXO_FIELD(exo_plant, cuffs, 'i', 1),
    EXO_FIELD(exo_plant, cuff_stiffness, 'd', 1),
    EXO_FIELD(exo_plant, cuff_damping, 'd', 1),
    EXO_FIELD(exo_plant, cuff_jac, 'i', 4),
    EXO_FIELD(exo_plant, n_muscles, 'i', 0),
    EXO_FIELD(exo_plant, muscles, 'i', 1),
    EXO_FIELD(exo_plant, leg, 'i', 1),
    EXO_FIELD(exo_plant, lengthrange, 'd', 2),
    EXO_FIELD(exo_plant, acc0, 'd', 1),
    EXO_FIELD(exo_plant, prm, 'd', 9),
    EXO_FIELD(exo_plant, f0, 'd', 1),
    EXO_FIELD(exo_plant, capacity, 'd', 1),
    EXO_FIELD(exo_plant, acting, 'd', 1),
    EXO_FIELD(exo_plant, effort_nm, 'd', 0),
    EXO_FIELD(exo_plant, velocity_scale, 'd', 0),
    EXO_FIELD(exo_plant, effort_weight, 'd', 0),
    EXO_FIELD(exo_plant, band, 'd', 0),
    EXO_FIELD(exo_plant, dt, 'd', 0),
    EXO_FIELD(exo_plant, every, 'i', 0),
    EXO_FIELD(exo_plant, period, 'i', 0),
    EXO_FIELD(exo_plant, pulse, 'i', 0),
    EXO_FIELD(exo_plant, perception, 'i', 0),
    EXO_FIELD(exo_plant, neural, 'i', 0),
    EXO_FIELD(exo_plant, max_rounds, 'i', 0),
    EXO_FIELD(exo_plant, fatigue_on, 'i', 0),
    EXO_FIELD(exo_plant, fatigue_rate, 'd', 0),
    EXO_FIELD(exo_plant, recovery_rate, 'd', 0),
    EXO_FIELD(exo_plant, rest_recovery, 'd', 0),
    EXO_FIELD(exo_plant, develop_gain, 'd', 0),
    EXO_FIELD(exo_plant, relax_gain, 'd', 0),
    EXO_FIELD(exo_plant, fat_active, 'D', 0),
    EXO_FIELD(exo_plant, fat_resting, 'D', 0),
    EXO_FIELD(exo_plant, fat_fatigued, 'D', 0),
    EXO_FIELD(exo_plant, k, 'l', 0),
    EXO_FIELD(exo_plant, next_pulse, 'l', 0),
    EXO_FIELD(exo_plant, pulse_left, 'i', 0),
    EXO_FIELD(exo_plant, direction, 'd', 0),
    EXO_FIELD(exo_plant, seen, 'D', 0),
    EXO_FIELD(exo_plant, seen_head, 'i', 0),
    EXO_FIELD(exo_plant, queue, 'D', 0),
    EXO_FIELD(exo_plant, queue_head, 'i', 0),
    EXO_FIELD(exo_plant, excitation, 'd', 1),
    EXO_FIELD(exo_plant, desired_torque, 'd', 1),
    EXO_FIELD(exo_plant, warm, 'i', 1),
    EXO_FIELD(exo_plant, prev_target, 'd', 1),
    EXO_FIELD(exo_plant, sample_dt, 'd', 0),
    EXO_FIELD(exo_plant, spanned_human, 'i', 1),
    EXO_FIELD(exo_plant, spanned_exo, 'i', 1),
    EXO_FIELD(exo_plant, targets, 'D', 0),
    EXO_FIELD(exo_plant, omega, 'D', 0),
    EXO_FIELD(exo_plant, out_true, 'D', 0),
    EXO_FIELD(exo_plant, out_truth, 'D', 0),
    EXO_FIELD(exo_plant, out_v, 'D', 0),
    EXO_FIELD(exo_plant, out_qvel, 'D', 0),
    EXO_FIELD(exo_plant, out_pushing, 'D', 0),
    EXO_FIELD(exo_plant, n_probes, 'i', 0),
    EXO_FIELD(exo_plant, probe_src, 'A', 1),
    EXO_FIELD(exo_plant, probe_size, 'i', 1),
    EXO_FIELD(exo_plant, probe_out, 'A', 1),
    EXO_FIELD(exo_plant, timed, 'i', 0),
    EXO_FIELD(exo_plant, physics_wall_s, 'd', 0),
    EXO_FIELD(exo_plant, fallbacks, 'l', 0),
    EXO_FIELD(exo_plant, warnings, 'I', 0),
    EXO_FIELD(exo_plant, n_warnings, 'i', 0),
    EXO_FIELD(exo_plant, warnings_stride, 'i', 0)
};
const exo_struct EXO_PLANT_STRUCT = {"plant", EXO_PLANT_FIELDS, (int)(sizeof(EXO_PLANT_FIELDS) / sizeof(EXO_PLANT_FIELDS[0])), (int)sizeof(exo_plant)};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* redundancy._solve3: a symmetric 3 x 3 system by Cramer's rule, same operation order */
static void solve3(const double M[3][3], const double r[3], double y[3]) {
  double a = M[0][0], b = M[0][1], c = M[0][2], e = M[1][1], f = M[1][2], i = M[2][2];
  double co0 = e * i - f * f, co1 = c * f - b * i, co2 = b * f - c * e;
  double det = a * co0 + b * co1 + c * co2;
  y[0] = (co0 * r[0] + co1 * r[1] + co2 * r[2]) / det;
  y[1] = (co1 * r[0] + (a * i - c * c) * r[1] + (b * c - a * f) * r[2]) / det;
  y[2] = (co2 * r[0] + (b * c - a * f) * r[1] + (a * e - b * b) * r[2]) / det;
}

/* redundancy.bounded_least_squares for one leg: cols[k] = column k of the 3 x n matrix A */
static void bounded_least_squares(exo_plant* p, double cols[][3], const double bb[3], double reg, int n,
                                  int* state, double* u) {
  for (int round = 0; round < p->max_rounds; round++) {
    double M[3][3] = {{reg, 0.0, 0.0}, {0.0, reg, 0.0}, {0.0, 0.0, reg}};
    double r[3] = {bb[0], bb[1], bb[2]}, y[3];
    for (int k = 0; k < n; k++) {
      double c0 = cols[k][0], c1 = cols[k][1], c2 = cols[k][2];
      if (state[k] == 0) {
        M[0][0] += c0 * c0;
        M[0][1] += c0 * c1;
        M[0][2] += c0 * c2;
        M[1][1] += c1 * c1;
        M[1][2] += c1 * c2;
        M[2][2] += c2 * c2;
      } else if (state[k] > 0) {
        r[0] -= c0;
        r[1] -= c1;
        r[2] -= c2;
      }
    }
    M[1][0] = M[0][1];
    M[2][0] = M[0][2];
    M[2][1] = M[1][2];
    solve3(M, r, y);
    int moved = 0;
    for (int k = 0; k < n; k++) {
      u[k] = 0.0;
      if (state[k] == 0) {
        double uk = cols[k][0] * y[0] + cols[k][1] * y[1] + cols[k][2] * y[2];
        if (uk < 0.0) {
          state[k] = -1, uk = 0.0, moved = 1;
        } else if (uk > 1.0) {
          state[k] = 1, uk = 1.0, moved = 1;
        }
        u[k] = uk;
      } else if (state[k] > 0) {
        u[k] = 1.0;
      }
    }
    if (moved) continue;
    double res[3] = {-bb[0], -bb[1], -bb[2]};  /* A u - b */
    for (int k = 0; k < n; k++) {
      if (u[k] != 0.0) {
        res[0] += cols[k][0] * u[k];
        res[1] += cols[k][1] * u[k];
        res[2] += cols[k][2] * u[k];
      }
    }
    double worst = 0.0;
    int worst_k = -1;
    for (int k = 0; k < n; k++) {
      if (state[k]) {
        double g = cols[k][0] * res[0] + cols[k][1] * res[1] + cols[k][2] * res[2] + reg * u[k];
        if (((state[k] < 0 && 0.0 < -g) || (state[k] > 0 && 0.0 < g)) && fabs(g) > worst) {
          worst = fabs(g), worst_k = k;
        }
      }
    }
    if (worst_k < 0) return;
    state[worst_k] = 0;
  }
  /* rounds ran out (never seen in the tests' episodes): scipy's bvls solves it, called back in Python */
  double A[3 * EXO_MAX_MUSCLES];
  for (int k = 0; k < n; k++)
    for (int j = 0; j < 3; j++) A[j * n + k] = cols[k][j];
  p->fallbacks++;
  p->fallback(A, bb, reg, n, u);
}

/* MuscleRedundancySolver.solve for the present desired torque, into p->excitation */
static void solve(exo_plant* p) {
  double cols[EXO_MAX_MUSCLES][3], u[EXO_MAX_MUSCLES];
  int members[EXO_MAX_MUSCLES], state[EXO_MAX_MUSCLES];
  for (int i = 0; i < p->n_muscles; i++) p->excitation[i] = 0.0;
  for (int side = 0; side < 2; side++) {
    const double* t = p->desired_torque + 3 * side;
    if (t[0] == 0.0 && t[1] == 0.0 && t[2] == 0.0) continue;  /* not t.any() */
    int n = 0;
    double scale = 0.0;
    for (int i = 0; i < p->n_muscles; i++) {
      if (p->leg[i] != side) continue;
      int a = p->muscles[i];
      /* capacity x force-length-velocity (MuJoCo's curve), then the moment arm -dL/dq */
      double flv = -p->muscle_gain(p->actuator_length[a], p->actuator_velocity[a], p->lengthrange[i],
                                   p->acc0[i], p->prm[i]) / p->f0[i];
      double cap = p->capacity[i] * flv;
      for (int j = 0; j < 3; j++) {
        int dof = p->human_dof[3 * side + j];
        double dense = 0.0;
        int adr = p->moment_rowadr[a], nnz = p->moment_rownnz[a];
        for (int q = adr; q < adr + nnz; q++)
          if (p->moment_colind[q] == dof) dense = p->actuator_moment[q];
        double arm = -dense;
        cols[n][j] = arm * cap;
        if (fabs(cols[n][j]) > scale) scale = fabs(cols[n][j]);
      }
      members[n] = i;
      state[n] = p->warm[i];
      n++;
    }
    if (scale == 0.0) continue;  /* no muscle of this leg can pull right now */
    bounded_least_squares(p, cols, t, p->effort_weight * (scale * scale), n, state, u);
    for (int q = 0; q < n; q++) {
      p->excitation[members[q]] = u[q];
      p->warm[members[q]] = state[q];
    }
  }
}

/* MuscleFatigue.step in place: target loads in, delivered activations (M_A) out */
static void fatigue_step(exo_plant* p, const double* target, double* drive) {
  double dt = p->dt;
  for (int i = 0; i < p->n_muscles; i++) {
    double tl = fmin(fmax(target[i], 0.0), 1.0);
    double ma0 = p->fat_active[i], mr = p->fat_resting[i], mf = p->fat_fatigued[i];
    double need = tl - ma0;
    double ctrl = need > 0 ? p->develop_gain * fmin(need, mr) : p->relax_gain * need;
    double rr = tl <= 0.0 ? p->rest_recovery * p->recovery_rate : p->recovery_rate;
    double ma = ma0 + dt * (ctrl - p->fatigue_rate * ma0);
    double mr1 = mr + dt * (-ctrl + rr * mf);
    double mf1 = mf + dt * (p->fatigue_rate * ma0 - rr * mf);
    ma = fmin(fmax(ma, 0.0), 1.0);
    mr1 = fmin(fmax(mr1, 0.0), 1.0);
    mf1 = fmin(fmax(mf1, 0.0), 1.0);
    double total = ma + mr1 + mf1;
    p->fat_active[i] = ma / total;
    p->fat_resting[i] = mr1 / total;
    p->fat_fatigued[i] = mf1 / total;
    drive[i] = p->fat_active[i];
  }
}

/* InteractingUser.control: one physics step of the user */
static void user_control(exo_plant* p, double omega, double omega_desired, const double* motion) {
  int L = p->perception + 1;
  p->seen[p->seen_head] = omega;
  p->seen_head = (p->seen_head + 1) % L;
  if (p->k == p->next_pulse) {
    p->next_pulse += p->period;
    double seen = p->seen[p->seen_head];  /* the oldest: `perception` steps ago */
    p->direction = seen < omega_desired - p->band ? 1.0 : seen > omega_desired + p->band ? -1.0 : 0.0;
    p->pulse_left = p->direction != 0.0 ? p->pulse : 0;
  }
  int pushing = p->pulse_left > 0;
  if (p->k % p->every == 0) {
    if (pushing) {
      double gain = p->direction * p->effort_nm;
      for (int j = 0; j < EXO_JOINTS; j++)
        p->desired_torque[j] = gain * p->acting[j] * tanh(motion[j] / p->velocity_scale);
      solve(p);
    } else {
      for (int j = 0; j < EXO_JOINTS; j++) p->desired_torque[j] = 0.0;
      for (int i = 0; i < p->n_muscles; i++) p->excitation[i] = 0.0;
    }
  }
  int nm = p->n_muscles, Q = p->neural + 1;
  memcpy(p->queue + (size_t)p->queue_head * nm, p->excitation, sizeof(double) * nm);
  p->queue_head = (p->queue_head + 1) % Q;
  const double* delayed = p->queue + (size_t)p->queue_head * nm;
  double drive[EXO_MAX_MUSCLES];
  if (p->fatigue_on) {
    fatigue_step(p, delayed, drive);
    delayed = drive;
  }
  for (int i = 0; i < nm; i++) p->ctrl[p->muscles[i]] = delayed[i];
  if (pushing) p->pulse_left -= 1;
  p->k += 1;
}

static void step(exo_plant* p) {
  if (p->timed) {
    double t0 = now_s();
    p->mj_step(p->m, p->d);
    p->physics_wall_s += now_s() - t0;
  } else {
    p->mj_step(p->m, p->d);
  }
}

#define COPY(dst, row, src, size) memcpy((dst) + (size_t)(row) * (size), (src), sizeof(double) * (size))

/* SimulatedExo._servo: clip(kp (clip(q*) - q) - kv q') at the motor limit, the drive's own law */
static double servo(const exo_plant* p, int j, double q, double v, double ctrl) {
  double cmd = fmin(fmax(ctrl, p->ctrl_range[j][0]), p->ctrl_range[j][1]);
  double tau = p->servo_gain[j] * cmd + p->servo_bias[j][0] + p->servo_bias[j][1] * q + p->servo_bias[j][2] * v;
  return fmin(fmax(tau, p->servo_limit[j][0]), p->servo_limit[j][1]);
}

/* SimulatedExo.step_block + block_samples with the user in the plant: n sensor periods toward the
 * desired cadence omega_desired; relaxed: the warm-up user, who wants the cadence they get. */
int exo_plant_run(exo_plant* p, int n, int relaxed, double omega_desired) {
  int width = p->has_root ? 12 : 8;
  long warned_before = warning_count(p);
  for (int i = 0; i < n; i++) {
    for (int j = 0; j < EXO_MOTORS; j++) p->ctrl[p->motors[j]] = p->targets[4 * i + j];
    double w = p->omega[i], wd = relaxed ? w : omega_desired;
    const double* target = p->targets + 4 * i;
    double motion[EXO_JOINTS] = {0.0};
    for (int k = 0; k < EXO_MOTORS; k++) {
      int e = p->spanned_exo[k];
      motion[p->spanned_human[k]] = (target[e] - p->prev_target[e]) / p->sample_dt;
    }
    memcpy(p->prev_target, target, sizeof(p->prev_target));
    user_control(p, w, wd, motion);
    /* the sample's instant: encoders, the drive's torque for the command in force, IMU tilt and rate */
    double* row = p->out_true + (size_t)i * width;
    for (int j = 0; j < EXO_MOTORS; j++) {
      double q = p->qpos[p->exo_qpos[j]], v = p->qvel[p->exo_dof[j]];
      row[j] = q;
      row[4 + j] = servo(p, j, q, v, p->ctrl[p->motors[j]]);
      p->out_v[4 * i + j] = v;
    }
    if (p->has_root) row[8] = p->qpos[p->root_qpos], row[9] = p->qvel[p->root_dof[0]];
    COPY(p->out_qvel, i, p->qvel, p->nv);
    for (int q = 0; q < p->n_probes; q++) COPY(p->probe_out[q], i, p->probe_src[q], p->probe_size[q]);
    step(p);
    /* qacc and tendon states now describe the instant sampled above */
    if (p->has_root) row[10] = p->qacc[p->root_dof[1]], row[11] = p->qacc[p->root_dof[2]];
    double* truth = p->out_truth + 4 * i;
    for (int c = 0; c < p->n_cuffs; c++) {  /* tension x dL/dq, summed over the cuffs in order */
      int t = p->cuffs[c];
      double tension = -p->cuff_stiffness[c] * p->ten_length[t] - p->cuff_damping[c] * p->ten_velocity[t];
      for (int j = 0; j < EXO_MOTORS; j++) {
        int adr = p->cuff_jac[c][j];
        double term = tension * (adr >= 0 ? p->ten_J[adr] : 0.0);
        truth[j] = c == 0 ? term : truth[j] + term;
      }
    }
    for (int s = 1; s < p->steps_per_sample; s++) {
      user_control(p, w, wd, motion);
      step(p);
    }
    p->out_pushing[i] = p->pulse_left > 0 ? p->direction : 0.0;  /* after the sample's last user step */
  }
  /* Episode._period's divergence check: a new MuJoCo warning or a non-finite acceleration */
  if (warning_count(p) > warned_before) return 1;
  for (int i = 0; i < p->nv; i++)
    if (!isfinite(p->qacc[i])) return 1;
  return 0;
}
