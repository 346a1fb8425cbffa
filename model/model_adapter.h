/* The contract between the model-agnostic FMI glue (glue.h, and its FMI 2.0 and 3.0
 * fronts fmi2.c and fmi3.c) and one model, whose adapter (e.g. cable_adapter.c)
 * implements the functions below. It knows no FMI version: values are C doubles and ints.
 *
 * The glue owns everything FMI: the instance and its modes, the values of all
 * variables, argument and range checks, FMU states and logging. It keeps the values
 * in one array per type, indexed by value reference, as laid out by the generated
 * towcable_variables.h: the states, their derivatives and the inputs are contiguous
 * runs of Reals from VR_STATES, VR_DERIVATIVES and VR_INPUTS, in the order of the
 * model's variables.toml. The adapter moves values between these arrays and the
 * model's own structs through the field tables fmu_build generates for it. */
#ifndef MODEL_ADAPTER_H
#define MODEL_ADAPTER_H

#include "glibc_versions.h"
#include "towcable_variables.h"

#include <stddef.h>
#include <string.h>

/* ISO C has no empty arrays; a model may have no Integer or no Boolean variables. */
#define AT_LEAST_ONE(n) ((n) > 0 ? (n) : 1)

/* The values of every variable, by type, indexed by value reference. */
typedef struct {
    double r[AT_LEAST_ONE(N_REALS)];
    int i[AT_LEAST_ONE(N_INTEGERS)];
    int b[AT_LEAST_ONE(N_BOOLEANS)]; /* 0 or 1 */
} Values;

typedef enum {
    ADAPTER_OK,
    ADAPTER_DISCARD, /* the point is outside the model's domain; nothing was written */
    ADAPTER_ERROR    /* the parameters or start values cannot be used */
} AdapterStatus;

/* Size of the message buffer the glue passes to the adapter. */
#define ADAPTER_MESSAGE_SIZE 512

/* At the end of initialization: checks the parameters beyond their ranges (the glue
 * has checked those) and completes the start values, e.g. by solving for states in
 * v->r. Unless it returns ADAPTER_OK, says why in message; on ADAPTER_OK it may leave
 * a note there for the debug log. */
AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE]);

/* The parameters' problems beyond their ranges (NULL when they can be used), naming the
 * parameter: what adapter_initialize refuses, checked again on every restored FMU state
 * of an initialized instance (a restored state is untrusted input, like a parameter). */
const char *adapter_parameters_problem(const Values *v);

/* Computes the derivatives and outputs at time t and the states and inputs in v, and
 * writes them into v->r. With tangent non-NULL (N_REALS entries), a direction is given
 * at the state and input value references of tangent; the adapter also writes there,
 * at the derivative and output value references, their exact directional derivatives
 * along it. Unless it returns ADAPTER_OK, says why in message and writes nothing. */
AdapterStatus adapter_evaluate(Values *v, double t, double *tangent, char message[ADAPTER_MESSAGE_SIZE]);

/* The two event functions, which a model without event indicators (N_EVENT_INDICATORS 0,
 * from its table's [model] event_indicators) does not define: the glue then never calls them.
 *
 * Writes the N_EVENT_INDICATORS event indicators at time t and the states and inputs in
 * v into z; an event is due where one changes sign. Unless it returns ADAPTER_OK, says
 * why in message and writes nothing. */
AdapterStatus adapter_event_indicators(const Values *v, double t, double *z, char message[ADAPTER_MESSAGE_SIZE]);

/* At an event at time t: updates the discrete variables in v and, if the event makes
 * them jump, the states, setting *states_changed. *changed says whether anything in v
 * changed at all; after a change no indicator may be about to change sign again at the
 * same point (the Co-Simulation solver stops a step whose events repeat at one time).
 * Unless it returns ADAPTER_OK, says why in message and writes nothing. */
AdapterStatus adapter_event(Values *v, double t, int *changed, int *states_changed,
                            char message[ADAPTER_MESSAGE_SIZE]);

/* The knowns of a Jacobian, in the order of its columns: the NX states from VR_STATES,
 * then the NU inputs from VR_INPUTS. */
#define N_KNOWNS (NX + NU)

/* Bytes of scratch memory adapter_jacobian needs; the glue allocates them per instance. */
size_t adapter_jacobian_workspace(void);

/* The Jacobian at time t and the states and inputs in v, all at once: what adapter_evaluate
 * computes for a unit seed on each known, bit for bit. Writes the derivatives and outputs
 * into v->r, and into jacobian[k], at the derivative and output value references, their
 * derivatives by the k-th known. workspace holds adapter_jacobian_workspace() bytes.
 * Unless it returns ADAPTER_OK, says why in message and writes nothing into v. */
AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE]);

/* Column k of the Jacobian by one adapter_evaluate along a unit seed on known k, into
 * jacobian[k]; point takes the values there (adapter_evaluate writes it only if it succeeds). */
static inline AdapterStatus jacobian_column(Values *point, double t, int k, double (*jacobian)[N_REALS],
                                            char message[ADAPTER_MESSAGE_SIZE])
{
    memset(jacobian[k], 0, sizeof jacobian[k]);
    jacobian[k][k < NX ? VR_STATES + k : VR_INPUTS + (k - NX)] = 1.0;
    return adapter_evaluate(point, t, jacobian[k], message);
}

/* The Jacobian for an adapter with no faster way to it: jacobian_column for each known in
 * turn (v is written only once every column is known). */
static inline AdapterStatus jacobian_by_columns(Values *v, double t, double (*jacobian)[N_REALS],
                                                char message[ADAPTER_MESSAGE_SIZE])
{
    Values point = *v;
    AdapterStatus s;
    int k;
    for (k = 0; k < N_KNOWNS; k++)
        if ((s = jacobian_column(&point, t, k, jacobian, message)) != ADAPTER_OK) return s;
    *v = point;
    return ADAPTER_OK;
}

/* One row of a generated field table: `count` consecutive variables of one type from
 * value reference `vr`, and the field at `offset` in one of the model's structs that
 * holds them. A row with count 0 ends the table. */
typedef enum { FIELD_REAL, FIELD_INTEGER, FIELD_BOOLEAN } FieldType;

typedef struct {
    FieldType type;
    unsigned vr;
    size_t count;
    size_t offset;
} FieldMap;

/* Copies the variables of each row into the fields of the struct s. */
static inline void fields_load(void *s, const FieldMap *t, const Values *v)
{
    for (; t->count; t++) {
        char *field = (char *)s + t->offset;
        if (t->type == FIELD_REAL) memcpy(field, &v->r[t->vr], t->count * sizeof(double));
        else if (t->type == FIELD_INTEGER) memcpy(field, &v->i[t->vr], t->count * sizeof(int));
        else memcpy(field, &v->b[t->vr], t->count * sizeof(int));
    }
}

/* Copies the fields of the struct s into the Real variables r of each row. */
static inline void fields_store(double *r, const FieldMap *t, const void *s)
{
    for (; t->count; t++) memcpy(&r[t->vr], (const char *)s + t->offset, t->count * sizeof(double));
}

#endif
