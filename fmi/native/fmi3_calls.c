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
    fmi3EnterInitializationModeTYPE *enter_initialization;
    fmi3ExitInitializationModeTYPE *exit_initialization;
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
    return (fmi2Status)c->enter_initialization(c->instance, c->tolerance_defined != 0, c->tolerance, c->start_time,
                                               false, 0.0);
}

fmi2Status ExitInitializationMode(Calls *c) { return (fmi2Status)c->exit_initialization(c->instance); }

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

fmi2Status SetContinuousStates(Calls *c, const fmi2Real x[], size_t nx)
{
    return (fmi2Status)c->set_states(c->instance, x, nx);
}

fmi2Status GetContinuousStates(Calls *c, fmi2Real x[], size_t nx)
{
    return (fmi2Status)c->get_states(c->instance, x, nx);
}

fmi2Status GetDerivatives(Calls *c, fmi2Real dx[], size_t nx)
{
    return (fmi2Status)c->get_derivatives(c->instance, dx, nx);
}

fmi2Status GetEventIndicators(Calls *c, fmi2Real z[], size_t nz)
{
    return (fmi2Status)c->get_event_indicators(c->instance, z, nz);
}

fmi2Status GetReal(Calls *c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t k;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r;
        fmi3Status s;
        if (bad(vr[k], c->n_reals)) return fmi2Error;
        r = &c->reals[vr[k]];
        s = c->get_float64(c->instance, &r->vr, 1, c->buffer, r->size);
        if (s > fmi3Warning) return (fmi2Status)s;
        value[k] = c->buffer[r->element];
    }
    return fmi2OK;
}

fmi2Status SetReal(Calls *c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t k;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r;
        fmi3Status s;
        if (bad(vr[k], c->n_reals)) return fmi2Error;
        r = &c->reals[vr[k]];
        if (r->size > 1 && (s = c->get_float64(c->instance, &r->vr, 1, c->buffer, r->size)) > fmi3Warning)
            return (fmi2Status)s;
        c->buffer[r->element] = value[k];
        if ((s = c->set_float64(c->instance, &r->vr, 1, c->buffer, r->size)) > fmi3Warning) return (fmi2Status)s;
    }
    return fmi2OK;
}

fmi2Status GetInteger(Calls *c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    fmi3Int32 *buffer = (fmi3Int32 *)c->buffer;
    size_t k;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r;
        fmi3Status s;
        if (bad(vr[k], c->n_integers)) return fmi2Error;
        r = &c->integers[vr[k]];
        if ((s = c->get_int32(c->instance, &r->vr, 1, buffer, r->size)) > fmi3Warning) return (fmi2Status)s;
        value[k] = buffer[r->element];
    }
    return fmi2OK;
}

fmi2Status SetInteger(Calls *c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    fmi3Int32 *buffer = (fmi3Int32 *)c->buffer;
    size_t k;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r;
        fmi3Status s;
        if (bad(vr[k], c->n_integers)) return fmi2Error;
        r = &c->integers[vr[k]];
        if (r->size > 1 && (s = c->get_int32(c->instance, &r->vr, 1, buffer, r->size)) > fmi3Warning)
            return (fmi2Status)s;
        buffer[r->element] = value[k];
        if ((s = c->set_int32(c->instance, &r->vr, 1, buffer, r->size)) > fmi3Warning) return (fmi2Status)s;
    }
    return fmi2OK;
}

fmi2Status GetBoolean(Calls *c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    fmi3Boolean *buffer = (fmi3Boolean *)c->buffer;
    size_t k;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r;
        fmi3Status s;
        if (bad(vr[k], c->n_booleans)) return fmi2Error;
        r = &c->booleans[vr[k]];
        if ((s = c->get_boolean(c->instance, &r->vr, 1, buffer, r->size)) > fmi3Warning) return (fmi2Status)s;
        value[k] = buffer[r->element];
    }
    return fmi2OK;
}

fmi2Status SetBoolean(Calls *c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    fmi3Boolean *buffer = (fmi3Boolean *)c->buffer;
    size_t k;
    for (k = 0; k < nvr; k++) {
        const ScalarRef *r;
        fmi3Status s;
        if (bad(vr[k], c->n_booleans)) return fmi2Error;
        r = &c->booleans[vr[k]];
        if (r->size > 1 && (s = c->get_boolean(c->instance, &r->vr, 1, buffer, r->size)) > fmi3Warning)
            return (fmi2Status)s;
        buffer[r->element] = value[k] != 0;
        if ((s = c->set_boolean(c->instance, &r->vr, 1, buffer, r->size)) > fmi3Warning) return (fmi2Status)s;
    }
    return fmi2OK;
}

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
