/* df_fmu.c - the co-simulation core of a Dualflow FMU (df_fmu.h, docs/fmu.md): the
 * HAL over the FMU's variables, the ticks of a step, the variables' values. */
#include "df_fmu.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---------------------------------------------------------------- the HAL */

double df_hal_read_position(df_hal *hal, int channel)
{
    return channel >= 0 && channel < DFM_NCHANNELS ? hal->pos[channel] : 0.0;
}

int df_hal_position_status(df_hal *hal, int channel)
{
    return channel >= 0 && channel < DFM_NCHANNELS ? hal->pos_status[channel] : -1;
}

int df_hal_read_touch(df_hal *hal, int channel, bool *left, bool *right)
{
    if (channel < 0 || channel >= DFM_NCHANNELS) {
        return -1;
    }
    *left = hal->left[channel];
    *right = hal->right[channel];
    return 0;
}

int df_hal_actuator_status(df_hal *hal, int channel)
{
    return channel >= 0 && channel < DFM_NCHANNELS ? hal->act_status[channel] : -1;
}

int df_hal_write_actuator(df_hal *hal, int channel, double u)
{
    if (channel < 0 || channel >= DFM_NCHANNELS || u != u) {
        return -1;
    }
    hal->u[channel] = u;
    return 0;
}

df_hal *df_hal_open(const char *arg, char *err, int errlen)
{
    (void)arg;
    (void)snprintf(err, (size_t)errlen, "an FMU's HAL is its instance's variables");
    return NULL;
}

void df_hal_tick_end(df_hal *hal)
{
    (void)hal;
}

/* ---------------------------------------------------------------- the instance */

void df_fmu_reset(df_fmu *F)
{
    unsigned i;
    memset(&F->hal, 0, sizeof F->hal);
    for (i = 0; i < DFM_NVARS; i++) {
        const dfm_var *v = &DFM_VARS[i];
        switch (v->role) {
        case DFM_POS:
            F->hal.pos[v->channel] = v->start;
            break;
        case DFM_POS_STATUS:
            F->hal.pos_status[v->channel] = (int)v->start;
            break;
        case DFM_ACT_STATUS:
            F->hal.act_status[v->channel] = (int)v->start;
            break;
        case DFM_TOUCH_LEFT:
            F->hal.left[v->channel] = v->start != 0.0;
            break;
        case DFM_TOUCH_RIGHT:
            F->hal.right[v->channel] = v->start != 0.0;
            break;
        default:
            break;
        }
    }
    df_program_bind(&F->P, &F->st);
    df_rt_init(&F->P);
    /* the safe stop lasts as long as the co-simulation: the master decides the end */
    df_rt_set_hold(&F->P, DF_NEVER);
    df_rt_start(&F->P);
    F->k = 0;
    F->started = 0;
    F->warned = 0;
    F->msg[0] = '\0';
}

int df_fmu_start(df_fmu *F)
{
    if (F->started) {
        return 0;
    }
    if (df_rt_actuators_init(&F->P, &F->hal) < 0) {
        (void)snprintf(F->msg, sizeof F->msg, "an initial command is not a number");
        return -1;
    }
    F->started = 1;
    return 0;
}

int df_fmu_finished(const df_fmu *F)
{
    return F->P.finished;
}

static const char *error_code(int64_t site)
{
    return site >= 0 && site < DF_PROGRAM.nerrors ? DF_PROGRAM.errors[site].code : "";
}

static const char *error_element(int64_t site)
{
    return site >= 0 && site < DF_PROGRAM.nerrors ? DF_PROGRAM.errors[site].element : "";
}

int df_fmu_step(df_fmu *F, double h)
{
    const double tick = DF_PROGRAM.tick;
    double n = floor(h / tick + 0.5);
    int64_t i, ticks;
    if (!(h > 0.0) || n < 1.0 || n > 1e12 || fabs(n * tick - h) > 1e-9 * tick) {
        (void)snprintf(F->msg, sizeof F->msg,
                       "the communication step %.17g s is not a whole number of ticks of %.17g s", h, tick);
        return -1;
    }
    if (df_fmu_start(F) < 0) {
        return -1;
    }
    ticks = (int64_t)n;
    for (i = 0; i < ticks && !F->P.finished; i++) {
        int rc = df_rt_tick(&F->P, &F->hal, F->k, 0);
        if (rc < 0) {
            (void)snprintf(F->msg, sizeof F->msg, "internal error %d of the runtime at tick %lld",
                           F->P.internal, (long long)F->k);
            return -1;
        }
        F->k++;
    }
    if (F->P.halt != DF_NEVER && !F->warned) {
        df_outcome o;
        df_rt_outcome(&F->P, &o);
        F->warned = 1;
        if (o.has_error) {
            (void)snprintf(F->msg, sizeof F->msg,
                           "%s: error %s raised by %s at tick %lld: safe state, every command 0",
                           DF_PROGRAM.name, error_code(o.error.site), error_element(o.error.site),
                           (long long)o.error.tick);
        } else {
            (void)snprintf(F->msg, sizeof F->msg, "%s: the program ended with an error (%s): safe state",
                           DF_PROGRAM.name, o.code != NULL ? o.code : "terminal");
        }
        return 1;
    }
    return 0;
}

/* ---------------------------------------------------------------- variables */

static const dfm_var *var(df_fmu *F, unsigned vr, int type)
{
    if (vr >= DFM_NVARS || DFM_VARS[vr].type != type) {
        (void)snprintf(F->msg, sizeof F->msg, "no variable of this type has value reference %u", vr);
        return NULL;
    }
    return &DFM_VARS[vr];
}

static int outcome_event(const df_fmu *F, int64_t *site)
{
    df_outcome o;
    df_rt_outcome(&F->P, &o);
    *site = o.has_error ? o.error.site : -1;
    if (F->P.halt != DF_NEVER) {
        return 2;
    }
    if (F->P.has_end) {
        /* done once the devices have finished too (their bodies run after the flow) */
        return !o.done ? 2 : F->P.finished ? 1 : 0;
    }
    return 0;
}

int df_fmu_get_real(df_fmu *F, unsigned vr, double *v)
{
    const dfm_var *d = var(F, vr, DFM_T_REAL);
    if (d == NULL) {
        return -1;
    }
    switch (d->role) {
    case DFM_POS:
        *v = F->hal.pos[d->channel];
        return 0;
    case DFM_COMMAND:
        *v = F->hal.u[d->channel];
        return 0;
    case DFM_PARAM:
        *v = d->channel >= 0 ? F->st.r[d->channel] : d->start;
        return 0;
    default:
        *v = 0.0;
        return 0;
    }
}

int df_fmu_get_int(df_fmu *F, unsigned vr, int32_t *v)
{
    const dfm_var *d = var(F, vr, DFM_T_INT);
    int64_t site = -1;
    if (d == NULL) {
        return -1;
    }
    switch (d->role) {
    case DFM_POS_STATUS:
        *v = F->hal.pos_status[d->channel];
        return 0;
    case DFM_ACT_STATUS:
        *v = F->hal.act_status[d->channel];
        return 0;
    case DFM_EVENT:
        *v = outcome_event(F, &site);
        return 0;
    case DFM_ERROR:
        (void)outcome_event(F, &site);
        *v = (int32_t)(site + 1);
        return 0;
    case DFM_TICKS:
        *v = F->k > INT32_MAX ? INT32_MAX : (int32_t)F->k;
        return 0;
    case DFM_PARAM:
        *v = d->channel >= 0 ? F->st.i[d->channel] : (int32_t)d->start;
        return 0;
    default:
        *v = 0;
        return 0;
    }
}

int df_fmu_get_bool(df_fmu *F, unsigned vr, bool *v)
{
    const dfm_var *d = var(F, vr, DFM_T_BOOL);
    if (d == NULL) {
        return -1;
    }
    *v = d->role == DFM_TOUCH_LEFT ? F->hal.left[d->channel]
         : d->role == DFM_TOUCH_RIGHT ? F->hal.right[d->channel]
                                      : d->start != 0.0;
    return 0;
}

int df_fmu_get_string(df_fmu *F, unsigned vr, const char **v)
{
    const dfm_var *d = var(F, vr, DFM_T_STRING);
    int64_t site = -1;
    if (d == NULL) {
        return -1;
    }
    (void)outcome_event(F, &site);
    *v = d->role == DFM_ERROR_CODE ? error_code(site) : error_element(site);
    return 0;
}

static int folded(df_fmu *F, const dfm_var *d, double v)
{
    if (v == d->start) {
        return 0;
    }
    (void)snprintf(F->msg, sizeof F->msg,
                   "%s is folded into the generated code (%.17g): build the FMU again with "
                   "--attr to change it (docs/fmu.md)",
                   d->name, d->start);
    return -1;
}

static int not_input(df_fmu *F, const dfm_var *d)
{
    (void)snprintf(F->msg, sizeof F->msg, "%s is not an input", d->name);
    return -1;
}

int df_fmu_set_real(df_fmu *F, unsigned vr, double v)
{
    const dfm_var *d = var(F, vr, DFM_T_REAL);
    if (d == NULL) {
        return -1;
    }
    if (d->role == DFM_POS) {
        F->hal.pos[d->channel] = v;
        return 0;
    }
    if (d->role == DFM_PARAM && d->channel >= 0) {
        if (v != v) {
            (void)snprintf(F->msg, sizeof F->msg, "%s cannot be NaN", d->name);
            return -1;
        }
        F->st.r[d->channel] = v; /* read by the program's step from its state */
        return 0;
    }
    return d->role == DFM_PARAM ? folded(F, d, v) : not_input(F, d);
}

int df_fmu_set_int(df_fmu *F, unsigned vr, int32_t v)
{
    const dfm_var *d = var(F, vr, DFM_T_INT);
    if (d == NULL) {
        return -1;
    }
    if (d->role == DFM_POS_STATUS) {
        F->hal.pos_status[d->channel] = (int)v;
        return 0;
    }
    if (d->role == DFM_ACT_STATUS) {
        F->hal.act_status[d->channel] = (int)v;
        return 0;
    }
    if (d->role == DFM_PARAM && d->channel >= 0) {
        F->st.i[d->channel] = v;
        return 0;
    }
    return d->role == DFM_PARAM ? folded(F, d, (double)v) : not_input(F, d);
}

int df_fmu_set_bool(df_fmu *F, unsigned vr, bool v)
{
    const dfm_var *d = var(F, vr, DFM_T_BOOL);
    if (d == NULL) {
        return -1;
    }
    if (d->role == DFM_TOUCH_LEFT) {
        F->hal.left[d->channel] = v;
        return 0;
    }
    if (d->role == DFM_TOUCH_RIGHT) {
        F->hal.right[d->channel] = v;
        return 0;
    }
    return not_input(F, d);
}
