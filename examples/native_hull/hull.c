/*
 * hull.c - a native FMI 2.0 co-simulation FMU of a 3-DOF surface-vessel hull, written as a THIRD-PARTY model.
 *
 * Why this file exists: vesselpf's own plant FMU (fmus/plant/) is a pythonfmu shell over the core package
 * (src/vesselpf/vessel.py, the single home of the project's equations). This file is a deliberately independent
 * implementation of the same CG-frame model, in C and with its own port names, units and conventions, so that the
 * tests can check that `vesselpf swap-hull` really works with somebody else's hull FMU (a test double, not a
 * second copy of the project's physics that anything else relies on).
 *
 * Model (paper: COG_eq:relVelMod): M nu' + C(nu) nu + D nu = tau,  eta' = R(psi) nu + V_c, with
 *   nu = (u, v, r) velocity relative to the water at the centre of gravity (CG), eta = (x, y, psi),
 *   C(nu) nu = ( -(m22 v + m23 r) r,  m11 u r,  (m22 v + m23 r) u - m11 u v ),
 *   tau = B (thrust, rudder angle) by default, or a generalized force [X, Y, N] when compiled with
 *   -DHULL_FORCE_INPUT. Classical RK4 with substeps no longer than `solver.max_step` inside each doStep.
 *
 * Conventions of this model (they differ from vesselpf's on purpose):
 *   - angles in DEGREES on every port: rudder.angle [deg], heading [deg], vel.yaw_rate [deg/s];
 *   - every port refers to a body-fixed REFERENCE POINT `ref_offset` metres ahead of the CG on the centre line:
 *     pos.x/pos.y are that point's position, vel.sway its sway velocity (v + ref_offset r), the force input's
 *     yaw moment force.N is taken about that point, and the initial state init.* is given at that point;
 *   - parameters (hull.M11 ... hull.B32) are the matrices at the CG, in SI units.
 *
 * Build: examples/native_hull/build_fmu.py writes hull_config.h (value references, start values) and
 * modelDescription.xml from one variable table, then compiles this file with gcc into binaries/linux64/<id>.so.
 * FMI headers: fmpy's copy (site-packages/fmpy/c-code/).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "hull_config.h" /* generated: MODEL_GUID, N_VARS, VR_* value references, START_VALUES */

#define DEG (3.14159265358979323846 / 180.0)

typedef enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEPPING, PHASE_TERMINATED, PHASE_ERROR } Phase;

typedef struct {
    double v[N_VARS];     /* every variable by value reference (inputs, outputs, parameters) */
    double s[6];          /* state at the CG: x, y, psi [rad], u, v, r [rad/s] */
    double time;
    Phase phase;
} ModelData;

typedef struct {
    ModelData d;
    char *name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging;
} Hull;

static void logf_(Hull *h, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!h->cb.logger) return;
    if (status == fmi2OK && !h->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    h->cb.logger(h->cb.componentEnvironment, h->name, status, category, "%s", buf);
}

/* ---------------------------------------------------------------------------------------------------------------
 * the hull model
 * ------------------------------------------------------------------------------------------------------------- */

/* generalized force about the CG from the held inputs */
static void force_at_cg(const double *p, double tau[3]) {
#ifdef HULL_FORCE_INPUT
    /* a moment about the reference point plus the sway force's lever arm gives the moment about the CG */
    tau[0] = p[VR_FORCE_X];
    tau[1] = p[VR_FORCE_Y];
    tau[2] = p[VR_FORCE_N] + p[VR_REF_OFFSET] * p[VR_FORCE_Y];
#else
    double delta = p[VR_RUDDER] * DEG;
    tau[0] = p[VR_B11] * p[VR_THRUST];
    tau[1] = p[VR_B22] * delta;
    tau[2] = p[VR_B32] * delta;
#endif
}

/* time derivative of the CG state s under held force tau and current */
static void rhs(const double *p, const double tau[3], const double s[6], double ds[6]) {
    double m11 = p[VR_M11], m22 = p[VR_M22], m23 = p[VR_M23], m32 = p[VR_M32], m33 = p[VR_M33];
    double psi = s[2], u = s[3], v = s[4], r = s[5];
    double c = cos(psi), sn = sin(psi);
    double rhs_u, rhs_v, rhs_r, det;
    /* inertial kinematics, current added in the inertial frame */
    ds[0] = c * u - sn * v + p[VR_CURRENT_VX];
    ds[1] = sn * u + c * v + p[VR_CURRENT_VY];
    ds[2] = r;
    /* tau - C(nu) nu - D nu */
    rhs_u = tau[0] + (m22 * v + m23 * r) * r - p[VR_D11] * u;
    rhs_v = tau[1] - m11 * u * r - p[VR_D22] * v - p[VR_D23] * r;
    rhs_r = tau[2] - ((m22 * v + m23 * r) * u - m11 * u * v) - p[VR_D32] * v - p[VR_D33] * r;
    /* M = [[m11,0,0],[0,m22,m23],[0,m32,m33]]: solve the 2x2 sway-yaw block by Cramer's rule */
    det = m22 * m33 - m23 * m32;
    ds[3] = rhs_u / m11;
    ds[4] = (m33 * rhs_v - m23 * rhs_r) / det;
    ds[5] = (m22 * rhs_r - m32 * rhs_v) / det;
}

static void rk4(const double *p, const double tau[3], double s[6], double h) {
    double k1[6], k2[6], k3[6], k4[6], t[6];
    int i;
    rhs(p, tau, s, k1);
    for (i = 0; i < 6; i++) t[i] = s[i] + 0.5 * h * k1[i];
    rhs(p, tau, t, k2);
    for (i = 0; i < 6; i++) t[i] = s[i] + 0.5 * h * k2[i];
    rhs(p, tau, t, k3);
    for (i = 0; i < 6; i++) t[i] = s[i] + h * k3[i];
    rhs(p, tau, t, k4);
    for (i = 0; i < 6; i++) s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* outputs: the motion of the reference point, angles in degrees */
static void update_outputs(ModelData *d) {
    double a = d->v[VR_REF_OFFSET];
    d->v[VR_POS_X] = d->s[0] + a * cos(d->s[2]);
    d->v[VR_POS_Y] = d->s[1] + a * sin(d->s[2]);
    d->v[VR_HEADING] = d->s[2] / DEG;
    d->v[VR_SURGE] = d->s[3];
    d->v[VR_SWAY] = d->s[4] + a * d->s[5];
    d->v[VR_YAW_RATE] = d->s[5] / DEG;
}

/* initial state: init.* are given at the reference point */
static void initial_state(ModelData *d) {
    double a = d->v[VR_REF_OFFSET], psi = d->v[VR_INIT_HEADING] * DEG, r = d->v[VR_INIT_YAW_RATE] * DEG;
    d->s[0] = d->v[VR_INIT_X] - a * cos(psi);
    d->s[1] = d->v[VR_INIT_Y] - a * sin(psi);
    d->s[2] = psi;
    d->s[3] = d->v[VR_INIT_SURGE];
    d->s[4] = d->v[VR_INIT_SWAY] - a * r;
    d->s[5] = r;
}

/* name of the first parameter that makes the model unusable, or NULL */
static const char *bad_parameter(const ModelData *d, char *why, size_t n) {
    static const struct { int vr; const char *name; } params[] = PARAMETER_TABLE;
    size_t i;
    for (i = 0; i < sizeof params / sizeof params[0]; i++) {
        if (!isfinite(d->v[params[i].vr])) {
            snprintf(why, n, "is not finite (%g)", d->v[params[i].vr]);
            return params[i].name;
        }
    }
    if (!(d->v[VR_M11] > 0)) { snprintf(why, n, "must be positive (%g)", d->v[VR_M11]); return "hull.M11"; }
    if (!(d->v[VR_M22] > 0 && d->v[VR_M33] > 0 &&
          d->v[VR_M22] * d->v[VR_M33] - d->v[VR_M23] * d->v[VR_M32] > 0)) {
        snprintf(why, n, "mass matrix sway-yaw block is not positive definite");
        return "hull.M22/hull.M23/hull.M32/hull.M33";
    }
    if (!(d->v[VR_MAX_STEP] > 0)) { snprintf(why, n, "must be positive (%g)", d->v[VR_MAX_STEP]); return "solver.max_step"; }
    return NULL;
}

/* ---------------------------------------------------------------------------------------------------------------
 * FMI 2.0 interface
 * ------------------------------------------------------------------------------------------------------------- */

static int is_input(fmi2ValueReference vr) {
    static const fmi2ValueReference inputs[] = INPUT_VRS;
    size_t i;
    for (i = 0; i < sizeof inputs / sizeof inputs[0]; i++)
        if (inputs[i] == vr) return 1;
    return 0;
}

static int is_parameter(fmi2ValueReference vr) {
    static const struct { int vr; const char *name; } params[] = PARAMETER_TABLE;
    size_t i;
    for (i = 0; i < sizeof params / sizeof params[0]; i++)
        if ((fmi2ValueReference)params[i].vr == vr) return 1;
    return 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((Hull *)c)->logging = loggingOn;
    return fmi2OK;
}

static void reset_data(ModelData *d) {
    static const double start[N_VARS] = START_VALUES;
    memcpy(d->v, start, sizeof start);
    memset(d->s, 0, sizeof d->s);
    d->time = 0.0;
    d->phase = PHASE_INSTANTIATED;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Hull *h;
    (void)resources; (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory) return NULL;
    if (type != fmi2CoSimulation) {
        if (cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "error",
                                   "%s supports co-simulation only", MODEL_IDENTIFIER_STRING);
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        if (cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "error",
                                   "GUID %s does not match this binary (%s)", guid ? guid : "(null)", MODEL_GUID);
        return NULL;
    }
    h = (Hull *)cb->allocateMemory(1, sizeof(Hull));
    if (!h) return NULL;
    h->cb = *cb;
    h->logging = loggingOn;
    h->name = (char *)cb->allocateMemory(strlen(name ? name : "hull") + 1, 1);
    strcpy(h->name, name ? name : "hull");
    reset_data(&h->d);
    return h;
}

void fmi2FreeInstance(fmi2Component c) {
    Hull *h = (Hull *)c;
    if (!h) return;
    h->cb.freeMemory(h->name);
    h->cb.freeMemory(h);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Hull *)c)->d.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Hull *)c)->d.phase = PHASE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Hull *h = (Hull *)c;
    char why[256];
    const char *bad = bad_parameter(&h->d, why, sizeof why);
    if (bad) {
        logf_(h, fmi2Error, "error", "parameter %s %s", bad, why);
        h->d.phase = PHASE_ERROR;
        return fmi2Error;
    }
    initial_state(&h->d);
    update_outputs(&h->d);
    h->d.phase = PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { ((Hull *)c)->d.phase = PHASE_TERMINATED; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) { reset_data(&((Hull *)c)->d); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Hull *h = (Hull *)c;
    size_t i;
    /* Initialization Mode: the outputs (InitialUnknowns) follow from the parameters set so far, so an importer
     * that passes values on before fmi2ExitInitializationMode (libcosim does) sees the initial pose */
    if (h->d.phase == PHASE_INIT) {
        initial_state(&h->d);
        update_outputs(&h->d);
    }
    for (i = 0; i < n; i++) {
        if (vr[i] >= N_VARS) { logf_(h, fmi2Error, "error", "fmi2GetReal: no variable with value reference %u", vr[i]); return fmi2Error; }
        value[i] = h->d.v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Hull *h = (Hull *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || !(is_input(vr[i]) || is_parameter(vr[i]))) {
            logf_(h, fmi2Error, "error", "fmi2SetReal: value reference %u is not an input or parameter", vr[i]);
            return fmi2Error;
        }
        if (is_parameter(vr[i]) && h->d.phase == PHASE_STEPPING) {
            logf_(h, fmi2Error, "error", "fmi2SetReal: parameter %u is fixed after initialization", vr[i]);
            return fmi2Error;
        }
        h->d.v[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    (void)vr; (void)value;
    if (n) { logf_((Hull *)c, fmi2Error, "error", "this model has no Integer variables"); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (n) { logf_((Hull *)c, fmi2Error, "error", "this model has no Boolean variables"); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)vr; (void)value;
    if (n) { logf_((Hull *)c, fmi2Error, "error", "this model has no String variables"); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    (void)vr; (void)value;
    if (n) { logf_((Hull *)c, fmi2Error, "error", "this model has no Integer variables"); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (n) { logf_((Hull *)c, fmi2Error, "error", "this model has no Boolean variables"); return fmi2Error; }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)vr; (void)value;
    if (n) { logf_((Hull *)c, fmi2Error, "error", "this model has no String variables"); return fmi2Error; }
    return fmi2OK;
}

/* FMU state: a copy of ModelData */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Hull *h = (Hull *)c;
    if (!*state) *state = h->cb.allocateMemory(1, sizeof(ModelData));
    if (!*state) return fmi2Error;
    memcpy(*state, &h->d, sizeof(ModelData));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (!state) return fmi2Error;
    memcpy(&((Hull *)c)->d, state, sizeof(ModelData));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (state && *state) { ((Hull *)c)->cb.freeMemory(*state); *state = NULL; }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(ModelData);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte data[], size_t size) {
    (void)c;
    if (size < sizeof(ModelData)) return fmi2Error;
    memcpy(data, state, sizeof(ModelData));
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte data[], size_t size, fmi2FMUstate *state) {
    if (size != sizeof(ModelData)) {
        logf_((Hull *)c, fmi2Error, "error", "serialized state has %zu bytes, expected %zu", size, sizeof(ModelData));
        return fmi2Error;
    }
    if (!*state) *state = ((Hull *)c)->cb.allocateMemory(1, sizeof(ModelData));
    if (!*state) return fmi2Error;
    memcpy(*state, data, sizeof(ModelData));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    logf_((Hull *)c, fmi2Error, "error", "directional derivatives are not provided");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    logf_((Hull *)c, fmi2Error, "error", "input derivatives are not supported (canInterpolateInputs=false)");
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    logf_((Hull *)c, fmi2Error, "error", "output derivatives are not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real dt, fmi2Boolean noSetPrior) {
    Hull *h = (Hull *)c;
    static const fmi2ValueReference inputs[] = INPUT_VRS;
    static const char *input_names[] = INPUT_NAMES;
    double tau[3], s[6];
    int n, i;
    (void)noSetPrior;
    if (h->d.phase != PHASE_STEPPING) {
        logf_(h, fmi2Error, "error", "fmi2DoStep at t = %g s called outside step mode", t);
        return fmi2Error;
    }
    if (!(dt > 0)) { logf_(h, fmi2Error, "error", "fmi2DoStep at t = %g s: step size %g is not positive", t, dt); return fmi2Error; }
    for (i = 0; i < (int)(sizeof inputs / sizeof inputs[0]); i++) {
        if (!isfinite(h->d.v[inputs[i]])) {
            logf_(h, fmi2Error, "error", "fmi2DoStep at t = %g s: input %s = %g is not finite; state unchanged",
                  t, input_names[i], h->d.v[inputs[i]]);
            return fmi2Discard;
        }
    }
    n = (int)ceil(dt / h->d.v[VR_MAX_STEP] - 1e-9);
    if (n < 1) n = 1;
    force_at_cg(h->d.v, tau);
    memcpy(s, h->d.s, sizeof s);
    for (i = 0; i < n; i++) rk4(h->d.v, tau, s, dt / n);
    for (i = 0; i < 6; i++) {
        if (!isfinite(s[i])) {
            logf_(h, fmi2Error, "error", "fmi2DoStep at t = %g s: the state diverged; state unchanged", t);
            return fmi2Discard;
        }
    }
    memcpy(h->d.s, s, sizeof s);
    h->d.time = t + dt;
    update_outputs(&h->d);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c; (void)s; *value = fmi2OK; return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s == fmi2LastSuccessfulTime) { *value = ((Hull *)c)->d.time; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    (void)c; return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value; return fmi2Discard;
}
