/* The struct tables of reflect.h, by name, for Python (native.py: structure). */
#include <string.h>

#include "reflect.h"

extern const exo_struct EXO_PLANT_STRUCT, EXO_SCORE_STRUCT, EXO_ESTIMATOR_STRUCT, EXO_ICPG_STRUCT;
static const exo_struct* const STRUCTS[] = {&EXO_PLANT_STRUCT, &EXO_SCORE_STRUCT, &EXO_ESTIMATOR_STRUCT,
                                            &EXO_ICPG_STRUCT};

static const exo_struct* find(const char* name) {
  for (size_t i = 0; i < sizeof(STRUCTS) / sizeof(STRUCTS[0]); i++)
    if (strcmp(STRUCTS[i]->name, name) == 0) return STRUCTS[i];
  return 0;
}

/* The size of struct ``name`` (bytes), -1 if there is none. */
int exo_struct_size(const char* name) {
  const exo_struct* s = find(name);
  return s ? s->size : -1;
}

/* Field i of struct ``name``: its name, and its offset, size, columns and kind through the pointers;
 * NULL past the last field. */
const char* exo_struct_field(const char* name, int i, int* offset, int* size, int* cols, char* kind) {
  const exo_struct* s = find(name);
  if (!s || i < 0 || i >= s->n_fields) return 0;
  *offset = s->fields[i].offset, *size = s->fields[i].size, *cols = s->fields[i].cols, *kind = s->fields[i].kind;
  return s->fields[i].name;
}
