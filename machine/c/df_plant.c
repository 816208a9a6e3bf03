/* df_plant.c - the simulated machine in C99, equal to machine/_machine.py (see df_plant.h).
 * Every function below mirrors the method of the same name in the Python engine; keep
 * them in step (tests/test_plant_c.py holds them equal, channel by channel, tick by
 * tick). */
#include "df_plant.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define TOUCH_EPS 1e-9
#define V_EPS 1e-9
#define DFP_PI 3.141592653589793

static void resolve_object(dfp_plant *m);
static void events(dfp_plant *m);
static void schedule(dfp_plant *m);
static void update_trip(dfp_plant *m);
static void apply_faults(dfp_plant *m);

/* ------------------------------------------------------------------ numerics */

static uint64_t splitmix64(uint64_t z)
{
    z = z + UINT64_C(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

double dfp_gaussian(uint64_t seed, uint64_t channel, uint64_t k)
{
    uint64_t h1 = splitmix64(splitmix64(splitmix64(seed) ^ channel) ^ k);
    uint64_t h2 = splitmix64(h1);
    double u1 = (double)((h1 >> 11) + 1) * 0x1p-53;
    double u2 = (double)(h2 >> 11) * 0x1p-53;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * DFP_PI * u2);
}

/* math.hypot of CPython 3.11 (Modules/mathmodule.c, vector_norm for two values): a
 * scaled, compensated sum of squares with one differential correction; libm's hypot
 * differs from it in the last bit now and then. */
double dfp_hypot(double a, double b)
{
    const double T27 = 134217729.0; /* 2**27 + 1 */
    double vec[2];
    double mx = 0.0, x, scale, oldcsum, csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0;
    double t, hi, lo, h;
    int max_e = 0, i;
    vec[0] = fabs(a);
    vec[1] = fabs(b);
    for (i = 0; i < 2; i++) {
        if (vec[i] > mx) {
            mx = vec[i];
        }
    }
    if (isinf(mx)) {
        return mx;
    }
    if (isnan(vec[0]) || isnan(vec[1])) {
        return NAN;
    }
    if (mx == 0.0) {
        return mx;
    }
    (void)frexp(mx, &max_e);
    if (max_e >= -1023) {
        scale = ldexp(1.0, -max_e);
        for (i = 0; i < 2; i++) {
            x = vec[i] * scale;
            t = x * T27;
            hi = t - (t - x);
            lo = x - hi;
            x = hi * hi;
            oldcsum = csum;
            csum += x;
            frac1 += (oldcsum - csum) + x;
            x = 2.0 * hi * lo;
            oldcsum = csum;
            csum += x;
            frac2 += (oldcsum - csum) + x;
            frac3 += lo * lo;
        }
        h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
        x = h;
        t = x * T27;
        hi = t - (t - x);
        lo = x - hi;
        x = -hi * hi;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
        x = -2.0 * hi * lo;
        oldcsum = csum;
        csum += x;
        frac2 += (oldcsum - csum) + x;
        x = -lo * lo;
        oldcsum = csum;
        csum += x;
        frac3 += (oldcsum - csum) + x;
        x = csum - 1.0 + (frac1 + frac2 + frac3);
        return (h + x / (2.0 * h)) / scale;
    }
    for (i = 0; i < 2; i++) {
        x = vec[i] / mx;
        x = x * x;
        oldcsum = csum;
        csum += x;
        frac1 += (oldcsum - csum) + x;
    }
    return mx * sqrt(csum - 1.0 + frac1);
}

/* ------------------------------------------------------------------ parameters */

typedef enum { P_D, P_I, P_I64, P_U64 } ptype;

static int read_item(FILE *f, const char *name, ptype t, void *dst, char *err, int errlen)
{
    char got[96];
    if (fscanf(f, "%95s", got) != 1 || strcmp(got, name) != 0) {
        (void)snprintf(err, (size_t)errlen, "plant parameters: expected %s", name);
        return -1;
    }
    switch (t) {
    case P_D:
        if (fscanf(f, "%lf", (double *)dst) != 1) break;
        return 0;
    case P_I:
        if (fscanf(f, "%d", (int *)dst) != 1) break;
        return 0;
    case P_I64: {
        long long v;
        if (fscanf(f, "%lld", &v) != 1) break;
        *(int64_t *)dst = (int64_t)v;
        return 0;
    }
    case P_U64: {
        unsigned long long v;
        if (fscanf(f, "%llu", &v) != 1) break;
        *(uint64_t *)dst = (uint64_t)v;
        return 0;
    }
    }
    (void)snprintf(err, (size_t)errlen, "plant parameters: bad value of %s", name);
    return -1;
}

static int read_mat(FILE *f, dfp_mat *mt, char *err, int errlen)
{
    if (read_item(f, "a11", P_D, &mt->a11, err, errlen) || read_item(f, "a12", P_D, &mt->a12, err, errlen)
        || read_item(f, "a21", P_D, &mt->a21, err, errlen) || read_item(f, "a22", P_D, &mt->a22, err, errlen)
        || read_item(f, "g1", P_D, &mt->g1, err, errlen) || read_item(f, "g2", P_D, &mt->g2, err, errlen)) {
        return -1;
    }
    return 0;
}

int dfp_load(dfp_params *p, const char *path, char *err, int errlen)
{
    FILE *f = fopen(path, "r");
    int i, rc = -1;
    char magic[32];
    memset(p, 0, sizeof *p);
    if (f == NULL) {
        (void)snprintf(err, (size_t)errlen, "cannot open plant parameters %s", path);
        return -1;
    }
    if (fscanf(f, "%31s", magic) != 1 || strcmp(magic, "dualflow-plant-1") != 0) {
        (void)snprintf(err, (size_t)errlen, "%s is not a plant parameter file", path);
        goto done;
    }
    if (read_item(f, "tick", P_D, &p->tick, err, errlen)) goto done;
    if (read_item(f, "ticks", P_I64, &p->ticks, err, errlen)) goto done;
    for (i = 0; i < DFP_AXES; i++) {
        if (read_item(f, "axis", P_I, &rc, err, errlen) || rc != i) goto bad;
        if (read_item(f, "initial", P_D, &p->initial[i], err, errlen)
            || read_item(f, "stop_low", P_D, &p->stop_low[i], err, errlen)
            || read_item(f, "stop_high", P_D, &p->stop_high[i], err, errlen)
            || read_item(f, "mass", P_D, &p->mass[i], err, errlen)
            || read_item(f, "gain", P_D, &p->gain[i], err, errlen)
            || read_item(f, "u_max", P_D, &p->u_max[i], err, errlen)
            || read_item(f, "stop_fault", P_I, &p->stop_fault[i], err, errlen)
            || read_mat(f, &p->free_mats[i], err, errlen)) {
            goto bad;
        }
    }
    if (read_item(f, "cpm", P_D, &p->cpm, err, errlen)
        || read_item(f, "noise", P_D, &p->noise, err, errlen)
        || read_item(f, "stuck_threshold", P_D, &p->stuck_threshold, err, errlen)
        || read_item(f, "seed", P_U64, &p->seed, err, errlen)
        || read_item(f, "touch_channel", P_I, &p->touch_channel, err, errlen)
        || read_item(f, "trip_ticks", P_I64, &p->trip_ticks, err, errlen)
        || read_item(f, "gravity", P_D, &p->gravity, err, errlen)
        || read_item(f, "finger_thickness", P_D, &p->finger_thickness, err, errlen)
        || read_item(f, "finger_depth", P_D, &p->finger_depth, err, errlen)
        || read_item(f, "pad", P_D, &p->pad, err, errlen)
        || read_item(f, "object", P_I, &p->present, err, errlen)
        || read_item(f, "x", P_D, &p->ox, err, errlen)
        || read_item(f, "y", P_D, &p->oy, err, errlen)
        || read_item(f, "width", P_D, &p->width, err, errlen)
        || read_item(f, "depth", P_D, &p->depth, err, errlen)
        || read_item(f, "mass", P_D, &p->omass, err, errlen)
        || read_item(f, "mu", P_D, &p->mu, err, errlen)
        || read_item(f, "grip_mu", P_D, &p->grip_mu, err, errlen)
        || read_item(f, "masses", P_I, &p->n_masses, err, errlen)) {
        goto bad;
    }
    if (p->n_masses < 0 || p->n_masses > DFP_MAX_MASSES) {
        (void)snprintf(err, (size_t)errlen, "plant parameters: too many load masses");
        goto done;
    }
    for (i = 0; i < p->n_masses; i++) {
        if (read_item(f, "load", P_D, &p->grip_mass[i], err, errlen)
            || read_mat(f, &p->grip_mats[i][0], err, errlen)
            || read_mat(f, &p->grip_mats[i][1], err, errlen)) {
            goto bad;
        }
    }
    if (read_item(f, "faults", P_I, &p->n_faults, err, errlen)) goto bad;
    if (p->n_faults < 0 || p->n_faults > DFP_MAX_FAULTS) {
        (void)snprintf(err, (size_t)errlen, "plant parameters: more than %d faults", DFP_MAX_FAULTS);
        goto done;
    }
    for (i = 0; i < p->n_faults; i++) {
        dfp_fault *ft = &p->faults[i];
        if (read_item(f, "fault_tick", P_I64, &ft->tick, err, errlen)
            || read_item(f, "kind", P_I, &ft->kind, err, errlen)
            || read_item(f, "channel", P_I, &ft->channel, err, errlen)
            || read_item(f, "has_value", P_I, &ft->has_value, err, errlen)
            || read_item(f, "value", P_D, &ft->value, err, errlen)) {
            goto bad;
        }
        if (ft->kind < 0 || ft->kind >= DFP_N_FAULT_KINDS || ft->channel < -1 || ft->channel >= DFP_AXES) {
            (void)snprintf(err, (size_t)errlen, "plant parameters: bad fault %d", i);
            goto done;
        }
    }
    if (p->touch_channel < 0 || p->tick <= 0.0) {
        (void)snprintf(err, (size_t)errlen, "plant parameters: bad tick or touch channel");
        goto done;
    }
    rc = 0;
    goto done;
bad:
    rc = -1;
done:
    (void)fclose(f);
    return rc == 0 ? 0 : -1;
}

/* ------------------------------------------------------------------ construction */

void dfp_init(dfp_plant *m, const dfp_params *p)
{
    int i;
    memset(m, 0, sizeof *m);
    m->prm = *p;
    m->tick = p->tick;
    m->k = 0;
    for (i = 0; i < DFP_AXES; i++) {
        m->x[i] = p->initial[i];
        m->lo[i] = p->stop_low[i];
        m->hi[i] = p->stop_high[i];
        m->mass[i] = p->mass[i];
        m->gain[i] = p->gain[i];
        m->egain[i] = p->gain[i];
        m->umax[i] = p->u_max[i];
        m->stop_fault[i] = p->stop_fault[i];
        m->free_m[i] = p->free_mats[i];
        m->mats[i] = p->free_mats[i];
        m->sat_since[i] = -1;
    }
    m->general = false;
    m->cpm = p->cpm;
    m->noise = p->noise;
    m->seed = p->seed;
    m->touch_ch = p->touch_channel;
    m->n_stuck = 0;
    m->stuck_threshold = p->stuck_threshold;
    m->trip_ticks = p->trip_ticks;
    m->trip_tick = DFP_NEVER;
    m->present = p->present != 0;
    m->ox = m->present ? p->ox : 0.0;
    m->oy = m->present ? p->oy : 0.0;
    m->ow = m->present ? p->width : 0.0;
    m->om = m->present ? p->omass : 0.0;
    m->mu = m->present ? p->mu : 0.0;
    m->gmu = m->present ? p->grip_mu : 0.0;
    m->g = p->gravity;
    m->fric = m->mu * m->om * m->g;
    m->band = 0.5 * (p->finger_depth + (m->present ? p->depth : 0.0));
    m->thick = p->finger_thickness;
    m->pad = p->pad;
    m->ref_x = m->ox;
    m->ref_y = m->oy;
    m->fi = 0;
    m->next_fault = p->n_faults > 0 ? p->faults[0].tick : DFP_NEVER;
    m->next_event = DFP_NEVER;
    if (m->next_fault <= 0) {
        apply_faults(m);
    }
    resolve_object(m);
    schedule(m);
}

/* ------------------------------------------------------------------ sensors, drives */

double dfp_read_position(const dfp_plant *m, int ch)
{
    int mode = m->smode[ch];
    double x, c;
    if (mode) {
        return mode == 1 ? 0.0 : m->sval[ch];
    }
    x = m->x[ch];
    if (m->noise != 0.0) {
        x += m->noise * dfp_gaussian(m->seed, (uint64_t)ch, (uint64_t)m->k);
    }
    c = m->cpm;
    if (c != 0.0) {
        x = floor(x * c + 0.5) / c;
    }
    return x;
}

int dfp_position_status(const dfp_plant *m, int ch)
{
    return m->sstatus[ch];
}

int dfp_read_touch(const dfp_plant *m, int ch, bool *left, bool *right)
{
    if (ch != m->touch_ch) {
        return DFP_ERR_TOUCH_CHANNEL;
    }
    *left = m->touch_l;
    *right = m->touch_r;
    return 0;
}

int dfp_write_actuator(dfp_plant *m, int ch, double u)
{
    double lim;
    if (u != u) {
        return DFP_ERR_NAN_COMMAND;
    }
    m->u[ch] = u;
    lim = m->umax[ch];
    if (u > lim) {
        u = lim;
    } else if (u < -lim) {
        u = -lim;
    } else {
        m->f[ch] = m->egain[ch] * u;
        if (m->sat_since[ch] >= 0) {
            m->sat_since[ch] = -1;
            update_trip(m);
        }
        return 0;
    }
    m->f[ch] = m->egain[ch] * u;
    if (m->sat_since[ch] < 0 && m->egain[ch] != 0.0) {
        m->sat_since[ch] = m->k;
        update_trip(m);
    }
    return 0;
}

int dfp_actuator_status(const dfp_plant *m, int ch)
{
    int s = m->astatus[ch];
    if (s) {
        return s;
    }
    return m->stop[ch] && m->stop_fault[ch] ? DFP_END_STOP : DFP_OK;
}

/* ------------------------------------------------------------------ step */

/* One axis over one tick, clamped at its end stops. */
#define AXIS_STEP(M, X, V, F, LO, HI, STOP, Y, W)            \
    do {                                                      \
        (Y) = (M).a11 * (X) + (M).a12 * (V) + (M).g1 * (F);   \
        (W) = (M).a21 * (X) + (M).a22 * (V) + (M).g2 * (F);   \
        if ((LO) <= (Y) && (Y) <= (HI)) {                     \
            (STOP) = 0;                                       \
        } else {                                              \
            (Y) = (Y) > (HI) ? (HI) : (LO);                   \
            (W) = 0.0;                                        \
            (STOP) = 1;                                       \
        }                                                     \
    } while (0)

static const dfp_mat *grip_mats(const dfp_plant *m, double mass);

/* The x and y axes over one tick with the forces f0, f1 (Machine._step_xy). */
static void step_xy(dfp_plant *m, double f0, double f1)
{
    double *x = m->x, *v = m->v;
    double x0 = x[0], x1 = x[1], v0 = v[0], v1 = v[1], y, w;
    AXIS_STEP(m->mats[0], x0, v0, f0, m->lo[0], m->hi[0], m->stop[0], y, w);
    x[0] = y;
    v[0] = w;
    AXIS_STEP(m->mats[1], x1, v1, f1, m->lo[1], m->hi[1], m->stop[1], y, w);
    x[1] = y;
    v[1] = w;
}

/* The normal force of each pad on a gripped object (Machine._grip_force). */
static double grip_force(const dfp_plant *m)
{
    double f2 = m->f[2];
    if (m->gripped && f2 < 0.0 && m->contact[0] != 0.0 && m->contact[1] != 0.0) {
        return -f2;
    }
    return 0.0;
}

static double capacity(const dfp_plant *m)
{
    return 2.0 * m->gmu * grip_force(m);
}

static void step_stick(dfp_plant *m, double f0, double f1)
{
    double *v = m->v;
    double v0 = v[0], v1 = v[1];
    double cap = capacity(m), fr = m->fric, dx = 0.0, dy = 0.0, need;
    bool held = false;
    if (fr != 0.0) {
        double s = dfp_hypot(v0, v1);
        if (s > V_EPS) {
            dx = v0 / s;
            dy = v1 / s;
        } else {
            double fd = dfp_hypot(f0, f1);
            if (fd <= fr) {
                held = true;
            } else {
                dx = f0 / fd;
                dy = f1 / fd;
            }
        }
        f0 -= fr * dx;
        f1 -= fr * dy;
    }
    if (held) {
        v[0] = v[1] = 0.0;
        m->stop[0] = m->stop[1] = 0;
        return;
    }
    step_xy(m, f0, f1);
    if ((dx != 0.0 || dy != 0.0) && v[0] * dx + v[1] * dy < 0.0) {
        v[0] = v[1] = 0.0;
    }
    need = m->om * (v[1] - v1) / m->tick + fr * dy;
    if (need > cap || -need > cap) {
        m->slip = true;
        m->voy = v[1];
        m->pdir = need > 0.0 ? 1.0 : -1.0;
        m->mats[1] = m->free_m[1];
    }
}

static void step_slip(dfp_plant *m, double f0, double f1)
{
    double *x = m->x, *v = m->v;
    double v0 = v[0], v1 = v[1], om = m->om, cap = capacity(m), voy = m->voy;
    double rel = v1 - voy, pdir, p, fr = m->fric, dx = 0.0, dy = 0.0, s, tick = m->tick, wy;
    if (rel > 0.0) {
        m->pdir = 1.0;
    } else if (rel < 0.0) {
        m->pdir = -1.0;
    }
    pdir = m->pdir;
    s = dfp_hypot(v0, voy);
    if (s > V_EPS) {
        dx = v0 / s;
        dy = voy / s;
    }
    p = om * rel / m->tick + fr * dy;
    if (p > cap) {
        p = cap;
    } else if (p < -cap) {
        p = -cap;
    }
    step_xy(m, f0 - fr * dx, f1 - p);
    if (s > V_EPS) {
        wy = voy + tick * (p - fr * dy) / om;
        if (wy * voy < 0.0) {
            wy = 0.0;
        }
    } else if (p > fr) {
        wy = tick * (p - fr) / om;
    } else if (-p > fr) {
        wy = tick * (p + fr) / om;
    } else {
        wy = 0.0;
    }
    m->oy += 0.5 * tick * (voy + wy);
    m->voy = wy;
    if ((v[1] - wy) * pdir <= V_EPS) {
        double my = m->mass[1];
        v[1] = (my * v[1] + om * wy) / (my + om);
        m->slip = false;
        m->mats[1] = grip_mats(m, om)[1];
        m->gdy = m->oy - x[1];
    }
}

static void step_general(dfp_plant *m)
{
    double *x = m->x, *v = m->v;
    double x2 = x[2], v2 = v[2], y, w;
    double f0 = m->f[0] + m->ext[0];
    double f1 = m->f[1] + m->ext[1];
    double f2 = m->f[2] + m->ext[2];
    if (m->gripped) {
        if (m->slip) {
            step_slip(m, f0, f1);
        } else {
            step_stick(m, f0, f1);
        }
    } else {
        step_xy(m, f0, f1);
    }
    AXIS_STEP(m->mats[2], x2, v2, f2, m->lo[2], m->hi[2], m->stop[2], y, w);
    x[2] = y;
    v[2] = w;
    resolve_object(m);
}

void dfp_step(dfp_plant *m)
{
    if (m->general) {
        step_general(m);
    } else {
        double *x = m->x, *v = m->v;
        double x0 = x[0], x1 = x[1], x2 = x[2], v0 = v[0], v1 = v[1], v2 = v[2];
        double y, w;
        AXIS_STEP(m->free_m[0], x0, v0, m->f[0], m->lo[0], m->hi[0], m->stop[0], y, w);
        x[0] = y;
        v[0] = w;
        AXIS_STEP(m->free_m[1], x1, v1, m->f[1], m->lo[1], m->hi[1], m->stop[1], y, w);
        x[1] = y;
        v[1] = w;
        if (m->present && (m->engaged || fabs(y - m->oy) < m->band)) {
            double y2;
            AXIS_STEP(m->free_m[2], x2, v2, m->f[2], m->lo[2], m->hi[2], m->stop[2], y2, w);
            x[2] = y2;
            v[2] = w;
            resolve_object(m);
        } else {
            AXIS_STEP(m->free_m[2], x2, v2, m->f[2], m->lo[2], m->hi[2], m->stop[2], y, w);
            x[2] = y;
            v[2] = w;
        }
    }
    m->k += 1;
    if (m->k >= m->next_event) {
        events(m);
    }
}

static void events(dfp_plant *m)
{
    int i;
    if (m->k >= m->trip_tick) {
        int ch;
        for (ch = 0; ch < DFP_AXES; ch++) {
            int64_t since = m->sat_since[ch];
            if (since >= 0 && m->k - since >= m->trip_ticks) {
                m->astatus[ch] = DFP_ACTUATOR_SATURATED;
                m->egain[ch] = 0.0;
                m->f[ch] = 0.0;
                m->sat_since[ch] = -1;
            }
        }
        update_trip(m);
    }
    if (m->k >= m->next_fault) {
        apply_faults(m);
    }
    for (i = 0; i < m->n_stuck; i++) {
        int ch = m->stuck_watch[i];
        if (fabs(m->x[ch] - m->sval[ch]) > m->stuck_threshold) {
            m->sstatus[ch] = DFP_SENSOR_STUCK;
        }
    }
    schedule(m);
}

static void schedule(dfp_plant *m)
{
    int64_t nxt = m->trip_tick < m->next_fault ? m->trip_tick : m->next_fault;
    if (m->n_stuck > 0 && m->k + 1 < nxt) {
        nxt = m->k + 1;
    }
    m->next_event = nxt;
}

/* ------------------------------------------------------------------ contact */

static void note_push(dfp_plant *m)
{
    if (!m->ever_gripped) {
        double d = dfp_hypot(m->ox - m->ref_x, m->oy - m->ref_y);
        if (d > m->max_push) {
            m->max_push = d;
        }
    }
}

static const dfp_mat *grip_mats(const dfp_plant *m, double mass)
{
    int i;
    for (i = 0; i < m->prm.n_masses; i++) {
        if (m->prm.grip_mass[i] == mass) {
            return m->prm.grip_mats[i];
        }
    }
    return m->free_m; /* not reached: every possible load mass has its matrices */
}

static void grip(dfp_plant *m)
{
    double *x = m->x, *v = m->v;
    double om;
    const dfp_mat *gm;
    int i;
    m->gripped = true;
    m->slip = false;
    m->ever_gripped = true;
    m->gdx = m->ox - x[0];
    m->gdy = m->oy - x[1];
    om = m->om;
    for (i = 0; i < 2; i++) {
        v[i] *= m->mass[i] / (m->mass[i] + om);
    }
    gm = grip_mats(m, om);
    m->mats[0] = gm[0];
    m->mats[1] = gm[1];
    m->mats[2] = m->free_m[2];
    m->ext[0] = m->ext[1] = m->ext[2] = 0.0;
    m->general = true;
    m->touch_l = m->touch_r = true;
}

static void resolve_object(dfp_plant *m)
{
    double *ext = m->ext, *contact = m->contact, *x = m->x, *v;
    double xw, o, w, pad, ox, hw, xl, xr, gl, gr;
    bool closing, left, right;
    if (m->general) {
        ext[0] = ext[1] = ext[2] = 0.0;
    }
    if (!m->present) {
        contact[0] = contact[1] = 0.0;
        m->touch_l = m->touch_r = false;
        m->general = false;
        return;
    }
    xw = x[0];
    o = x[2];
    w = m->ow;
    pad = m->pad;
    if (m->gripped) {
        double off, h;
        bool slip;
        if (o <= w) {
            x[2] = w;
            if (m->v[2] < 0.0) {
                m->v[2] = 0.0;
            }
            m->stop[2] = 0;
            off = h = 0.0;
        } else {
            h = 0.5 * (o - w);
            off = m->gdx;
            if (off > h) {
                off = h;
            } else if (off < -h) {
                off = -h;
            }
        }
        gl = off + h;
        gr = h - off;
        slip = m->slip;
        if (gl <= pad && gr <= pad && (!slip || fabs(x[1] - m->oy) < m->band)) {
            m->gdx = off;
            m->ox = xw + off;
            if (!slip) {
                m->oy = x[1] + m->gdy;
            }
            contact[0] = gl <= TOUCH_EPS ? 1.0 : 0.0;
            contact[1] = gr <= TOUCH_EPS ? 1.0 : 0.0;
            return;
        }
        m->gripped = false;
        m->slip = false;
        m->mats[0] = m->free_m[0];
        m->mats[1] = m->free_m[1];
        m->mats[2] = m->free_m[2];
        m->ox = xw + off;
        if (!slip) {
            m->oy = x[1] + m->gdy;
        }
    }
    m->general = false;
    ox = m->ox;
    if (fabs(x[1] - m->oy) >= m->band) {
        m->engaged = false;
        contact[0] = contact[1] = 0.0;
        m->touch_l = m->touch_r = false;
        return;
    }
    hw = 0.5 * w;
    xl = xw - 0.5 * o;
    xr = xw + 0.5 * o;
    if (!m->engaged) {
        if (xl <= ox - hw + TOUCH_EPS && ox + hw <= xr + TOUCH_EPS) {
            m->engaged = true;
        } else {
            double th = m->thick, ol = ox - hw, orr = ox + hw;
            if ((ol < xl && orr > xl - th) || (ol < xr + th && orr > xr)) {
                m->collision = true;
            }
            contact[0] = contact[1] = 0.0;
            m->touch_l = m->touch_r = false;
            return;
        }
    }
    v = m->v;
    closing = v[2] < 0.0;
    if (o <= w) {
        x[2] = w;
        if (closing) {
            v[2] = 0.0;
        }
        m->stop[2] = 0;
        m->ox = xw;
        note_push(m);
        gl = gr = 0.0;
    } else {
        gl = (ox - hw) - xl;
        gr = xr - (ox + hw);
        if (gl < 0.0) {
            double fr;
            m->ox = ox - gl;
            gr += gl;
            gl = 0.0;
            fr = m->fric;
            if (fr != 0.0) {
                ext[0] = -fr;
                ext[2] = 0.5 * fr;
                m->general = true;
            }
            note_push(m);
        } else if (gr < 0.0) {
            double fr;
            m->ox = ox + gr;
            gl += gr;
            gr = 0.0;
            fr = m->fric;
            if (fr != 0.0) {
                ext[0] = fr;
                ext[2] = 0.5 * fr;
                m->general = true;
            }
            note_push(m);
        }
    }
    contact[0] = gl <= TOUCH_EPS ? 1.0 : 0.0;
    contact[1] = gr <= TOUCH_EPS ? 1.0 : 0.0;
    left = gl <= pad + TOUCH_EPS;
    right = gr <= pad + TOUCH_EPS;
    m->touch_l = left;
    m->touch_r = right;
    if (left && right && closing) {
        grip(m);
    }
}

/* ------------------------------------------------------------------ faults */

static void update_trip(dfp_plant *m)
{
    int ch, any = 0;
    int64_t lo = 0;
    for (ch = 0; ch < DFP_AXES; ch++) {
        if (m->sat_since[ch] >= 0 && (!any || m->sat_since[ch] < lo)) {
            lo = m->sat_since[ch];
            any = 1;
        }
    }
    m->trip_tick = any ? lo + m->trip_ticks : DFP_NEVER;
    schedule(m);
}

static void disable(dfp_plant *m, int ch, int status)
{
    m->astatus[ch] = status;
    m->egain[ch] = 0.0;
    m->f[ch] = 0.0;
    m->sat_since[ch] = -1;
}

static void release(dfp_plant *m)
{
    if (m->gripped) {
        m->gripped = false;
        m->slip = false;
        m->mats[0] = m->free_m[0];
        m->mats[1] = m->free_m[1];
        m->mats[2] = m->free_m[2];
    }
}

static void apply(dfp_plant *m, const dfp_fault *ft)
{
    int ch = ft->channel;
    switch (ft->kind) {
    case DFP_F_SENSOR_DEAD:
        m->smode[ch] = 1;
        m->sstatus[ch] = DFP_SENSOR_DEAD;
        break;
    case DFP_F_SENSOR_STUCK: {
        double value = ft->has_value ? ft->value : dfp_read_position(m, ch);
        int i, seen = 0;
        m->smode[ch] = 2;
        m->sval[ch] = value;
        for (i = 0; i < m->n_stuck; i++) {
            seen |= m->stuck_watch[i] == ch;
        }
        if (!seen) {
            m->stuck_watch[m->n_stuck++] = ch;
        }
        break;
    }
    case DFP_F_ACTUATOR_DEAD:
        disable(m, ch, DFP_ACTUATOR_DEAD);
        break;
    case DFP_F_ACTUATOR_SATURATED:
        m->umax[ch] = ft->has_value ? ft->value : 0.1 * m->umax[ch];
        (void)dfp_write_actuator(m, ch, m->u[ch]);
        break;
    case DFP_F_OBJECT_MISSING:
        m->present = false;
        release(m);
        m->engaged = false;
        break;
    case DFP_F_OBJECT_DISPLACED:
        if (!m->present) {
            return;
        }
        release(m);
        if (ch == 1) {
            m->oy += ft->value;
        } else {
            m->ox += ft->value;
        }
        m->ref_x = m->ox;
        m->ref_y = m->oy;
        m->engaged = false;
        break;
    case DFP_F_HEAVIER_LOAD:
        m->om = ft->value;
        m->fric = m->mu * m->om * m->g;
        if (m->gripped) {
            const dfp_mat *gm = grip_mats(m, m->om);
            m->mats[0] = gm[0];
            m->mats[1] = m->slip ? m->free_m[1] : gm[1];
            m->mats[2] = m->free_m[2];
        }
        break;
    default:
        break;
    }
}

static void apply_faults(dfp_plant *m)
{
    bool touched_object = false;
    while (m->fi < m->prm.n_faults && m->prm.faults[m->fi].tick <= m->k) {
        const dfp_fault *ft = &m->prm.faults[m->fi];
        apply(m, ft);
        touched_object = touched_object || DFP_F_IS_OBJECT(ft->kind);
        m->fi += 1;
    }
    m->next_fault = m->fi < m->prm.n_faults ? m->prm.faults[m->fi].tick : DFP_NEVER;
    if (touched_object) {
        resolve_object(m);
    }
    update_trip(m);
}

/* ------------------------------------------------------------------ trace */

static const char *const CHANNEL_NAMES[DFP_NCHANNELS] = {DFP_CHANNEL_NAMES};

const char *dfp_channel_name(int i)
{
    return i >= 0 && i < DFP_NCHANNELS ? CHANNEL_NAMES[i] : "";
}

void dfp_channels(const dfp_plant *m, double out[DFP_NCHANNELS])
{
    int ch, j = 0;
    double meas[DFP_AXES];
    for (ch = 0; ch < DFP_AXES; ch++) {
        meas[ch] = dfp_read_position(m, ch);
    }
    for (ch = 0; ch < DFP_AXES; ch++) {
        out[j++] = m->x[ch];
        out[j++] = m->v[ch];
        out[j++] = m->u[ch];
        out[j++] = m->f[ch];
        out[j++] = meas[ch];
        out[j++] = (double)m->sstatus[ch];
        out[j++] = (double)dfp_actuator_status(m, ch);
    }
    for (ch = 0; ch < DFP_AXES; ch++) {
        out[j++] = (double)m->stop[ch];
    }
    if (m->present) {
        out[j++] = 1.0;
        out[j++] = m->ox;
        out[j++] = m->oy;
        out[j++] = m->gripped ? 1.0 : 0.0;
    } else {
        out[j++] = 0.0;
        out[j++] = NAN;
        out[j++] = NAN;
        out[j++] = 0.0;
    }
    out[j++] = m->touch_l ? 1.0 : 0.0;
    out[j++] = m->touch_r ? 1.0 : 0.0;
    out[j++] = m->contact[0];
    out[j++] = m->contact[1];
    out[j++] = m->collision ? 1.0 : 0.0;
    out[j++] = grip_force(m);
    out[j++] = m->slip ? 1.0 : 0.0;
}

unsigned long dfp_sizeof_plant(void)
{
    return (unsigned long)sizeof(dfp_plant);
}

unsigned long dfp_sizeof_params(void)
{
    return (unsigned long)sizeof(dfp_params);
}

double dfp_max_push(const dfp_plant *m)
{
    return m->max_push;
}
