/* Capacities shared by the compiled plant and the compiled score: their one definition. Python reads
   them by name (exo_limit in plant.c; native.limit). */
#ifndef EXO_LIMITS_H
#define EXO_LIMITS_H
#define EXO_MAX_MUSCLES 64
#define EXO_JOINTS 6  /* HUMAN_JOINT_ORDER: left hip, knee, ankle, right hip, knee, ankle */
#define EXO_MOTORS 4
#define EXO_MAX_PROBES 4
#define EXO_MAX_CUFFS 16
#define EXO_MAX_HUMAN 8
#endif
