/* Hand-written C reference of the servo benchmark (bench/servo_loop.py compiles it with
 * gcc -O2 and runs it in the same run as the Dualflow program).
 *
 *   servo_loop_ref N TICKS DT PERIOD_TICKS KP KI T_SERVO CPM  then per machine axis c
 *   (3 axes): A11 A12 A21 A22 G1 G2 LO HI X0 GAIN UMAX START RATE TOP
 *
 * N PI controllers, controller i on machine axis i % 3. Every PERIOD_TICKS ticks: the set
 * point LIMIT(START + RATE * t, 0, TOP), the quantised position, u = Kp*e + I,
 * I += Ki*T*e, the force gain*sat(u). Every tick: the machine's exact discretised axis
 * update x' = a11 x + a12 v + g1 F, v' = a21 x + a22 v + g2 F, clamped at the end stops.
 * Prints one JSON line: the loop's time (CLOCK_MONOTONIC) and the final state.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define AXES 3
#define MAXN 100000

static double integ[MAXN];

int main(int argc, char **argv) {
    if (argc != 9 + 14 * AXES) {
        fprintf(stderr, "usage: see the file's comment (%d arguments)\n", argc);
        return 2;
    }
    int n = atoi(argv[1]);
    long ticks = atol(argv[2]);
    double dt = atof(argv[3]);
    long period = atol(argv[4]);
    double kp = atof(argv[5]), ki = atof(argv[6]), ts = atof(argv[7]), cpm = atof(argv[8]);
    double m[AXES][6], lo[AXES], hi[AXES], x[AXES], v[AXES], gain[AXES], umax[AXES];
    double start[AXES], rate[AXES], top[AXES], f[AXES];
    if (n < 1 || n > MAXN) return 2;
    for (int c = 0; c < AXES; c++) {
        char **a = argv + 9 + 14 * c;
        for (int j = 0; j < 6; j++) m[c][j] = atof(a[j]);
        lo[c] = atof(a[6]);
        hi[c] = atof(a[7]);
        x[c] = atof(a[8]);
        gain[c] = atof(a[9]);
        umax[c] = atof(a[10]);
        start[c] = atof(a[11]);
        rate[c] = atof(a[12]);
        top[c] = atof(a[13]);
        v[c] = 0.0;
        f[c] = 0.0;
    }
    for (int i = 0; i < n; i++) integ[i] = 0.0;
    double kit = ki * ts;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    long phase = 0;
    for (long k = 0; k < ticks; k++) {
        if (phase == 0) {
            double t = (double)k * dt;
            for (int i = 0; i < n; i++) {
                int c = i % AXES;
                double sp = start[c] + rate[c] * t;
                sp = sp < 0.0 ? 0.0 : (sp > top[c] ? top[c] : sp);
                double meas = floor(x[c] * cpm + 0.5) / cpm;
                double e = sp - meas;
                double u = kp * e + integ[i];
                integ[i] += kit * e;
                if (u > umax[c]) u = umax[c];
                else if (u < -umax[c]) u = -umax[c];
                f[c] = gain[c] * u;
            }
        }
        if (++phase == period) phase = 0;
        for (int c = 0; c < AXES; c++) {
            double y = m[c][0] * x[c] + m[c][1] * v[c] + m[c][4] * f[c];
            double w = m[c][2] * x[c] + m[c][3] * v[c] + m[c][5] * f[c];
            if (y > hi[c]) { y = hi[c]; w = 0.0; }
            else if (y < lo[c]) { y = lo[c]; w = 0.0; }
            x[c] = y;
            v[c] = w;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double s = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    printf("{\"sim_s\": %.9g, \"x\": [%.17g, %.17g, %.17g], \"integ0\": %.17g}\n", s, x[0],
           x[1], x[2], integ[0]);
    return 0;
}
