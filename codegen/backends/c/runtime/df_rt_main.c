/* df_rt_main.c - the real-time runner, for deployment:
 *
 *     ./rt HAL_ARG [--ticks N] [--no-fifo]
 *
 * Processor 0 is a periodic thread on CLOCK_MONOTONIC: it sleeps with clock_nanosleep
 * until the absolute time of tick k (t0 + k * tick), then runs the tick (sensors, its
 * tasks, the commit, actuators). Each task of the other processors of a multi-processor
 * mapping is a POSIX thread released by a barrier at the ticks it is due
 * (dualflow_rt.c), pinned to the CPU of its processor. With permission (root or
 * CAP_SYS_NICE) every thread runs under SCHED_FIFO (the workers at their tasks'
 * rate-monotonic priorities); otherwise it says so and runs at normal priority. A tick that ends after the next tick's start is an overrun of
 * the tick: counted and reported (DESIGN: the mapping's schedulability estimate says how
 * much work each tick releases).
 *
 * HAL_ARG is handed to df_hal_open: the plant parameter file with the simulator's HAL
 * (df_hal_sim.c: the program then runs in real time against the simulated machine), or
 * whatever the target's HAL needs. */
#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "df_json.h"
#include "dualflow_hal.h"
#include "dualflow_rt.h"
#include "program.h"

static df_storage storage;
static df_prog prog;

static void add_ns(struct timespec *t, long ns)
{
    t->tv_nsec += ns;
    while (t->tv_nsec >= 1000000000L) {
        t->tv_nsec -= 1000000000L;
        t->tv_sec += 1;
    }
}

static int later(const struct timespec *a, const struct timespec *b)
{
    return a->tv_sec > b->tv_sec || (a->tv_sec == b->tv_sec && a->tv_nsec > b->tv_nsec);
}

static void try_fifo(int use_fifo)
{
    struct sched_param sp;
    int rc;
    if (!use_fifo) {
        return;
    }
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + 1;
    rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc != 0) {
        (void)fprintf(stderr, "rt: no SCHED_FIFO (%s): running at normal priority\n", strerror(rc));
    }
}

int main(int argc, char **argv)
{
    const char *arg = NULL;
    long ticks = -1, k, overruns = 0;
    int i, use_fifo = 1;
    char err[256], extra[128];
    df_hal *hal;
    struct timespec next, now, start, end;
    const long tick_ns = (long)(DF_PROGRAM.tick * 1e9 + 0.5);
    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--ticks") == 0 && i + 1 < argc) {
            ticks = strtol(argv[++i], NULL, 10);
        } else if (strcmp(argv[i], "--no-fifo") == 0) {
            use_fifo = 0;
        } else {
            arg = argv[i];
        }
    }
    if (arg == NULL) {
        (void)fprintf(stderr, "usage: %s HAL_ARG [--ticks N] [--no-fifo]\n", argv[0]);
        return 2;
    }
    hal = df_hal_open(arg, err, (int)sizeof err);
    if (hal == NULL) {
        (void)fprintf(stderr, "%s\n", err);
        return 1;
    }
    df_program_bind(&prog, &storage);
    df_rt_init(&prog);
    df_rt_start(&prog);
    try_fifo(use_fifo);
    prog.realtime = use_fifo;
    if (df_rt_actuators_init(&prog, hal) < 0 || df_workers_start(&prog) < 0) {
        (void)fprintf(stderr, "rt: cannot start (internal error %d)\n", prog.internal);
        return 3;
    }
    (void)clock_gettime(CLOCK_MONOTONIC, &next);
    start = next;
    for (k = 0; ticks < 0 || k < ticks; k++) {
        int rc;
        do {
            rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
        } while (rc == EINTR);
        rc = df_rt_tick(&prog, hal, k, 0);
        if (rc < 0) {
            break;
        }
        df_hal_tick_end(hal);
        add_ns(&next, tick_ns);
        (void)clock_gettime(CLOCK_MONOTONIC, &now);
        if (later(&now, &next)) {
            overruns++;
        }
        if (rc == 1) {
            k++;
            break;
        }
    }
    (void)clock_gettime(CLOCK_MONOTONIC, &end);
    df_workers_stop(&prog);
    (void)snprintf(extra, sizeof extra, ", \"tick_overruns\": %ld, \"processors\": %d", overruns,
                   DF_PROGRAM.processors);
    df_json_outcome(stdout, &prog, k, ticks >= 0,
                    (double)(end.tv_sec - start.tv_sec) + 1e-9 * (double)(end.tv_nsec - start.tv_nsec),
                    extra);
    return prog.internal ? 3 : 0;
}
