/* What the two halves of the FMI 2.0 glue share: the instance, its modes and the
 * helpers every function uses. fmi2.c holds what both interfaces have in common and
 * Model Exchange; fmi2_cosim.c holds Co-Simulation and its embedded solver. The FMU is
 * compiled with hidden visibility: it exports nothing but the fmi2 functions. */
#ifndef FMI2_GLUE_H
#define FMI2_GLUE_H

#include "fmi2Functions.h"
#include "fmi2_adapter.h"

/* The states of the standard's state machines (FMI 2.0, sections 3.2.3 and 4.2.4): the
 * two Model-Exchange modes and the two Co-Simulation step states reached here (fmi2DoStep
 * runs synchronously: no step is ever in progress or canceled). */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS = 1 << 3,
    MODE_STEP_COMPLETE = 1 << 4,
    MODE_STEP_FAILED = 1 << 5,
    MODE_TERMINATED = 1 << 6,
    MODE_ERROR = 1 << 7
} Mode;

#define MODES_ANY                                                                                       \
    (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS | MODE_STEP_COMPLETE |      \
     MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)
#define MODES_GET (MODES_ANY & ~MODE_INSTANTIATED)
#define MODES_RUNNING (MODE_EVENT | MODE_CONTINUOUS)
#define MODES_SET (MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_RUNNING | MODE_STEP_COMPLETE)

/* Everything an FMU state snapshot has to hold. */
typedef struct {
    Mode mode;
    double time;
    Values v;
    int valid; /* outputs and derivatives in v.r are up to date */
    /* Co-Simulation */
    double input_derivative[AT_LEAST_ONE(NU)]; /* du/dt of each input, from its value at `time` */
    double step_guess;                         /* the embedded solver's next step to try, s; 0: none yet */
    double last_successful_time;               /* of the last fmi2DoStep, s */
    fmi2Status last_step_status;
    int tolerance_defined;                     /* fmi2SetupExperiment gave `tolerance` */
    double tolerance;
} Data;

/* What is known of the Jacobian at the current point (the states, inputs, parameters
 * and time). An importer that builds a Jacobian column by column asks one directional
 * derivative per known at the same point, each a unit seed: the first such call has the
 * adapter compute every column at once (adapter_jacobian), which the later calls only
 * multiply with their seeds. Any other direction asked first is one evaluation along
 * it, and the second call at the point computes the columns: a single evaluation costs
 * much less than all the columns, so a point where one product J v is asked does not
 * pay more. */
typedef enum {
    JACOBIAN_UNASKED, /* no directional derivative asked at the current point yet */
    JACOBIAN_ASKED,   /* one asked (not a column), by a single evaluation */
    JACOBIAN_KNOWN,   /* the columns hold the Jacobian at the current point */
    JACOBIAN_FAILED   /* adapter_jacobian failed here: single evaluations only */
} JacobianState;

typedef struct {
    JacobianState state;
    double (*columns)[N_REALS]; /* N_KNOWNS columns, see adapter_jacobian; NULL until needed */
    void *workspace;            /* the adapter's, allocated with the columns */
} Jacobian;

typedef struct {
    char name[256];
    fmi2Type type;
    fmi2CallbackFunctions cb;
    int logging;
    Data data;
    Jacobian jacobian; /* not part of an FMU state: a restored state forgets it */
    double *solver;    /* the embedded solver's scratch (Co-Simulation), allocated at the first step */
} Instance;

/* Logs a message; fmi2OK messages only with debug logging on. */
void log_message(Instance *c, fmi2Status status, const char *category, const char *fmt, ...);
/* Misuse: logged, and the instance goes to the error state. */
fmi2Status fail(Instance *c, const char *fmt, ...);
/* A point outside the model's domain: logged with the time, the instance unchanged. */
fmi2Status discard(Instance *c, const char *fmt, ...);
/* Whether the call is allowed in the current mode; logs and refuses if not. */
int allowed(Instance *c, const char *function, int modes);
/* Whether the instance is of the interface a function belongs to; logs and refuses if not. */
int of_interface(Instance *c, const char *function, fmi2Type type);
/* Checks one value of a Real variable against its range (see fmi2.c). */
fmi2Status check_value(Instance *c, const VarInfo *v, double value);
void enter_mode(Instance *c, Mode mode);
/* A state, input, parameter or the time was set: nothing computed is up to date. */
void point_changed(Instance *c);
/* Brings derivatives and outputs up to date with the current states and inputs. */
fmi2Status update(Instance *c);

#endif
