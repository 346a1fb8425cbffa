/* adapter_evaluate (model_adapter.h) for a model evaluated as cable_eval is: one call
 * gives its outputs and, along a direction, their directional derivatives. The adapter
 * that includes this file defines first
 *   MODEL_PARAMS, MODEL_OUTPUTS  its parameter and output structs,
 *   MODEL_EVAL                   CableStatus MODEL_EVAL(const MODEL_PARAMS *, x, u, dx, du,
 *                                                       MODEL_OUTPUTS *y, MODEL_OUTPUTS *dy),
 *   MODEL_OUTPUT_FIELDS          the generated field table of its outputs,
 * and the static functions load_params(const Values *, MODEL_PARAMS *) and
 * outside_domain(CableStatus, const Values *, char *message), which says why a failed
 * evaluation is discarded. */

AdapterStatus adapter_evaluate(Values *v, double t, double *tangent, char message[ADAPTER_MESSAGE_SIZE])
{
    MODEL_PARAMS p;
    MODEL_OUTPUTS y, dy;
    CableStatus s;
    (void)t; /* the model's equations are autonomous */
    load_params(v, &p);
    if (tangent)
        s = MODEL_EVAL(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], &tangent[VR_STATES], &tangent[VR_INPUTS], &y, &dy);
    else
        s = MODEL_EVAL(&p, &v->r[VR_STATES], &v->r[VR_INPUTS], NULL, NULL, &y, NULL);
    if (s != CABLE_OK) return outside_domain(s, v, message);
    fields_store(v->r, MODEL_OUTPUT_FIELDS, &y);
    if (tangent) fields_store(tangent, MODEL_OUTPUT_FIELDS, &dy);
    return ADAPTER_OK;
}
