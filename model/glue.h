/* The instance every FMI front shares, whatever its FMI version (fmi2.c, fmi2_cosim.c for
 * FMI 2.0; fmi3.c for FMI 3.0): its modes, its values, the Jacobian at its point, and the
 * helpers that check, evaluate and restore it (glue.c, glue_jacobian.c, glue_solver.c).
 * Statuses are numbered as both versions number theirs, so a front returns them as its
 * own. A front embeds Instance first in its own struct and reaches the importer through
 * the Host functions it sets. The FMU is compiled with hidden visibility: it exports
 * nothing but its front's fmi functions. */
#ifndef GLUE_H
#define GLUE_H

#include "model_adapter.h"

#include <stddef.h>

/* fmi2Status and fmi3Status alike (FMI 3.0 has no Pending). */
typedef enum { GLUE_OK, GLUE_WARNING, GLUE_DISCARD, GLUE_ERROR, GLUE_FATAL, GLUE_PENDING } Status;

/* fmi2Type's numbering. */
typedef enum { INTERFACE_ME, INTERFACE_CS } Interface;

/* The states of the standard's state machines (FMI 2.0, sections 3.2.3 and 4.2.4; FMI 3.0,
 * sections 3.2 and 4.2): the two Model-Exchange modes and the two Co-Simulation step states
 * reached here (a step runs synchronously: none is ever in progress or canceled). */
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
    double last_successful_time;               /* of the last step, s */
    Status last_step_status;
    int tolerance_defined;                     /* the importer gave `tolerance` */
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

typedef struct Instance Instance;

/* How the shared code reaches the importer: its logger and its memory (zeroed). */
typedef struct {
    void (*log)(const Instance *c, Status status, const char *category, const char *message);
    void *(*allocate)(const Instance *c, size_t n, size_t size);
    void (*release)(const Instance *c, void *p);
} Host;

struct Instance {
    char name[256];
    Interface type;
    Host host;
    int logging;
    Data data;
    Jacobian jacobian; /* not part of an FMU state: a restored state forgets it */
    int tunables_unchecked; /* a tunable parameter was set since the model last checked the parameters */
    double *solver;    /* the embedded solver's scratch (Co-Simulation), allocated at the first step */
};

/* ---------------------------------------------------------------- glue.c */

/* A fresh instance's fields (name, interface, host, logging; its values at their starts). */
void instance_init(Instance *c, const char *name, Interface type, Host host, int logging);
/* Frees what the instance allocated (not the instance itself). */
void instance_release(Instance *c);
/* The values at their start values, in Instantiated mode. */
void set_defaults(Data *d);

/* Logs a message; GLUE_OK messages only with debug logging on. */
void log_message(Instance *c, Status status, const char *category, const char *fmt, ...);
/* Misuse: logged, and the instance goes to the error state. */
Status fail(Instance *c, const char *fmt, ...);
/* A point outside the model's domain: logged with the time, the instance unchanged. */
Status discard(Instance *c, const char *fmt, ...);
/* Whether the call is allowed in the current mode; logs and refuses if not. */
int allowed(Instance *c, const char *function, int modes);
/* Whether the instance is of the interface a function belongs to; logs and refuses if not. */
int of_interface(Instance *c, const char *function, Interface type);
/* Whether vr is not below count; if so, fails naming it. */
int bad_vr(Instance *c, const char *function, unsigned vr, size_t count);
/* Whether value is finite and in the variable's range. */
int in_range(const VarInfo *v, double value);
/* Checks one value of a Real variable against its range (see glue.c). */
Status check_value(Instance *c, const VarInfo *v, double value);
/* Checks one value of a set call (value NULL: no range) before anything is set. */
Status check_set(Instance *c, const char *function, const VarInfo *vars, size_t count, unsigned vr,
                 const double *value);
void enter_mode(Instance *c, Mode mode);
/* A state, input, parameter or the time was set: nothing computed is up to date. */
void point_changed(Instance *c);
/* The Jacobian is only known at its point: forgotten when the point may have moved. */
void forget_jacobian(Instance *c);
/* An adapter's refusal as a status: discarded or failed, saying why. */
Status refused(Instance *c, AdapterStatus s, const char *why);
/* Whether a derivative or an output in r is not finite; if so, why. */
int not_finite(const double *r, char *why, size_t len);
/* The model's complaint about the tunables set since it last checked them (they are set
 * one call at a time and must agree once they are used), or NULL: they agree, now checked. */
const char *tunables_problem(Instance *c);
/* Brings derivatives and outputs up to date with the current states and inputs. */
Status update(Instance *c);
/* The model's event at the current point (the discrete variables, the states if they
 * jump); *states_changed says whether they did. */
Status event_update(Instance *c, int *states_changed);
/* The N_EVENT_INDICATORS event indicators at the current point into z, all finite. */
Status event_indicators(Instance *c, const char *function, double *z);
/* Completes the start values at the end of initialization (the adapter's), and the
 * first evaluation; the instance is then in Event Mode (Model Exchange) or at a
 * completed step (Co-Simulation). */
Status exit_initialization(Instance *c);

/* The FMU state (snapshot): its size, and taking, checking and restoring one. A state
 * from elsewhere is untrusted: every field is checked against its range before use. */
size_t snapshot_size(void);
/* The instance's state into snapshot (snapshot_size() bytes). */
void snapshot_take(const Instance *c, void *snapshot);
/* Whether the snapshot's header is not of this FMU and interface; if so, why. */
int snapshot_header_problem(const Instance *c, const void *snapshot, char *why, size_t len);
/* Whether the snapshot cannot be restored into this instance; if so, why, naming the field. */
int snapshot_problem(const Instance *c, const void *snapshot, char *why, size_t len);
/* Whether snapshot_size() bytes, a serialized state, cannot be restored (snapshot_problem
 * of their copy, aligned); if so, why. */
int serialized_problem(const Instance *c, const void *bytes, char *why, size_t len);
/* Restores a snapshot that has no problem. */
void snapshot_restore(Instance *c, const void *snapshot);

/* ---------------------------------------------------------------- glue_jacobian.c */

/* The known k (a state or an input, in the order of the Jacobian's columns): its Real index. */
unsigned known_vr(int k);
/* Whether the Real at vr is a known (a state or an input), and its column if so. */
int is_known(unsigned vr);
int known_index(unsigned vr);
/* The directional derivatives of the unknowns (Real indices, checked by the caller) along
 * seed (one per known; NULL entries are zero). column >= 0 says the seed is a unit seed on
 * that known, as an importer building the Jacobian column by column asks. Every product
 * finite, or discarded naming `function`. */
Status directional_derivative(Instance *c, const char *function, const double seed[N_KNOWNS], int column,
                              const unsigned unknown[], size_t n, double value[]);
/* The Jacobian entries d unknown / d known (Real indices: unknowns of any kind, knowns
 * states or inputs) at the current point, exact: from the Jacobian's columns, else one
 * evaluation along each known. J[i * n_known + k]. */
Status jacobian_entries(Instance *c, const char *function, const unsigned unknown[], size_t n_unknown,
                        const unsigned known[], size_t n_known, double J[]);

/* ---------------------------------------------------------------- glue_solver.c */

/* Co-Simulation's step (`function` names it): checks the instance and the step, then
 * integrates from the communication point t0, the instance's time, over h with the
 * embedded solver, the model's events handled inside. */
Status cosimulation_step(Instance *c, const char *function, double t0, double h);

#endif
