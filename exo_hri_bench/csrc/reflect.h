/* Each struct Python hands to C is stated once, in C: a table of its fields (name, offset, size,
 * kind, columns) that native.py builds the ctypes mirror from (exo_struct_field, exo_struct_size in
 * reflect.c), so no Python restatement of a layout exists to drift.
 *
 * kind: 'd' double, 'i' int, 'l' long, 'D' double*, 'I' int*, 'A' an array of double*, 'p' a pointer
 * Python sets by address (void*, a function, or a buffer it hands over as an address).
 * cols: 0 a scalar, 1 a one-dimensional array, c > 1 a two-dimensional array of rows of c. */
#ifndef EXO_REFLECT_H
#define EXO_REFLECT_H
#include <stddef.h>

typedef struct {
  const char* name;
  int offset, size, cols;
  char kind;
} exo_field;

#define EXO_FIELD(type, name, kind, cols) \
  {#name, (int)offsetof(type, name), (int)sizeof(((type*)0)->name), cols, kind}

/* One struct's table, its length and its size, under the name Python asks for. */
typedef struct {
  const char* name;
  const exo_field* fields;
  int n_fields, size;
} exo_struct;

#endif
