/* What the two halves of the FMI 2.0 front (fmi2.c, fmi2_cosim.c) share: the instance,
 * the glue's with the importer's callbacks. */
#ifndef FMI2_FRONT_H
#define FMI2_FRONT_H

#include "fmi2Functions.h"
#include "glue.h"

typedef struct {
    Instance core; /* first: an fmi2Component is a pointer to both */
    fmi2CallbackFunctions cb;
} Fmi2Instance;

#endif
