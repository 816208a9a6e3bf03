/* setpoint_filter.h - a critically damped second-order filter of n set points. */
#ifndef SETPOINT_FILTER_H
#define SETPOINT_FILTER_H

#include <stdint.h>

/* One step of a critically damped second-order filter of the set points u (n axes):
   y'' = W^2 (u - y) - 2 W y', over T = 20 ms (semi-implicit Euler). out are the
   filtered set points; y and v (their rates) are its state. */
void sp_filter(const double *u, int32_t n,
               double *out /* length: n */,
               /* inout */ double *y /* length: n */,
               /* inout */ double *v /* length: n */);

#endif
