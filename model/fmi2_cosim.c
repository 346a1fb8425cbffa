/* FMI 2.0 Co-Simulation for any model behind the adapter contract (model_adapter.h), on
 * the shared glue (glue.h) and its embedded solver (glue_solver.c), which steps with
 * the model's events handled inside.
 *
 * fmi2SetRealInputDerivatives gives the first derivative each input is extrapolated
 * along over a communication step (canInterpolateInputs; 0 until given, and held until
 * given again). A step that cannot be completed stops at the last point reached:
 * fmi2DoStep returns fmi2Discard, fmi2GetRealStatus(fmi2LastSuccessfulTime) gives that
 * time, and a master may restore an earlier FMU state. */
#include "fmi2_front.h"

#include <math.h>

/* A Co-Simulation function's checks: the instance's interface, then its mode. */
static int cs_allowed(Instance *c, const char *function, int modes)
{
    return of_interface(c, function, INTERFACE_CS) && allowed(c, function, modes);
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint; /* the instance keeps no history to free */
    return (fmi2Status)cosimulation_step((Instance *)comp, "fmi2DoStep", currentCommunicationPoint,
                                         communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!of_interface(c, "fmi2CancelStep", INTERFACE_CS)) return fmi2Error;
    return (fmi2Status)fail(c, "fmi2CancelStep: no step is in progress: fmi2DoStep returns only when its step is done");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    fmi2Status status = fmi2OK;
    size_t k;
    if (!cs_allowed(c, "fmi2SetRealInputDerivatives", MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE))
        return fmi2Error;
    if (nvr > 0 && (!vr || !order || !value)) return (fmi2Status)fail(c, "fmi2SetRealInputDerivatives: null argument");
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= N_REALS || REAL_VARS[vr[k]].kind != KIND_INPUT)
            return (fmi2Status)fail(c, "fmi2SetRealInputDerivatives: value reference %u is not a Real input", (unsigned)vr[k]);
        if (order[k] < 1)
            return (fmi2Status)fail(c, "fmi2SetRealInputDerivatives: order %d of %s is not allowed: must be at least 1",
                        (int)order[k], REAL_VARS[vr[k]].name);
        if (!isfinite(value[k]))
            return (fmi2Status)fail(c, "fmi2SetRealInputDerivatives: the derivative of %s must be finite, not %g",
                        REAL_VARS[vr[k]].name, value[k]);
    }
    for (k = 0; k < nvr; k++) {
        if (order[k] == 1) {
            c->data.input_derivative[vr[k] - VR_INPUTS] = value[k];
            continue;
        }
        log_message(c, GLUE_WARNING, "logStatusWarning",
                    "fmi2SetRealInputDerivatives: the derivative of order %d of %s is ignored: only first "
                    "derivatives are used (the inputs are extrapolated linearly)", (int)order[k],
                    REAL_VARS[vr[k]].name);
        status = fmi2Warning;
    }
    return status;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    (void)vr, (void)order, (void)value;
    if (!cs_allowed(c, "fmi2GetRealOutputDerivatives",
                    MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR))
        return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)fail(c, "fmi2GetRealOutputDerivatives: this FMU provides no output derivatives "
                   "(maxOutputDerivativeOrder=\"0\")");
}

#define MODES_STATUS (MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED)

#define NOT_PROVIDED (-1) /* a status function that answers no kind */

/* What every status function checks, in this order: the mode, then (for one that
 * answers a kind) the value to write, then the kind asked, which must be `provided`.
 * fmi2OK: the caller writes the value. fmi2DoStep runs synchronously, so no kind but
 * those answered is available. */
static fmi2Status status_asked(Instance *c, const char *function, const void *value, int kind, int provided)
{
    if (!cs_allowed(c, function, MODES_STATUS)) return fmi2Error;
    if (provided != NOT_PROVIDED && !value) return (fmi2Status)fail(c, "%s: null argument", function);
    if (kind != provided)
        return (fmi2Status)discard(c, "%s: status kind %d is not available here (fmi2DoStep runs synchronously)", function,
                       kind);
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *c = (Instance *)comp;
    fmi2Status r = status_asked(c, "fmi2GetStatus", value, s, fmi2DoStepStatus);
    if (r == fmi2OK) *value = (fmi2Status)c->data.last_step_status;
    return r;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    fmi2Status r = status_asked(c, "fmi2GetRealStatus", value, s, fmi2LastSuccessfulTime);
    if (r == fmi2OK) *value = c->data.last_successful_time;
    return r;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    return status_asked((Instance *)comp, "fmi2GetIntegerStatus", value, s, NOT_PROVIDED);
}

/* The FMU never asks to end the simulation: fmi2Terminated is false. */
fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmi2Status r = status_asked((Instance *)comp, "fmi2GetBooleanStatus", value, s, fmi2Terminated);
    if (r == fmi2OK) *value = fmi2False;
    return r;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    return status_asked((Instance *)comp, "fmi2GetStringStatus", value, s, NOT_PROVIDED);
}
