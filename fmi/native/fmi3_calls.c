/* Any FMI 3.0 Model-Exchange instance behind the FMI 2.0 calls the runtime and its
 * compiled callers make (fmi2 signatures, fmi2 names less their prefix): an fmi2Component
 * is a Calls, which holds the instance and its fmi3 functions. Value references are FMI
 * 2.0's, one per scalar counted per type in modelDescription order (an array's elements
 * in turn); each names its FMI 3.0 variable and element (ScalarRef). An element of an
 * array is set by getting the array, changing it and setting it back. */
#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#include <stdlib.h>
#include <string.h>

typedef struct {
    fmi3ValueReference vr; /* of the FMI 3.0 variable */
    unsigned element;      /* 0-based, in the variable */
    unsigned size;         /* of the variable */
} ScalarRef;

typedef struct {
    fmi3Instance instance;
    fmi3ResetTYPE *reset;
    fmi3EnterInitializationModeTYPE *enter_initialization_mode;
    fmi3ExitInitializationModeTYPE *exit_initialization_mode;
    fmi3UpdateDiscreteStatesTYPE *update_discrete_states;
    fmi3EnterContinuousTimeModeTYPE *enter_continuous;
    fmi3EnterEventModeTYPE *enter_event;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetInt32TYPE *get_int32;
    fmi3SetInt32TYPE *set_int32;
    fmi3GetBooleanTYPE *get_boolean;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3SetTimeTYPE *set_time;
    fmi3SetContinuousStatesTYPE *set_states;
    fmi3GetContinuousStatesTYPE *get_states;
    fmi3GetContinuousStateDerivativesTYPE *get_derivatives;
    fmi3GetEventIndicatorsTYPE *get_event_indicators;
    fmi3GetDirectionalDerivativeTYPE *directional;
    const ScalarRef *reals, *integers, *booleans; /* by FMI 2.0 value reference */
    size_t n_reals, n_integers, n_booleans;
    double *buffer; /* room for every Real scalar, four times over: the arrays a call moves */
    int tolerance_defined;
    double tolerance, start_time;
} Calls;

static fmi2Status bad(size_t vr, size_t count) { return vr < count ? fmi2OK : fmi2Error; }

fmi2Status Reset(Calls *c) { return (fmi2Status)c->reset(c->instance); }

/* FMI 3.0 takes the experiment when initialization begins. */
fmi2Status SetupExperiment(Calls *c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined, (void)stopTime;
    c->tolerance_defined = toleranceDefined;
    c->tolerance = tolerance;
    c->start_time = startTime;
    return fmi2OK;
}

fmi2Status EnterInitializationMode(Calls *c)
{
    return (fmi2Status)c->enter_initialization_mode(c->instance, c->tolerance_defined != 0, c->tolerance, c->start_time,
                                               false, 0.0);
}

fmi2Status ExitInitializationMode(Calls *c) { return (fmi2Status)c->exit_initialization_mode(c->instance); }

fmi2Status NewDiscreteStates(Calls *c, fmi2EventInfo *info)
{
    fmi3Boolean again = false, terminate = false, nominals = false, values = false, timed = false;
    fmi3Float64 next = 0.0;
    fmi3Status s = c->update_discrete_states(c->instance, &again, &terminate, &nominals, &values, &timed, &next);
    info->newDiscreteStatesNeeded = again;
    info->terminateSimulation = terminate;
    info->nominalsOfContinuousStatesChanged = nominals;
    info->valuesOfContinuousStatesChanged = values;
    info->nextEventTimeDefined = timed;
    info->nextEventTime = next;
    return (fmi2Status)s;
}

fmi2Status EnterContinuousTimeMode(Calls *c) { return (fmi2Status)c->enter_continuous(c->instance); }
fmi2Status EnterEventMode(Calls *c) { return (fmi2Status)c->enter_event(c->instance); }
fmi2Status GetFMUstate(Calls *c, fmi2FMUstate *state) { return (fmi2Status)c->get_state(c->instance, state); }
fmi2Status SetFMUstate(Calls *c, fmi2FMUstate state) { return (fmi2Status)c->set_state(c->instance, state); }
fmi2Status FreeFMUstate(Calls *c, fmi2FMUstate *state) { return (fmi2Status)c->free_state(c->instance, state); }
fmi2Status SetTime(Calls *c, fmi2Real t) { return (fmi2Status)c->set_time(c->instance, t); }

/* An fmi2 call on an array of Reals, passed through to its fmi3 twin c->member. */
#define REALS_CALL(name, member, Real)                                                                      \
    fmi2Status name(Calls *c, Real v[], size_t n) { return (fmi2Status)c->member(c->instance, v, n); }

REALS_CALL(SetContinuousStates, set_states, const fmi2Real)
REALS_CALL(GetContinuousStates, get_states, fmi2Real)
REALS_CALL(GetDerivatives, get_derivatives, fmi2Real)
REALS_CALL(GetEventIndicators, get_event_indicators, fmi2Real)

/* Moves the k-th scalar of a get or set call between its values and its FMI 3.0 variable r. */
typedef fmi3Status Move(Calls *c, const ScalarRef *r, void *values, size_t k);

/* A get or set call of one type: each value reference checked (against the count of refs),
 * its scalar moved; the first error returned. */
static fmi2Status each_scalar(Calls *c, const ScalarRef *refs, size_t count, const fmi2ValueReference vr[],
                              size_t nvr, Move *move, void *values)
{
    size_t k;
    for (k = 0; k < nvr; k++) {
        fmi3Status s;
        if (bad(vr[k], count)) return fmi2Error;
        if ((s = move(c, &refs[vr[k]], values, k)) > fmi3Warning) return (fmi2Status)s;
    }
    return fmi2OK;
}

/* fmi2Get<Type> and fmi2Set<Type> (their names less the prefix) on the fmi3 calls of type T3,
 * c->get_<name> and c->set_<name>: a scalar is read from its whole variable, or set by getting
 * the variable (an array), changing the element and setting the variable back. */
#define SCALAR_CALLS(Type, T3, name, refs, count)                                                         \
    static fmi3Status get_##name##_scalar(Calls *c, const ScalarRef *r, void *values, size_t k)         \
    {                                                                                                     \
        T3 *buffer = (T3 *)c->buffer;                                                                     \
        fmi3Status s = c->get_##name(c->instance, &r->vr, 1, buffer, r->size);                            \
        if (s <= fmi3Warning) ((fmi2##Type *)values)[k] = buffer[r->element];                             \
        return s;                                                                                         \
    }                                                                                                     \
                                                                                                          \
    static fmi3Status set_##name##_scalar(Calls *c, const ScalarRef *r, void *values, size_t k)         \
    {                                                                                                     \
        T3 *buffer = (T3 *)c->buffer;                                                                     \
        fmi3Status s = r->size > 1 ? c->get_##name(c->instance, &r->vr, 1, buffer, r->size) : fmi3OK;     \
        if (s > fmi3Warning) return s;                                                                    \
        buffer[r->element] = (T3)((const fmi2##Type *)values)[k];                                         \
        return c->set_##name(c->instance, &r->vr, 1, buffer, r->size);                                    \
    }                                                                                                     \
                                                                                                          \
    fmi2Status Get##Type(Calls *c, const fmi2ValueReference vr[], size_t nvr, fmi2##Type value[])         \
    {                                                                                                     \
        return each_scalar(c, c->refs, c->count, vr, nvr, get_##name##_scalar, value);                    \
    }                                                                                                     \
                                                                                                          \
    fmi2Status Set##Type(Calls *c, const fmi2ValueReference vr[], size_t nvr, const fmi2##Type value[])   \
    {                                                                                                     \
        return each_scalar(c, c->refs, c->count, vr, nvr, set_##name##_scalar, (void *)value);            \
    }

SCALAR_CALLS(Real, fmi3Float64, float64, reals, n_reals)
SCALAR_CALLS(Integer, fmi3Int32, int32, integers, n_integers)
SCALAR_CALLS(Boolean, fmi3Boolean, boolean, booleans, n_booleans) /* the cast to bool: any nonzero is true */

/* The distinct FMI 3.0 variables of the scalars asked, in order of first appearance, into
 * vrs (n of them); the offset of each scalar in their elements laid end to end into at.
 * Returns the elements' count. */
static size_t variables_of(const Calls *c, const fmi2ValueReference vr[], size_t nvr, fmi3ValueReference *vrs,
                           size_t *n, size_t *at)
{
    size_t k, j, total = 0, *start = (size_t *)(c->buffer + 3 * c->n_reals);
    *n = 0;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r = &c->reals[vr[k]];
        for (j = 0; j < *n && vrs[j] != r->vr; j++) continue;
        if (j == *n) {
            vrs[*n] = r->vr;
            start[(*n)++] = total;
            total += r->size;
        }
        at[k] = start[j] + r->element;
    }
    return total;
}

/* The directional derivative of the unknowns along the seed on the knowns, through whole
 * variables: the seed 0 on the elements not asked, the sensitivities of those dropped. */
fmi2Status GetDirectionalDerivative(Calls *c, const fmi2ValueReference unknown[], size_t nUnknown,
                                    const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[],
                                    fmi2Real dvUnknown[])
{
    fmi3ValueReference *known_vrs, *unknown_vrs;
    size_t *known_at, *unknown_at, n_known, n_unknown, nk, nu, k;
    double *seed = c->buffer, *sensitivity = c->buffer + c->n_reals;
    fmi3Status s = fmi3Error;
    for (k = 0; k < nKnown; k++)
        if (bad(known[k], c->n_reals)) return fmi2Error;
    for (k = 0; k < nUnknown; k++)
        if (bad(unknown[k], c->n_reals)) return fmi2Error;
    known_vrs = (fmi3ValueReference *)calloc(nKnown + 1, sizeof *known_vrs);
    unknown_vrs = (fmi3ValueReference *)calloc(nUnknown + 1, sizeof *unknown_vrs);
    known_at = (size_t *)calloc(nKnown + 1, sizeof *known_at);
    unknown_at = (size_t *)calloc(nUnknown + 1, sizeof *unknown_at);
    if (known_vrs && unknown_vrs && known_at && unknown_at) {
        nk = variables_of(c, known, nKnown, known_vrs, &n_known, known_at);
        nu = variables_of(c, unknown, nUnknown, unknown_vrs, &n_unknown, unknown_at);
        memset(seed, 0, nk * sizeof *seed);
        for (k = 0; k < nKnown; k++) seed[known_at[k]] += dvKnown[k];
        s = c->directional(c->instance, unknown_vrs, n_unknown, known_vrs, n_known, seed, nk, sensitivity, nu);
        if (s <= fmi3Warning)
            for (k = 0; k < nUnknown; k++) dvUnknown[k] = sensitivity[unknown_at[k]];
    }
    free(known_vrs);
    free(unknown_vrs);
    free(known_at);
    free(unknown_at);
    return (fmi2Status)s;
}
