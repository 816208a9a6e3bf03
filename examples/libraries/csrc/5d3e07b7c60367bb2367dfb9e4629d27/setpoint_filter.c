/* setpoint_filter.c - see setpoint_filter.h. */
#include "setpoint_filter.h"

static const double W = 4.0; /* rad/s: the filter's natural frequency */
static const double T = 0.02; /* s: the update period */

void sp_filter(const double *u, int32_t n, double *out, double *y, double *v)
{
    int32_t i;
    for (i = 0; i < n; i++) {
        double a = W * W * (u[i] - y[i]) - 2.0 * W * v[i];
        v[i] = v[i] + T * a;
        y[i] = y[i] + T * v[i];
        out[i] = y[i];
    }
}
