/* The three-dimensional cable model behind the generic FMI glue (model_adapter.h):
 * parameters in, outputs out, the towed equilibrium at initialization, and the capture of
 * targets in space, as the planar adapter (cable_adapter.c) does in its plane.
 *
 * The FMU's model is aircraft_cable3d.h's: the tow point on an aircraft's flight path
 * (V_a, psi_a, vh_a) flown by its controls (a_speed, turn_rate, a_climb). Every evaluation
 * maps the FMU's point into the cable's (cable3d.h's Cartesian tow point) by
 * aircraft_cartesian, evaluates the cable there, and adds the tow point's own derivatives
 * and outputs; a directional derivative's seed goes through the map's exact tangent
 * (aircraft_cartesian_tangent) into the cable's seed, whose tangents are then the FMU's.
 *
 * Which variable feeds which Cable3dParams field (the planar model's in its member
 * cable), and which AircraftCable3dOutputs field feeds which variable, come from the
 * generated aircraft_cable3d_tables.h. The parameters read here by name
 * (start_at_equilibrium, the targets and capture_radius) are settings of the adapter: the
 * cable's equations know nothing of targets. Their capture in space
 * (adapter_targets.inc) takes the tip's x, y and h, and an impulsive capture sets the
 * rates of both link angles, omega and omega_phi, to those cable3d_eval gives just after
 * it.
 *
 * No working values of the equations live on the stack (an importer may run the FMU on a
 * thread with a small one): cable3d_eval keeps its own per thread, and the Jacobian's
 * passes take theirs from the instance's workspace; the points of the map here are 2 kB
 * each. */
#include "model_adapter.h"
#include "aircraft_cable3d.h"
#include "aircraft_cable3d_tables.h"

/* The equations once more, over JACOBIAN_TANGENTS tangents (dual.h's count in this file):
 * Chain3, load_point3, chain3_eval and chain3_store for adapter_jacobian, whose passes
 * seed them with the map's tangents (aircraft_jacobian_pass), not with the cable's unit
 * seeds of cable3d_jacobian_pass, which defining CABLE3D_JACOBIAN_TANGENTS would compile
 * (see cable3d.h). Four a pass fill one AVX2 register (vector_clones.h); eight, the planar
 * adapter's count, made a Jacobian of 12 links about a tenth faster but this file twice
 * as slow to compile (15 s against 8 s, the longest step of every build). */
#define JACOBIAN_TANGENTS 4
#define DUAL_TANGENTS JACOBIAN_TANGENTS
#include "cable3d_equations.inc"

#include <stdio.h>
#include <string.h>

static void load_params(const Values *v, Cable3dParams *p)
{
    *p = (Cable3dParams){0};
    p->cable.n = TABLE_N;
    fields_load(p, AIRCRAFT_CABLE3D_PARAMETERS, v);
    p->cable.m_end += v->r[VR_m_captured]; /* the payloads captured so far ride on the tip */
}

/* A state and an input, or a seed of both: the FMU's, or the cable's (cable3d.h). */
typedef struct {
    double x[CABLE3D_MAX_NX];
    double u[CABLE3D_NU];
} Point;

/* The point (x, u) of n links, or the zero seed where x or u is NULL. */
static void point_of(int n, const double *x, const double *u, Point *a)
{
    memset(a, 0, sizeof *a);
    if (x) memcpy(a->x, x, CABLE3D_NX(n) * sizeof(double));
    if (u) memcpy(a->u, u, CABLE3D_NU * sizeof(double));
}

/* The cable's point of the FMU's point `at`: the tow point's flight path and controls
 * replaced by its Cartesian velocity and acceleration, every other entry as it is. A
 * non-finite entry of `at` leaves one in the cable's, which cable3d_eval refuses. */
static void cartesian_point(const Point *at, Point *cable)
{
    *cable = *at;
    aircraft_cartesian(&at->x[AIRCRAFT_CABLE3D_PATH], &at->u[AIRCRAFT_CABLE3D_CONTROLS],
                       &cable->x[CABLE3D_VX_A], &cable->u[CABLE3D_AX_A]);
}

/* The cable's seed of the FMU's seed `seed` at the FMU's point `at`, by the map's tangent. */
static void cartesian_seed(const Point *at, const Point *seed, Point *cable)
{
    *cable = *seed;
    aircraft_cartesian_tangent(&at->x[AIRCRAFT_CABLE3D_PATH], &at->u[AIRCRAFT_CABLE3D_CONTROLS],
                               &seed->x[AIRCRAFT_CABLE3D_PATH], &seed->u[AIRCRAFT_CABLE3D_CONTROLS],
                               &cable->x[CABLE3D_VX_A], &cable->u[CABLE3D_AX_A]);
}

/* The FMU's own outputs of y->cable, for values and tangents alike: its derivatives the
 * cable's with the flight path's rates (the controls of `fmu`, the FMU's point or seed)
 * for the tow point's accelerations, the tow point's ground velocity that of `cable` (the
 * cable's point or seed), and the bank angle or its tangent. The cable's position
 * derivatives are already the FMU's: its velocity is the map's. */
static void tow_point_outputs(int n, const Point *fmu, const Point *cable, double bank, AircraftCable3dOutputs *y)
{
    memcpy(y->xdot, y->cable.xdot, CABLE3D_NX(n) * sizeof(double));
    memcpy(&y->xdot[AIRCRAFT_CABLE3D_PATH], &fmu->u[AIRCRAFT_CABLE3D_CONTROLS], 3 * sizeof(double));
    y->vx_a = cable->x[CABLE3D_VX_A];
    y->vy_a = cable->x[CABLE3D_VY_A];
    y->bank = bank;
}

static double bank_of(const Cable3dParams *p, const Point *at)
{
    return aircraft_bank(at->x[AIRCRAFT_CABLE3D_V_A], at->u[AIRCRAFT_CABLE3D_TURN_RATE], p->cable.g);
}

static double bank_tangent(const Cable3dParams *p, const Point *at, const Point *seed)
{
    return aircraft_bank_tangent(at->x[AIRCRAFT_CABLE3D_V_A], at->u[AIRCRAFT_CABLE3D_TURN_RATE], p->cable.g,
                                 seed->x[AIRCRAFT_CABLE3D_V_A], seed->u[AIRCRAFT_CABLE3D_TURN_RATE]);
}

/* The model at the FMU's state x and input u, as cable3d_eval is the cable's: with dy
 * non-NULL, also the exact directional derivatives along (dx, du) (either NULL: zero). */
static CableStatus aircraft_cable3d_eval(const Cable3dParams *p, const double *x, const double *u,
                                         const double *dx, const double *du,
                                         AircraftCable3dOutputs *y, AircraftCable3dOutputs *dy)
{
    const int n = p->cable.n;
    Point at, cable, seed, cable_seed;
    CableStatus s;
    point_of(n, x, u, &at);
    cartesian_point(&at, &cable);
    if (dy) {
        point_of(n, dx, du, &seed);
        cartesian_seed(&at, &seed, &cable_seed);
    }
    s = cable3d_eval(p, cable.x, cable.u, dy ? cable_seed.x : NULL, dy ? cable_seed.u : NULL, &y->cable,
                     dy ? &dy->cable : NULL);
    if (s != CABLE_OK) return s;
    tow_point_outputs(n, &at, &cable, bank_of(p, &at), y);
    if (dy) tow_point_outputs(n, &seed, &cable_seed, bank_tangent(p, &at, &seed), dy);
    return CABLE_OK;
}

const char *adapter_parameters_problem(const Values *v)
{
    Cable3dParams p;
    load_params(v, &p);
    return cable3d_params_problem(&p);
}

/* The towed equilibrium is taken with every input 0: no reel acceleration, the aircraft
 * flying straight at constant speed and climb rate along psi_a. */
AdapterStatus adapter_initialize(Values *v, char message[ADAPTER_MESSAGE_SIZE])
{
    static const double at_rest[CABLE3D_NU] = {0.0, 0.0, 0.0, 0.0};
    Cable3dParams p;
    Point at, cable;
    const char *problem = adapter_parameters_problem(v);
    int iterations;
    double residual;
    load_params(v, &p);
    if (problem) {
        snprintf(message, ADAPTER_MESSAGE_SIZE, "%s", problem);
        return ADAPTER_ERROR;
    }
    if (!v->b[VR_start_at_equilibrium]) return ADAPTER_OK;
    point_of(TABLE_N, &v->r[VR_STATES], at_rest, &at);
    cartesian_point(&at, &cable);
    if (cable3d_equilibrium(&p, cable.x, cable.u, &iterations, &residual) != CABLE_OK) {
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "no towed equilibrium found (max |theta''|, |phi''| = %g rad/s^2 after %d Newton steps): "
                 "start theta and phi nearer to it", residual, iterations);
        return ADAPTER_ERROR;
    }
    memcpy(&v->r[VR_STATES + CABLE3D_THETA], &cable.x[CABLE3D_THETA], 2 * TABLE_N * sizeof(double));
    snprintf(message, ADAPTER_MESSAGE_SIZE,
             "towed equilibrium in %d Newton steps, max |theta''|, |phi''| = %g rad/s^2", iterations, residual);
    return ADAPTER_OK;
}

/* Every failure of cable3d_eval is a point outside the cable's domain. */
static AdapterStatus outside_domain(CableStatus s, const Values *v, char *message)
{
    const double l1 = v->r[VR_l1];
    if (s == CABLE_BAD_INPUT)
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model equations gave a non-finite result (l1 = %g m)", l1);
    else if (s == CABLE_SINGULAR)
        snprintf(message, ADAPTER_MESSAGE_SIZE,
                 "the mass matrix is not positive definite (l1 = %g m): a link lies along the cross-track axis "
                 "(|phi| = 90 degrees), the state has diverged or l1 is too small", l1);
    else
        snprintf(message, ADAPTER_MESSAGE_SIZE, "the model could not be evaluated (l1 = %g m)", l1);
    return ADAPTER_DISCARD;
}

#define MODEL_PARAMS Cable3dParams
#define MODEL_OUTPUTS AircraftCable3dOutputs
#define MODEL_EVAL aircraft_cable3d_eval
#define MODEL_OUTPUT_FIELDS AIRCRAFT_CABLE3D_OUTPUTS
#include "adapter_evaluate.inc"

size_t adapter_jacobian_workspace(void) { return sizeof(Chain3); }

/* The FMU's unit seed on `known` (the states, then the inputs; none past the last). */
static void unit_seed(int known, Point *seed)
{
    point_of(TABLE_N, NULL, NULL, seed);
    if (known < NX) seed->x[known] = 1.0;
    else if (known < N_KNOWNS) seed->u[known - NX] = 1.0;
}

/* The equations at the cable's point `cable` of the FMU's point `at`, as
 * cable3d_jacobian_pass's, with tangent i along the cable's seed of the FMU's unit seed
 * on known first + i: the seed aircraft_cable3d_eval gives the cable for it, so that the
 * passes are its directional derivatives bit for bit. */
VECTOR_CLONES static CableStatus aircraft_jacobian_pass(const Cable3dParams *p, const Point *at,
                                                        const Point *cable, int first, int again, Chain3 *chain)
{
    Point seed, cable_seed;
    int i, k;
    CableStatus status = load_point3(chain, TABLE_N, cable->x, cable->u);
    if (status != CABLE_OK) return status;
    chain->factored = again;
    for (i = 0; i < JACOBIAN_TANGENTS; i++) {
        unit_seed(first + i, &seed);
        cartesian_seed(at, &seed, &cable_seed);
        for (k = 0; k < NX; k++) chain->X[k].t[i] = cable_seed.x[k];
        for (k = 0; k < NU; k++) chain->U[k].t[i] = cable_seed.u[k];
    }
    return chain3_eval(p, chain);
}

/* Passes of JACOBIAN_TANGENTS columns. The knowns, 4n + 12, fill every pass of
 * four: no lone last column, which the planar adapter evaluates on its own. */
AdapterStatus adapter_jacobian(Values *v, double t, double (*jacobian)[N_REALS], void *workspace,
                               char message[ADAPTER_MESSAGE_SIZE])
{
    Chain3 *chain = (Chain3 *)workspace;
    Cable3dParams p;
    AircraftCable3dOutputs y;
    Point at, cable, seed, cable_seed;
    CableStatus s;
    int first, i;
    (void)t; /* the model's equations are autonomous */
    load_params(v, &p);
    point_of(TABLE_N, &v->r[VR_STATES], &v->r[VR_INPUTS], &at);
    cartesian_point(&at, &cable);
    for (first = 0; first < N_KNOWNS; first += JACOBIAN_TANGENTS) {
        s = aircraft_jacobian_pass(&p, &at, &cable, first, first > 0, chain);
        if (s != CABLE_OK) return outside_domain(s, v, message);
        for (i = 0; i < JACOBIAN_TANGENTS && first + i < N_KNOWNS; i++) {
            unit_seed(first + i, &seed);
            cartesian_seed(&at, &seed, &cable_seed);
            chain3_store(chain, i, &y.cable);
            tow_point_outputs(TABLE_N, &seed, &cable_seed, bank_tangent(&p, &at, &seed), &y);
            fields_store(jacobian[first + i], AIRCRAFT_CABLE3D_OUTPUTS, &y);
        }
    }
    chain3_store(chain, CHAIN3_VALUE, &y.cable);
    tow_point_outputs(TABLE_N, &at, &cable, bank_of(&p, &at), &y);
    fields_store(v->r, AIRCRAFT_CABLE3D_OUTPUTS, &y);
    return ADAPTER_OK;
}

/* The cable's outputs at the FMU's point in v. */
static CableStatus cable_at(const Cable3dParams *p, const Values *v, Cable3dOutputs *y)
{
    Point at, cable;
    point_of(TABLE_N, &v->r[VR_STATES], &v->r[VR_INPUTS], &at);
    cartesian_point(&at, &cable);
    return cable3d_eval(p, cable.x, cable.u, NULL, NULL, y, NULL);
}

#define TARGET_OUTPUTS Cable3dOutputs
#define TARGET_EVAL cable_at
#define TARGET_M_CAPTURE(p) (p).cable.m_capture
#define TARGET_AXES(AXIS) AXIS(x) AXIS(y) AXIS(h)
#define TARGET_RATES(RATE) RATE(CABLE3D_OMEGA, omega) RATE(CABLE3D_OMEGA_PHI, omega_phi)
#include "adapter_targets.inc"
