/* The end of Episode._period in C (exo_hri_bench/control/episode.py): the true interaction energy,
 * the estimated energy's total, and the episode's scoring record for one agent period.
 *
 * The one implementation; its Python statement (tests/oracle/plant.py: PythonScore) is the same
 * arithmetic in the same order (numpy's
 * summation orders: a row sum of a C-ordered block is numpy_row_sum; the muscles' activation sum is
 * sequential, the order numpy reduces a fancy-indexed copy in; no fused multiply-add), so both give
 * the same numbers bit for bit (tests/test_compiled_plant.py compares whole episodes). */
#include "numpy_sum.h"

#include "limits.h"
#include "reflect.h"
enum { MOTORS = EXO_MOTORS, MAX_HUMAN = EXO_MAX_HUMAN, MAX_MUSCLES = EXO_MAX_MUSCLES };

/* The episode record's channels, in order (t, written at reset, is not here): stated once, here;
 * Python reads the names with exo_score_channel (control/episode.py: RECORD_CHANNELS). */
#define RECORD_CHANNELS(X) X(OMEGA, omega) X(OMEGA_DESIRED, omega_desired) X(RHO, rho) \
  X(OMEGA_DDOT, omega_ddot) X(ENERGY, energy) X(ENERGY_TRUE, energy_true) X(E_EFF, e_eff) \
  X(USER_PUSHING, user_pushing) X(ACTIVATION_SQ, activation_sq) X(HUMAN_POWER, human_power) \
  X(EXO_Q, exo_q) X(EXO_Q_REF, exo_q_ref) X(TAU_HRI_TRUE, tau_hri_true) X(TAU_HRI_EST, tau_hri_est)
/* Energies carried across periods (the last two: the period's final baseline-relative values);
 * Python reads the names with exo_score_energy (simulator/score.py: ENERGIES). */
#define CARRIED_ENERGIES(X) X(EST_RAW, e_est_raw) X(TRUE_RAW, e_true_raw) X(P_TRUE_LAST, p_true_last) \
  X(BASE, e_base) X(TRUE_BASE, e_true_base) X(ENERGY, energy) X(ENERGY_TRUE, energy_true)
#define AS_RECORD(id, name) R_##id,
#define AS_ENERGY(id, name) E_##id,
#define AS_NAME(id, name) #name,
enum { RECORD_CHANNELS(AS_RECORD) R_COUNT };
enum { CARRIED_ENERGIES(AS_ENERGY) E_COUNT };
static const char* const CHANNEL_NAMES[] = {RECORD_CHANNELS(AS_NAME)};
static const char* const ENERGY_NAMES[] = {CARRIED_ENERGIES(AS_NAME)};
const char* exo_score_channel(int i) { return (i >= 0 && i < R_COUNT) ? CHANNEL_NAMES[i] : 0; }
const char* exo_score_energy(int i) { return (i >= 0 && i < E_COUNT) ? ENERGY_NAMES[i] : 0; }

typedef struct {
  double* rec[R_COUNT];  /* the record's channels, (n_ticks, width) each, C order */
  double dt;             /* sensor period (s) */
  double* energies;      /* E_COUNT values */
  /* the period's inputs, n rows each (staged by Python into these buffers) */
  const double *omega, *rho, *omega_ddot, *q_ref, *tau_est, *energy_est;
  /* the plant's samples: true sensor values (width true_width), cuff torque, exo velocity, qvel, act,
   * qfrc_actuator (widths nv, nv and n_act), pushing */
  const double *true_values, *truth, *v, *qvel, *act, *qfrc;
  const double* pushing;
  int true_width, nv, n_act, n_muscles, n_human;
  int muscle_act[MAX_MUSCLES], human_dof[MAX_HUMAN];
} ScoreBlock;

/* The struct's layout for Python (reflect.h). */
const exo_field EXO_SCORE_FIELDS[] = {
    EXO_FIELD(ScoreBlock, rec, 'A', 1),
    EXO_FIELD(ScoreBlock, dt, 'd', 0),
    EXO_FIELD(ScoreBlock, energies, 'D', 0),
    EXO_FIELD(ScoreBlock, omega, 'D', 0),
    EXO_FIELD(ScoreBlock, rho, 'D', 0),
    EXO_FIELD(ScoreBlock, omega_ddot, 'D', 0),
    EXO_FIELD(ScoreBlock, q_ref, 'D', 0),
    EXO_FIELD(ScoreBlock, tau_est, 'D', 0),
    EXO_FIELD(ScoreBlock, energy_est, 'D', 0),
    EXO_FIELD(ScoreBlock, true_values, 'D', 0),
    EXO_FIELD(ScoreBlock, truth, 'D', 0),
    EXO_FIELD(ScoreBlock, v, 'D', 0),
    EXO_FIELD(ScoreBlock, qvel, 'D', 0),
    EXO_FIELD(ScoreBlock, act, 'D', 0),
    EXO_FIELD(ScoreBlock, qfrc, 'D', 0),
    EXO_FIELD(ScoreBlock, pushing, 'D', 0),
    EXO_FIELD(ScoreBlock, true_width, 'i', 0),
    EXO_FIELD(ScoreBlock, nv, 'i', 0),
    EXO_FIELD(ScoreBlock, n_act, 'i', 0),
    EXO_FIELD(ScoreBlock, n_muscles, 'i', 0),
    EXO_FIELD(ScoreBlock, n_human, 'i', 0),
    EXO_FIELD(ScoreBlock, muscle_act, 'i', 1),
    EXO_FIELD(ScoreBlock, human_dof, 'i', 1)
};
const exo_struct EXO_SCORE_STRUCT = {"score", EXO_SCORE_FIELDS, (int)(sizeof(EXO_SCORE_FIELDS) / sizeof(EXO_SCORE_FIELDS[0])), (int)sizeof(ScoreBlock)};

/* One period of n samples starting at ``tick``; ``record`` 0 in the warm-up (energies only). */
void exo_score_block(ScoreBlock* s, int n, int tick, int record, double e_eff, double omega_desired) {
  double* en = s->energies;
  double half = 0.5 * s->dt;
  double e_true = en[E_TRUE_RAW], prev = en[E_P_TRUE_LAST], e_est = en[E_EST_RAW], prod[MOTORS];
  for (int k = 0; k < n; k++) {
    /* p_true = np.add.reduce(tau_true * v_true, axis=1); e_true = continue_energy(p_true, ...) */
    for (int j = 0; j < MOTORS; j++) prod[j] = s->truth[MOTORS * k + j] * s->v[MOTORS * k + j];
    double p = numpy_row_sum(prod, MOTORS);
    e_true = e_true + (p + prev) * half;
    prev = p;
    /* e_est = np.add.reduce(energy, axis=1) */
    e_est = numpy_row_sum(s->energy_est + MOTORS * k, MOTORS);
    if (!record) continue;
    int row = tick + k;
    double e_rel = e_est - en[E_BASE], e_true_rel = e_true - en[E_TRUE_BASE];
    s->rec[R_OMEGA][row] = s->omega[k];
    s->rec[R_OMEGA_DESIRED][row] = omega_desired;
    s->rec[R_RHO][row] = s->rho[k];
    s->rec[R_OMEGA_DDOT][row] = s->omega_ddot[k];
    s->rec[R_ENERGY][row] = e_rel;
    s->rec[R_ENERGY_TRUE][row] = e_true_rel;
    s->rec[R_E_EFF][row] = e_eff;
    s->rec[R_USER_PUSHING][row] = s->pushing[k];
    double a2 = 0.0;  /* sequential, as numpy reduces the fancy-indexed (column-ordered) copy */
    for (int m = 0; m < s->n_muscles; m++) {
      double a = s->act[s->n_act * k + s->muscle_act[m]];
      a2 += a * a;
    }
    s->rec[R_ACTIVATION_SQ][row] = a2;
    for (int h = 0; h < s->n_human; h++) {
      int dof = s->human_dof[h];
      s->rec[R_HUMAN_POWER][s->n_human * row + h] = s->qfrc[s->nv * k + dof] * s->qvel[s->nv * k + dof];
    }
    for (int j = 0; j < MOTORS; j++) {
      s->rec[R_EXO_Q][MOTORS * row + j] = s->true_values[s->true_width * k + j];
      s->rec[R_EXO_Q_REF][MOTORS * row + j] = s->q_ref[MOTORS * k + j];
      s->rec[R_TAU_HRI_TRUE][MOTORS * row + j] = s->truth[MOTORS * k + j];
      s->rec[R_TAU_HRI_EST][MOTORS * row + j] = s->tau_est[MOTORS * k + j];
    }
    en[E_ENERGY] = e_rel, en[E_ENERGY_TRUE] = e_true_rel;
  }
  en[E_EST_RAW] = e_est, en[E_TRUE_RAW] = e_true, en[E_P_TRUE_LAST] = prev;
}
